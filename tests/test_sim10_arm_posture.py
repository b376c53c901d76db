"""Tests of ofc_mj.sims.sim10_arm_posture (Sim 10: learning a postural law)."""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses

import matplotlib.pyplot as plt
import mujoco
import numpy as np
import pytest

from ofc_mj import physics, solve
from ofc_mj.sims import sim10_arm_posture as sim10
from ofc_mj.sims.base import load_result, save_result
from ofc_mj.simulate import draw_noise

REQUIRED = (
    "learned_cost",
    "learned_cost_mean",
    "optimal_cost",
    "learned_over_optimal",
    "initial_cost",
)
#: Linear model vs MuJoCo under common random numbers (the arm is exactly affine, its
#: linear model from finite differences): agreement to rounding; not statistical
#: (tests/test_physics.py AGREE_RTOL).
AGREE_RTOL = 1e-6


@pytest.fixture(scope="module")
def result():
    return sim10.run(sim10.Config.quick(), seed=0, engine="both")


@pytest.fixture(scope="module")
def task():
    tp = sim10.build_task(sim10.Config.quick())
    u, x = sim10.holding_control(tp)
    return tp, u, x, tp.problem.H[0] @ x


def test_quick_summary_has_required_keys(result):
    s = result.summary()
    for key in ("sim", "seed", "quick", "config", "expected_cost", "metrics", "claims",
                "runtime_s", "versions"):
        assert key in s
    assert s["sim"] == "sim10" and set(s["metrics"]) == {"linear", "mujoco"}
    for engine in ("linear", "mujoco"):
        m = s["metrics"][engine]
        for key in REQUIRED:
            assert key in m, key
        assert len(m["learned_cost"]) == 2
    q = sim10.Config.quick()
    assert result.data["curves"].shape == (q.n_seeds, q.max_evaluations)
    assert result.data["learned_G"].shape == (2, 3, 9)
    assert result.data["optimal_G_dc"].shape == (3, 9)
    assert [c["id"] for c in s["claims"]] == [
        "learning_improves", "optimal_is_lower_bound", "structured_variability"]


def test_learning_improves_on_the_open_loop_law(result):
    # Nelder-Mead keeps its best vertex and the objective is deterministic (common random
    # numbers), so the best cost cannot rise and the initial law is the first evaluation.
    lin = result.metrics["linear"]
    curves = result.data["curves"]
    assert np.all(np.diff(curves, axis=1) <= 0)
    np.testing.assert_array_equal(curves[:, 0], lin["initial_cost_train"])
    assert np.all(np.array(lin["learned_cost_train"]) < np.array(lin["initial_cost_train"]))
    assert lin["evaluations"] == [sim10.Config.quick().max_evaluations] * 2


def test_monte_carlo_matches_exact_expected_costs(result):
    # the Monte Carlo window cost of each law (200 fresh trials) estimates the exact
    # expectation (second-moment propagation) with standard error *_sem: 4 SE (two-sided
    # normal tail 6e-5) bounds each of the 4 comparisons.
    m = result.metrics["linear"]
    for mc, se, ex in zip(m["learned_cost"], m["learned_cost_sem"], m["learned_cost_exact"],
                          strict=True):
        assert abs(mc - ex) <= 4 * se
    assert abs(m["optimal_cost"] - m["optimal_cost_exact"]) <= 4 * m["optimal_cost_sem"]
    assert abs(m["initial_cost"] - m["initial_cost_exact"]) <= 4 * m["initial_cost_sem"]


def test_engines_agree(result):
    lin, mj = result.metrics["linear"], result.metrics["mujoco"]
    for key in ("learned_cost", "optimal_cost", "initial_cost", "endpoint_sd_m_learned"):
        np.testing.assert_allclose(mj[key], lin[key], rtol=AGREE_RTOL, err_msg=key)


def test_exact_lqg_cost_is_the_solvers(task):
    tp = task[0]
    sol = solve(tp.problem)
    assert sim10.expected_cost_lqg(tp.problem, sol.L, sol.K) == pytest.approx(sol.cost,
                                                                              rel=1e-10)


def test_optimum_bounds_learned_law_without_motor_noise():
    # With sigma_u = 0 the problem is classical LQG: the solver's controller minimises
    # the expected total cost over all causal laws (the learned law sees y_1..y_{s-1}
    # when it issues u_s, as the LQG controller does), so the exact expected total cost
    # of any learned law is >= solution.cost (no Monte Carlo error: both are exact).
    config = dataclasses.replace(sim10.Config.quick(), sigma_u=0.0, max_evaluations=80,
                                 n_trials=20)
    out = sim10._learn_piece(config, 0, 123)
    tp = sim10.build_task(config)
    sol = solve(tp.problem)
    u_hold, x_hold = sim10.holding_control(tp)
    y_ref = tp.problem.H[0] @ x_hold
    learned = sim10.expected_cost_static(tp.problem, tp.const_index, out["G"], out["b"], y_ref)
    initial = sim10.expected_cost_static(tp.problem, tp.const_index, np.zeros((3, 9)), u_hold,
                                         y_ref)
    assert sol.cost <= learned
    assert sol.cost <= initial


def test_static_law_in_mujoco_equals_the_linear_loop(task):
    tp, u_hold, _, y_ref = task
    prob = tp.problem
    noise = draw_noise(prob, 15, np.random.default_rng(5))
    G = np.random.default_rng(1).normal(size=(3, 9)) * 0.02 / sim10._scales(tp)
    cost, x, u = sim10.static_law_run(prob, noise, G, u_hold, y_ref, start=100)
    tp_c, gains = sim10.static_law_controller(tp, G, u_hold, y_ref)
    tr = physics.run(tp_c, gains, noise=noise)
    np.testing.assert_allclose(tr.x, x, rtol=0, atol=AGREE_RTOL * np.abs(x).max())
    np.testing.assert_allclose(tr.u, u, rtol=0, atol=AGREE_RTOL * np.abs(u).max())
    np.testing.assert_allclose(sim10.window_cost(prob, tr.x, tr.u, 100), cost, rtol=AGREE_RTOL)
    # the law itself: u_1 = b, u_{s+1} = b - G (y_s - y*)
    np.testing.assert_allclose(u[:, 0], np.broadcast_to(u_hold, (15, 3)))
    np.testing.assert_allclose(u[:, 1:], u_hold - (tr.y[:, :-1] - y_ref) @ G.T, atol=1e-10)


def test_holding_control_holds_the_posture_in_mujoco(task):
    tp, u_hold, x_hold, _ = task
    plant = tp.plant
    data = plant.make_data(x_hold[: tp.nx])
    data.ctrl[:] = u_hold
    mujoco.mj_step(plant.model, data)
    np.testing.assert_allclose(plant.get_state(data), x_hold[: tp.nx], atol=1e-9)
    # minimum norm among the holding controls: orthogonal to the redundant direction
    # (raise both single-joint actuators, lower the double one)
    assert abs(u_hold @ np.array([1.0, 1.0, -1.0])) < 1e-9


def test_claims_are_computed_not_asserted():
    m = {"initial_minus_learned": [1.0], "initial_minus_learned_sem": [1.0],
         "learned_minus_optimal": [-3.0], "learned_minus_optimal_sem": [1.0],
         "initial_cost": 2.0, "learned_cost": [1.0], "optimal_cost": 1.5,
         "learned_over_optimal": 0.7, "joint_correlation_learned": [0.1],
         "joint_correlation_optimal": -0.5, "joint_correlation_initial": 0.0}
    assert [c.holds for c in sim10._claims({"linear": m})] == [False, False, False]


def test_plot_from_saved_result(result, tmp_path):
    save_result(result, tmp_path)
    figs = sim10.plot(load_result(tmp_path))
    assert set(figs) == {"sim10_learning", "sim10_gains", "sim10_traces"}
    for fig in figs.values():
        assert any("engine:" in t.get_text() for t in fig.texts)
        plt.close(fig)


def test_process_pool_gives_identical_results(result):
    # also the determinism check: a second run (in other processes) gives the same summary
    with cf.ProcessPoolExecutor(2) as pool:
        other = sim10.run(sim10.Config.quick(), seed=0, engine="both", executor=pool)
    a, b = result.summary(), other.summary()
    a.pop("runtime_s")
    b.pop("runtime_s")
    assert a == b
    for key, value in result.data.items():
        if key != "timing":
            np.testing.assert_array_equal(other.data[key], value, err_msg=key)


def test_config_validation():
    with pytest.raises(ValueError, match="n_trials must be an integer >= 2"):
        sim10.Config(n_trials=1)
    with pytest.raises(ValueError, match="discard_ms must leave"):
        sim10.Config(discard_ms=2000.0)
    with pytest.raises(ValueError, match="long_horizon must be >= 2"):
        sim10.Config(long_horizon=300)
    with pytest.raises(ValueError, match="sigma_u must be >= 0"):
        sim10.Config(sigma_u=-1.0)
    with pytest.raises(ValueError, match="config must be a sim10 Config"):
        sim10.run(object(), seed=0)
    tp = sim10.build_task(sim10.Config.quick())
    noise = draw_noise(tp.problem, 2, 0)
    with pytest.raises(ValueError, match="G must have shape"):
        sim10.static_law_run(tp.problem, noise, np.zeros((3, 8)), np.zeros(3), np.zeros(9))
