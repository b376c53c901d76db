r"""How the package's small-matrix kernels are compiled: the solver's and refine's.

Their loops run over rows of a few to a few dozen entries (``n`` = 7-70 state
entries, ``m``, ``p`` smaller), where LLVM's loop vectorizer adds a vector body
and a scalar remainder to every loop and saves little.  They are compiled by
LLVM at ``-O2`` without the loop vectorizer (:data:`LLVM_OPTIONS`), in place of
numba's defaults (``-O3``, loop vectorizer on):

* the same results, bit for bit: numba's code carries no fast-math flags, so no
  optimisation may reorder, fuse or contract a floating-point operation (the
  vectorizer only vectorizes loops whose lanes are independent);
* less time compiling: 6-11% in quiet paired runs (the solver's cold compile
  8.1 -> 7.2 s, refine's 4.1 -> 3.8 s), 1-2% in a noisy one
  (``benchmarks/bench_compile.py --compare-defaults``);
* at most 2% slower where it runs slower: the via-point solve at n = 10 some 7%
  faster, at n = 34 up to 2% slower, refine the same within the noise
  (``benchmarks/bench_solver.py``, ``bench_refine.py``).

The options are numba's configuration values ``OPT`` and ``LOOP_VECTORIZE``,
which numba reads when it makes the LLVM pass managers of a compilation.  They
are set only while a kernel is compiled (or loaded from numba's cache) by
:func:`call`, with numba's compiler lock held so that no other compilation in the
process sees them, and restored afterwards: numba's settings for anything else
(a user's own functions) stay as they were.  A numba that reads them elsewhere
compiles the kernels with its defaults: the same results, only the compile time
differs.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

__all__ = ["LLVM_OPTIONS", "call", "llvm_options"]

#: numba configuration values (``numba.config``) while the kernels compile.
LLVM_OPTIONS = {"OPT": 2, "LOOP_VECTORIZE": 0}


@contextlib.contextmanager
def llvm_options() -> Iterator[None]:
    """numba compiles with :data:`LLVM_OPTIONS` inside the context: numba's compiler lock
    is held and the previous values are restored on the way out (also on an error)."""
    from numba.core import config
    from numba.core.compiler_lock import global_compiler_lock

    with global_compiler_lock:
        old = {name: getattr(config, name) for name in LLVM_OPTIONS}
        try:
            config.OPT = type(old["OPT"])(LLVM_OPTIONS["OPT"])  # numba's own int type
            config.LOOP_VECTORIZE = LLVM_OPTIONS["LOOP_VECTORIZE"]
            yield
        finally:
            for name, value in old.items():
                setattr(config, name, value)


def call(kernel: Any, *args: Any) -> Any:
    """``kernel(*args)`` for a numba dispatcher, compiled (or loaded from numba's cache)
    under :func:`llvm_options` first when this process has no specialisation of it yet.

    The specialisation is the one the call itself would make (the arguments' numba
    types); the kernels are compiled once, for one, so a later call finds it.  A plain
    function (numba's ``NUMBA_DISABLE_JIT=1`` leaves the kernels as such) is called.
    """
    overloads = getattr(kernel, "overloads", None)  # None: a plain function
    if overloads is not None and not overloads:
        signature = tuple(kernel.typeof_pyval(a) for a in args)
        with llvm_options():
            kernel.compile(signature)
    return kernel(*args)
