r"""Benchmark: ofc_mj.refine against ofc_mj.solve on the notes' via-point task.

Problems (the README's API example, built with ``plants.load("point_mass_2d",
filter_order=1)``, ``linearize.linearize``, ``tasks.Task`` with two ``tasks.point``
constraints and ``tasks.build``; ``encoding="state"``, T = 60):

  (a) no extra delay, n = 10;
  (b) with d = 4 extra steps of sensory delay (``ofc_mj.augment_delay``), n = 34;

each without internal noise and with internal noise ``level`` times the sensory
noise on every entry of the estimate (``E0`` of :mod:`ofc_mj.sims.internal_noise`;
zero on the delay buffer).  ``refine`` starts from ``solve``'s solution and runs with
its defaults; the ratio is refine's time over solve's (both timed in this process,
interleaved, medians of ``--repeat`` runs; the JSON has the minima too).  ``--gap``
also runs refine much longer (``tol=1e-10``, 2000 iterations) and reports the cost
the default leaves above that (relative).

    python benchmarks/bench_refine.py [--repeat 7] [--level 0.5] [--gap] [--json out.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import warnings

from bench_solver import timed_interleaved  # (this folder: the scripts run from it)

from ofc_mj import augment_delay, linearize, plants, refine, solve, tasks
from ofc_mj.controller import ConvergenceWarning
from ofc_mj.sims.internal_noise import internal_noise_matrix


def viapoint(level: float, delay: int):
    """The README's via-point problem with internal noise ``level``, ``delay`` extra steps."""
    plant = plants.load("point_mass_2d", filter_order=1)
    model = linearize.linearize(plant, qpos=[0.0, 0.0])
    T = 60
    task = tasks.Task(T, [tasks.point(plant, T // 2, [0.1, 0.1]),
                          tasks.point(plant, T, [0.2, 0.0])], r=0.002)
    tp = tasks.build(model, plant, task, tasks.NoiseModel(sigma_u=0.4, sigma_s=0.4), delay=0,
                     encoding="state")
    base = dataclasses.replace(tp.problem, E0=internal_noise_matrix(tp, level))
    return augment_delay(base, delay).problem if delay else base


HEADER = (f"{'case':30s} {'n':>3s} | {'solve':>7s} | {'refine':>8s} {'it':>3s} {'ratio':>6s} | "
          f"{'improvement':>11s} {'gap':>8s}")


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7, help="runs per timing (median)")
    ap.add_argument("--level", type=float, default=0.5,
                    help="internal noise, in units of the sensory noise")
    ap.add_argument("--gap", action="store_true", help="also measure the cost left (slow)")
    ap.add_argument("--json", type=pathlib.Path, default=None, help="write results here")
    args = ap.parse_args(argv)

    cases = {f"a_viapoint_n10_level{lv:g}": (lv, 0) for lv in (0.0, args.level)}
    cases |= {f"b_viapoint_delay4_n34_level{lv:g}": (lv, 4) for lv in (0.0, args.level)}
    warm = viapoint(args.level, 0)
    refine(warm, solve(warm))  # warm-up (imports, compiled-code caches)
    print(f"times in ms (median of {args.repeat} interleaved runs)")
    print(HEADER)
    results = {}
    for name, (level, delay) in cases.items():
        pr = viapoint(level, delay)
        sol = solve(pr)
        (solve_t, refine_t), (_, ref) = timed_interleaved(
            [lambda pr=pr: solve(pr), lambda pr=pr, sol=sol: refine(pr, sol)], args.repeat)
        row = dict(n=pr.n, T=pr.T, level=level, solve_ms=1e3 * solve_t[0],
                   refine_ms=1e3 * refine_t[0], ratio=refine_t[0] / solve_t[0],
                   solve_ms_min=1e3 * solve_t[1], refine_ms_min=1e3 * refine_t[1],
                   refine_iterations=ref.iterations, refine_converged=ref.converged,
                   solve_cost=sol.cost, refine_cost=ref.cost,
                   relative_improvement=ref.relative_change)
        gap = ""
        if args.gap:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ConvergenceWarning)
                long = refine(pr, sol, tol=1e-10, max_iter=2000)
            row["long_cost"] = long.cost
            row["long_iterations"] = long.iterations
            row["cost_left"] = (ref.cost - long.cost) / long.cost
            gap = f"{row['cost_left']:8.1e}"
        results[name] = row
        print(f"{name:30s} {pr.n:3d} | {row['solve_ms']:7.2f} | {row['refine_ms']:8.2f} "
              f"{ref.iterations:3d} {row['ratio']:6.1f} | {100 * ref.relative_change:10.2f}% "
              f"{gap}")
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2))
    return results


if __name__ == "__main__":
    main()
