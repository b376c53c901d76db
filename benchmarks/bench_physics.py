"""Closed-loop MuJoCo throughput vs open-loop ``mujoco.rollout``, in one process.

The notes' via-point task on the 2D point mass (via point at T/2, end point at
T, stopping), solved with ``ofc_mj.solve``, executed for 1,000 trials by
``ofc_mj.physics.run`` (batched MuJoCo stepping, estimator, delay buffer,
noise injection) and, as the yardstick, the same model, horizon and number of
trials stepped open-loop by ``mujoco.rollout.rollout`` with the mean controls.
Both use the same number of threads.  Throughput is trial-steps per second;
the ratio closed/open is what the README reports (target: >= 0.3).

    python benchmarks/bench_physics.py [--trials 1000] [--repeats 5] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import mujoco
import mujoco.rollout
import numpy as np

import ofc_mj
from ofc_mj import physics, plants, tasks
from ofc_mj.sims.common import POINT_MASS, load_linear_plant


def via_point_task(filter_order: int, T: int = 100):
    plant, model = load_linear_plant("point_mass_2d", filter_order=filter_order)
    cons = [tasks.point(plant, T // 2, [0.1, 0.1]), tasks.point(plant, T, [0.2, 0.0])]
    task = tasks.Task(T, cons, r=POINT_MASS.r)
    noise = tasks.NoiseModel(POINT_MASS.sigma_u, POINT_MASS.sigma_s)
    delay = POINT_MASS.delay if filter_order == 2 else 0
    return plant, tasks.build(model, plant, task, noise, delay=delay)


def _median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bench(filter_order: int, *, n_trials: int, repeats: int, nthread: int) -> dict:
    plant, tp = via_point_task(filter_order)
    sol = ofc_mj.solve(tp.problem)
    T = tp.problem.T
    noise = ofc_mj.draw_noise(tp.problem, n_trials, rng=0)
    closed = _median_time(
        lambda: physics.run(tp, sol, noise=noise, nthread=nthread), repeats
    )

    mjm = plant.model
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    data = [mujoco.MjData(mjm) for _ in range(nthread)]
    d0 = plant.make_data(plant.x0)
    state0 = np.empty(mujoco.mj_stateSize(mjm, spec))
    mujoco.mj_getState(mjm, d0, state0, spec)
    init = np.tile(state0, (n_trials, 1))
    ctrl = np.tile(np.asarray(sol.u_mean)[None], (n_trials, 1, 1))
    # rollout cannot run the Python activation callback of the second-order
    # filter in its threads: time it without (the same physics work per step).
    with plants.act_dyn_callback_uninstalled():
        mujoco.rollout.rollout(mjm, data, init, ctrl)  # warm-up
        opened = _median_time(lambda: mujoco.rollout.rollout(mjm, data, init, ctrl), repeats)
    steps = n_trials * (T - 1)
    return {
        "task": f"via-point, point_mass_2d filter_order={filter_order}, "
        f"delay={tp.delay}, n={tp.problem.n}, T={T}",
        "n_trials": n_trials,
        "nthread": nthread,
        "closed_loop_s": closed,
        "open_loop_rollout_s": opened,
        "closed_loop_trial_steps_per_s": steps / closed,
        "open_loop_trial_steps_per_s": steps / opened,
        "ratio_closed_over_open": opened / closed,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--nthread", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    rows = [bench(k, n_trials=args.trials, repeats=args.repeats, nthread=args.nthread)
            for k in (2, 1)]
    print(f"{'task':62s} {'closed (steps/s)':>17s} {'rollout (steps/s)':>18s} {'ratio':>6s}")
    for r in rows:
        print(f"{r['task']:62s} {r['closed_loop_trial_steps_per_s']:17.3g} "
              f"{r['open_loop_trial_steps_per_s']:18.3g} {r['ratio_closed_over_open']:6.2f}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
