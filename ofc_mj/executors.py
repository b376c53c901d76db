"""Independent pieces of work on a ``concurrent.futures.Executor``.

Sweeps (sim3's passage-time candidates, sim7's M, sim9's frequencies, sim10's
seeds, ``ofc-mj run all``) are lists of named, independent *pieces*: a
module-level function and its arguments, each carrying its own seed, so the
result never depends on which worker ran it or in what order.  They run on

* no executor (``executor=None``): in this process, one after another;
* a local process pool (:func:`make_executor` with ``workers=N``);
* a Dask distributed cluster (``dask="tcp://host:port"``; the optional extra
  ``ofc_mj[distributed]``), through ``Client.get_executor()``.

There is no scheduler of ours: submission, completion and failure are the
executor's.  :func:`run_pieces` keeps every piece that finished; a piece that
raised, or whose worker died, is reported by name in :class:`PieceError`
(which carries the finished results).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import dataclasses
import os
import traceback
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["Piece", "PieceError", "make_executor", "piece_seed", "run_pieces"]

#: Seconds to wait for a Dask scheduler before giving up.
DASK_TIMEOUT_S = 30


@dataclasses.dataclass(frozen=True)
class Piece:
    """One independent unit of work: ``fn(*args, **kwargs)``, known by ``name``.

    ``fn`` must be a module-level function (picklable by reference) so that
    process pools and Dask workers can run it.
    """

    name: str
    fn: Callable[..., Any]
    args: tuple = ()
    kwargs: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def __call__(self):
        return self.fn(*self.args, **dict(self.kwargs))


class PieceError(RuntimeError):
    """Some pieces failed.

    Attributes:
      failures: ``{name: message}`` of each failed piece (traceback text included).
      results: ``{name: value}`` of the pieces that finished.
    """

    def __init__(self, failures: Mapping[str, str], results: Mapping[str, Any]):
        self.failures = dict(failures)
        self.results = dict(results)
        first = next(iter(self.failures.items()))
        summary = first[1].strip().splitlines()[-1] if first[1].strip() else "failed"
        super().__init__(
            f"{len(self.failures)} of {len(self.failures) + len(self.results)} pieces failed: "
            f"{', '.join(self.failures)} (first: {first[0]}: {summary})"
        )


def piece_seed(seed: int, *keys: int | str) -> int:
    """A seed for one piece, from the run's seed and the piece's identity.

    Uses ``numpy.random.SeedSequence``, so pieces get independent streams and the
    value depends only on ``(seed, keys)``, never on the worker or the order.
    """
    words = [int(seed)]
    for k in keys:
        if isinstance(k, str):
            words.extend(k.encode("utf-8"))
        else:
            words.append(int(k))
    return int(np.random.SeedSequence(words).generate_state(1, dtype=np.uint64)[0] >> 1)


def _check_workers(workers) -> int:
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)):
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    if workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers}")
    return int(workers)


@contextlib.contextmanager
def make_executor(
    *, workers: int | None = None, dask: str | None = None, timeout: float | None = None
) -> Iterator[cf.Executor | None]:
    """An executor for :func:`run_pieces`, closed on exit.

    Args:
      workers: size of the local process pool; ``1`` runs in this process
        (yields None); default: the number of CPUs.  Ignored with ``dask``.
      dask: address of a Dask scheduler (e.g. ``"tcp://127.0.0.1:8786"``).
      timeout: seconds to wait for the scheduler to answer (default
        :data:`DASK_TIMEOUT_S`).

    Raises:
      ValueError: ``workers`` not a positive integer.
      ImportError: ``dask`` given but the ``distributed`` package is missing.
      ConnectionError: nothing answers at ``dask`` within ``timeout`` seconds.
    """
    if dask is not None:
        timeout = DASK_TIMEOUT_S if timeout is None else float(timeout)
        try:
            from distributed import Client
        except ImportError as exc:  # pragma: no cover - depends on the extra
            raise ImportError(
                "--dask needs the 'distributed' package: pip install 'ofc_mj[distributed]'"
            ) from exc
        try:
            client = Client(dask, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise ConnectionError(
                f"no Dask scheduler answered at {dask!r} within {timeout:g} s ({exc})"
            ) from None
        try:
            yield client.get_executor()
        finally:
            client.close()
        return
    workers = (os.cpu_count() or 1) if workers is None else _check_workers(workers)
    if workers == 1:
        yield None
        return
    with cf.ProcessPoolExecutor(max_workers=workers) as pool:
        yield pool


def run_pieces(
    pieces: Sequence[Piece],
    *,
    executor: cf.Executor | None = None,
    progress: Callable[[str], None] | None = None,
    on_done: Callable[[str, Any], None] | None = None,
) -> dict[str, Any]:
    """Run ``pieces``; return ``{name: result}`` in the order of ``pieces``.

    Args:
      pieces: the pieces (names unique).
      executor: where to run them (None: here, in order).
      progress: called with a piece's name when it finishes.
      on_done: called with ``(name, result)`` as each piece succeeds (in
        completion order), e.g. to write results while the others run.

    Raises:
      PieceError: naming every piece that raised or whose worker died; it
        carries the results of the pieces that finished.
    """
    names = [p.name for p in pieces]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ValueError(f"piece names must be unique, repeated: {dup}")
    results: dict[str, Any] = {}
    failures: dict[str, str] = {}
    if executor is None:
        for piece in pieces:
            try:
                results[piece.name] = piece()
            except Exception:
                failures[piece.name] = traceback.format_exc()
            else:
                if on_done is not None:
                    on_done(piece.name, results[piece.name])
            if progress is not None:
                progress(piece.name)
    else:
        futures = {executor.submit(p.fn, *p.args, **dict(p.kwargs)): p.name for p in pieces}
        for fut in cf.as_completed(futures):
            name = futures[fut]
            try:
                results[name] = fut.result()
            except Exception as exc:  # the piece raised, or its worker died
                text = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
                failures[name] = f"{type(exc).__name__}: {exc}\n{text}"
            else:
                if on_done is not None:
                    on_done(name, results[name])
            if progress is not None:
                progress(name)
    ordered = {n: results[n] for n in names if n in results}
    if failures:
        raise PieceError({n: failures[n] for n in names if n in failures}, ordered)
    return ordered
