r"""Benchmark: ofc_mj.controller.solve against the straightforward numpy port.

Problems (both from ``tests/data/a_viapoint_first_order.json``, the notes'
via-point task with a first-order force filter, T = 60):

  (a) as stored, n = 10;
  (b) with d = 4 extra steps of sensory delay, n = 10 + 4 p = 34, built here by
      hand: ``x~_t = [x_t; H x_{t-4}; H x_{t-3}; H x_{t-2}; H x_{t-1}]``,
      ``H~ = [0, I, 0, 0, 0]`` (extracts the oldest reading), ``A~`` maps
      ``x -> A x`` and shifts the buffer, putting ``H x_t`` last, ``B~ = [B; 0]``,
      ``Q~_t = blkdiag(Q_t, 0)``, ``D0`` unchanged, ``x1~ = [x1; H x1; ...; H x1]``
      (a body at rest before the movement), ``S1~ = 0``.

The baseline is ``tests/reference_solver.py`` (a transcription of
``kalman_lqg.m``: one product per term, ``pinv`` for both gains, its own stopping
rule ``|dcost| < 1e-15``).  ``solve`` uses its defaults (gains converged to a
relative 1e-10), which takes a few more iterations, so the table shows the
reference both with its own stopping rule and run for the same number of
iterations as ``solve`` (``ref @ it``: the same work and the same answer).
All run in this process, interleaved (so that all see the same machine load);
each time is the median of ``--repeat`` runs (the JSON also has the minima).

    python benchmarks/bench_solver.py [--repeat 7] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import pathlib
import statistics
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from reference_solver import kalman_lqg  # noqa: E402

from ofc_mj.controller import solve  # noqa: E402
from ofc_mj.problem import Problem  # noqa: E402

DATA = ROOT / "tests" / "data" / "a_viapoint_first_order.json"


def viapoint_problem() -> Problem:
    inp = json.loads(DATA.read_text())["inputs"]

    def arr(key):
        a = np.array(inp[key], dtype=float)
        return None if a.ndim == 0 and a == 0 else a

    return Problem(
        arr("A"), arr("B"), arr("H"), arr("Q"), arr("R"),
        C=arr("C"), C0=arr("C0"), D=arr("D"), D0=arr("D0"), E0=arr("E0"),
        x1=arr("X1"), S1=arr("S1"),
    )  # fmt: skip


def delayed(pr: Problem, d: int) -> Problem:
    """Augment a time-invariant problem with d extra steps of sensory delay (by hand)."""
    if np.any(pr.D) or np.any(pr.S1):
        raise ValueError("delayed() here handles D = 0 and S1 = 0 only (enough for the benchmark)")
    A, B, H = pr.A[0], pr.B[0], pr.H[0]
    n, m, p = pr.n, pr.m, pr.p
    N = n + d * p
    At = np.zeros((N, N))
    At[:n, :n] = A
    for j in range(d - 1):  # buffer block j+1 moves to block j
        At[n + j * p : n + (j + 1) * p, n + (j + 1) * p : n + (j + 2) * p] = np.eye(p)
    At[n + (d - 1) * p :, :n] = H  # newest reading H x_t
    Bt = np.zeros((N, m))
    Bt[:n] = B
    Ht = np.zeros((p, N))
    Ht[:, n : n + p] = np.eye(p)  # oldest reading H x_{t-d}
    Qt = np.zeros((pr.T, N, N))
    Qt[:, :n, :n] = pr.Q
    x1 = np.concatenate([pr.x1, np.tile(H @ pr.x1, d)])
    pad = np.zeros((d * p, 1))
    return Problem(
        At, Bt, Ht, Qt, pr.R[0],
        C=pr.C, C0=np.vstack([pr.C0, pad]) if pr.C0.size else None,
        D0=pr.D0, E0=np.vstack([pr.E0, pad]) if pr.E0.size else None,
        x1=x1, S1=np.zeros((N, N)),
    )  # fmt: skip


def timed_interleaved(fns, repeat: int):
    """Median and minimum wall time of each function, the runs interleaved so that
    all see the same machine load; returns ([(median, min)], [last output])."""
    times = [[] for _ in fns]
    outs = [None] * len(fns)
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            t0 = time.perf_counter()
            outs[i] = fn()
            times[i].append(time.perf_counter() - t0)
    return [(statistics.median(t), min(t)) for t in times], outs


HEADER = (
    f"{'case':22s} {'n':>3s} | {'reference':>9s} {'it':>2s} | {'solve':>7s} {'it':>2s} "
    f"{'ratio':>5s} | {'ref @ it':>8s} {'ratio':>5s} | {'d cost':>7s}"
)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7, help="runs per timing (median)")
    ap.add_argument("--json", type=pathlib.Path, default=None, help="write results here")
    args = ap.parse_args(argv)

    base = viapoint_problem()
    cases = {"a_viapoint_n10": base, "b_viapoint_delay4_n34": delayed(base, 4)}
    solve(base)  # warm-up (imports, compiled-code cache)
    results = {}
    print(f"times in ms (median of {args.repeat} interleaved runs)")
    print(HEADER)
    for name, pr in cases.items():
        it_fast = solve(pr).iterations
        (ref_t, fast_t, same_t), (ref, sol, _) = timed_interleaved(
            [
                lambda pr=pr: kalman_lqg(pr),  # its own stopping rule
                lambda pr=pr: solve(pr),
                lambda pr=pr, k=it_fast: kalman_lqg(pr, niter=k),  # solve's iteration count
            ],
            args.repeat,
        )
        row = dict(
            n=pr.n,
            T=pr.T,
            reference_ms=1e3 * ref_t[0],
            reference_iterations=ref.iterations,
            solve_ms=1e3 * fast_t[0],
            solve_iterations=sol.iterations,
            ratio=ref_t[0] / fast_t[0],
            reference_same_iterations_ms=1e3 * same_t[0],
            ratio_same_iterations=same_t[0] / fast_t[0],
            reference_ms_min=1e3 * ref_t[1],
            solve_ms_min=1e3 * fast_t[1],
            reference_same_iterations_ms_min=1e3 * same_t[1],
            relative_cost_difference=abs(sol.cost - ref.cost) / abs(ref.cost),
            max_relative_L_difference=float(np.abs(sol.L - ref.L).max() / np.abs(ref.L).max()),
        )
        results[name] = row
        print(
            f"{name:22s} {pr.n:3d} | {row['reference_ms']:9.2f} {ref.iterations:2d} | "
            f"{row['solve_ms']:7.2f} {sol.iterations:2d} {row['ratio']:5.1f} | "
            f"{row['reference_same_iterations_ms']:8.2f} {row['ratio_same_iterations']:5.1f} | "
            f"{row['relative_cost_difference']:7.1e}"
        )
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2))
    return results


if __name__ == "__main__":
    main()
