"""One BLAS thread for the package's products of small matrices.

The closed loops' ``(trials, n) x (n, n)`` products, refine's ``2n``-sized ones
and the simulations' Monte Carlo loops run on one BLAS thread: BLAS threads on
products this small only contend, with each other and with a MuJoCo batch's
stepping threads (4x slower in the closed loop).  :func:`one_thread` is the one
way the package sets that.  threadpoolctl finds the loaded BLAS libraries once
per process (finding them costs about a millisecond, a large share of a small
run); numpy's, which these products use, is loaded with numpy.
"""

from __future__ import annotations

import functools
from contextlib import AbstractContextManager

from threadpoolctl import ThreadpoolController

__all__ = ["one_thread"]


@functools.cache
def _controller() -> ThreadpoolController:
    """threadpoolctl's view of the loaded BLAS libraries (found once per process)."""
    return ThreadpoolController()


def one_thread() -> AbstractContextManager:
    """A context in which BLAS runs on one thread (restored on the way out)."""
    return _controller().limit(limits=1, user_api="blas")
