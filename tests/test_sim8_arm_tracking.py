"""Tests of Sim 8 (tracking controllers built from the Sim 7 optimum, under Sim 7's cost)."""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses

import matplotlib.pyplot as plt
import numpy as np
import pytest

from ofc_mj import physics, simulate, solve
from ofc_mj.sims import sim7_arm_synergy as sim7
from ofc_mj.sims import sim8_arm_tracking as sim8
from ofc_mj.sims.base import load_result, save_result

REQUIRED = ("endpoint_var_at_targets_m2", "task_cost", "total_cost", "effort_cost", "effort")
SMALL = sim8.Config(n_trials=40)


@pytest.fixture(scope="module")
def result():
    return sim8.run(sim8.Config.quick(), seed=0, engine="both")


def _summary(res):
    s = res.summary()
    s.pop("runtime_s")
    return s


def test_quick_summary_has_required_keys(result):
    s = result.summary()
    for key in ("sim", "seed", "quick", "config", "expected_cost", "metrics", "claims",
                "runtime_s", "versions"):
        assert key in s
    assert s["sim"] == "sim8"
    assert set(s["metrics"]) == {"linear", "mujoco"}
    for e in ("linear", "mujoco"):
        assert set(s["metrics"][e]) == set(sim8.CONTROLLERS)
        for c in sim8.CONTROLLERS:
            for key in REQUIRED:
                assert np.isfinite(s["metrics"][e][c][key]), (e, c, key)
    for c in sim8.CONTROLLERS:
        assert "total_cost_exact" in s["metrics"]["linear"][c]
    assert set(s["expected_cost"]) == set(sim8.CONTROLLERS)
    ids = {c["id"] for c in s["claims"]}
    assert ids == {"task_optimal_lowest_cost_exact", "task_optimal_lowest_cost_mc"}


def test_task_optimal_has_lowest_cost(result):
    # Exact expected costs (linear model): the optimum of the Sim 7 problem cannot be beaten
    # by any other controller of the same problem (theory), and the numbers are exact.
    exact = result.claim("task_optimal_lowest_cost_exact")
    assert exact.holds, exact.values
    # Monte Carlo with common random numbers: the smallest expected paired difference
    # (track_endpoint, about 9 % of the cost) is ~50 standard errors of the paired mean at
    # N = 300, so the MC ordering of the optimum is not decided by chance.
    mc = result.claim("task_optimal_lowest_cost_mc")
    assert mc.holds, mc.values


def test_exact_cost_of_task_optimal_is_solver_cost(result):
    m = result.metrics["linear"]["task_optimal"]
    assert m["total_cost_exact"] == pytest.approx(m["own_task_expected_cost"], rel=1e-9)
    assert m["task_cost_exact"] + m["effort_cost_exact"] == pytest.approx(m["total_cost_exact"])


def test_monte_carlo_costs_match_exact(result):
    # The MC mean of N = 300 i.i.d. trial costs is within 4 standard errors of its
    # expectation (the exact value) except with probability ~6e-5 per controller.
    for c in sim8.CONTROLLERS:
        m = result.metrics["linear"][c]
        assert abs(m["total_cost"] - m["total_cost_exact"]) < 4 * m["total_cost_sem"], c


def test_engines_agree(result):
    # The arm is linear: MuJoCo and the linear model give the same trajectories to
    # finite-difference accuracy with the same noise draws.
    for c in sim8.CONTROLLERS:
        a, b = result.metrics["linear"][c], result.metrics["mujoco"][c]
        assert b["total_cost"] == pytest.approx(a["total_cost"], rel=1e-6)


def test_open_loop_replays_mean_controls_in_both_engines():
    tp = sim7.build_task(sim8.Config(), 2)
    sol = solve(tp.problem)
    ol = sim8.open_loop_controller(tp, sol.u_mean)
    assert ol.L.shape == sol.L.shape and ol.K.shape == sol.K.shape
    lin = simulate(tp.problem, ol, n_trials=3, rng=1)
    mj = physics.run(tp, ol, n_trials=3, rng=1)
    for traj in (lin, mj):
        np.testing.assert_allclose(traj.u, np.broadcast_to(sol.u_mean, traj.u.shape),
                                   rtol=1e-12, atol=1e-9)
    # the multiplicative noise still acts: the trials differ
    assert np.ptp(lin.x[:, -1, 0]) > 0
    with pytest.raises(ValueError, match="u must have shape"):
        sim8.open_loop_controller(tp, sol.u_mean[1:])


def test_tracking_tasks_put_a_target_at_every_step():
    tp = sim7.build_task(sim8.Config(), 2)
    sol = solve(tp.problem)
    T = tp.problem.T
    plant = tp.plant
    for level, idx in (("endpoint", None), ("joints", plant.position_index),
                       ("forces", plant.force_index)):
        tk = sim8.tracking_task(tp, sol.x_mean, level, r=sim8.Config().r)
        Q = tk.problem.Q
        assert Q.shape == (T, tp.problem.n, tp.problem.n)
        assert all(np.any(Q[t]) for t in range(1, T))
        # zero error on the mean path of the task-optimal controller: z' Q z = 0
        # (the targets are that path); 1/(P+2) with P = T targets
        err = np.einsum("ti,tij,tj->t", sol.x_mean, Q, sol.x_mean)
        np.testing.assert_allclose(err, 0, atol=1e-12 * np.abs(Q).max())
        if idx is not None:
            j = int(np.asarray(idx)[0])
            gain = 1.0 if level == "joints" else float(plant.force_gain[0])
            assert Q[10][j, j] == pytest.approx(gain**2 / (T + 2))
    with pytest.raises(ValueError, match="level"):
        sim8.tracking_task(tp, sol.x_mean, "velocities", r=1e-5)
    with pytest.raises(ValueError, match="x_mean"):
        sim8.tracking_task(tp, sol.x_mean[1:], "endpoint", r=1e-5)


def test_deterministic():
    a = sim8.run(SMALL, seed=4)
    b = sim8.run(SMALL, seed=4)
    assert _summary(a) == _summary(b)


def test_executor_matches_serial():
    serial = sim8.run(SMALL, seed=1)
    with cf.ProcessPoolExecutor(2) as pool:
        parallel = sim8.run(SMALL, seed=1, executor=pool)
    assert _summary(parallel) == _summary(serial)
    for k in serial.data:
        np.testing.assert_array_equal(serial.data[k], parallel.data[k])


def test_subset_and_other_M():
    cfg = dataclasses.replace(SMALL, M=3, controllers=("task_optimal", "open_loop"))
    res = sim8.run(cfg, seed=0, engine="linear")
    assert set(res.metrics["linear"]) == {"task_optimal", "open_loop"}
    assert res.claim("task_optimal_lowest_cost_exact").holds


def test_plot_from_saved_result(result, tmp_path):
    save_result(result, tmp_path)
    loaded = load_result(tmp_path)
    figs = sim8.plot(loaded)
    assert set(figs) == {"costs", "endpoint_variance"}
    for fig in figs.values():
        assert fig.axes
        plt.close(fig)


def test_config_errors():
    with pytest.raises(ValueError, match="controllers"):
        sim8.run(sim8.Config(controllers=("task_optimal", "pid")), seed=0)
    with pytest.raises(ValueError, match="controllers"):
        sim8.run(sim8.Config(controllers=()), seed=0)
    with pytest.raises(ValueError, match="M"):
        sim8.run(sim8.Config(M=0), seed=0)
    with pytest.raises(ValueError, match="sim8.Config"):
        sim8.run(sim7.Config(), seed=0)
