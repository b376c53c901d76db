"""Sim 6 (tracking Sim 5's mean throw): the claim, the exact evaluation, CRN, saved plots."""

from __future__ import annotations

import json

import matplotlib.pyplot as plt
import numpy as np
import pytest

from ofc_mj import simulate, solve
from ofc_mj.evaluate import evaluate
from ofc_mj.sims import sim5_throwing as sim5
from ofc_mj.sims import sim6_tracking_throw as sim6
from ofc_mj.sims.base import ENGINES, load_result, save_result

REQUIRED = ("total_cost_optimal", "total_cost_tracking", "ball_landing_std_m_optimal",
            "ball_landing_std_m_tracking", "effort_optimal", "effort_tracking")
#: Exact moment propagation vs the solver's cost-to-go: two exact computations of the
#: same number, different rounding (~1e-13 observed over 90 steps).
EXACT_RTOL = 1e-9


@pytest.fixture(scope="module")
def result():
    return sim6.run(sim6.Config.quick(), seed=5)


@pytest.fixture(scope="module")
def problems():
    task = sim5.ThrowTask()
    tp5 = sim5.build(task)
    sol5 = solve(tp5.problem)
    steps = sim6.tracking_steps(task.T, 10)
    desired, targets = sim6.tracking_targets(task, tp5, sol5, steps)
    tp6 = sim6.build_tracking(task, steps, targets)
    return task, tp5, sol5, tp6, solve(tp6.problem), steps, desired


def test_summary_has_required_keys(result):
    s = result.summary()
    for key in ("sim", "seed", "quick", "config", "expected_cost", "metrics", "claims",
                "runtime_s", "versions"):
        assert key in s
    assert s["sim"] == "sim6"
    assert set(s["metrics"]) == set(ENGINES)
    for e in ENGINES:
        for k in REQUIRED:
            assert isinstance(s["metrics"][e][k], float), (e, k)
    assert set(s["expected_cost"]) == {"optimal", "tracking", "tracking_own_task"}
    json.dumps(s, allow_nan=False)


def test_task_optimal_controller_has_the_lower_sim5_cost(result):
    # Theory: Sim 5's controller minimises the expected Sim 5 cost; the Monte Carlo
    # difference under common random numbers is far outside its paired standard error.
    c = result.claim("optimal_lower_task_cost")
    assert c.holds
    for e in ENGINES:
        m = result.metrics[e]
        assert m["total_cost_optimal"] < m["total_cost_tracking"]
        assert c.values[e]["difference"] == m["total_cost_difference"]
    assert result.expected_cost["optimal"] < result.expected_cost["tracking"]


def test_evaluate_reproduces_the_solver_cost(problems):
    _, tp5, sol5, tp6, sol6, _, _ = problems
    for tp, sol in ((tp5, sol5), (tp6, sol6)):
        ev = evaluate(tp.problem, sol.L, sol.K)
        np.testing.assert_allclose(ev.cost, sol.cost, rtol=EXACT_RTOL)
        np.testing.assert_allclose(ev.x_mean, sol.x_mean, rtol=EXACT_RTOL, atol=1e-12)
        assert ev.task_cost + ev.effort_cost == pytest.approx(ev.cost, rel=1e-12)


def test_evaluate_matches_monte_carlo_for_the_tracking_controller(problems):
    _, tp5, _, _, sol6, _, _ = problems
    ev = evaluate(tp5.problem, sol6.L, sol6.K)
    traj = simulate(tp5.problem, sol6, n_trials=400, rng=11)
    sem = traj.cost.std(ddof=1) / np.sqrt(traj.cost.size)
    # the mean of 400 trial costs has standard error sem; 4 SE: false alarm rate 6e-5
    assert abs(traj.cost.mean() - ev.cost) < 4 * sem
    # and the exact state covariance at release against the sample covariance:
    # var of a sample variance is ~2 s^4 / N, so 4 SE = 4 sqrt(2/N) relative
    pos = tp5.plant.position_index
    r = tp5.release - 1
    mc = np.var(traj.x[:, r][:, pos], axis=0, ddof=1)
    exact = np.diag(ev.x_cov[r][np.ix_(pos, pos)])
    np.testing.assert_allclose(mc, exact, rtol=4 * np.sqrt(2 / 400))


def test_both_problems_share_the_layout(problems):
    task, tp5, _, tp6, _, steps, desired = problems
    sim6.check_same_layout(tp5, tp6)
    assert tp6.task.stop is None and len(tp6.task.constraints) == 10
    other = sim5.build(sim5.ThrowTask(start=(0.9, 0.3)))
    with pytest.raises(ValueError, match="x1"):
        sim6.check_same_layout(tp5, other)
    np.testing.assert_array_equal(steps, np.arange(9, 91, 9))
    assert desired.shape == (10, 2)


def test_target_adjustment_brings_the_tracking_mean_closer(problems):
    task, tp5, sol5, _, sol6, steps, desired = problems
    pos = tp5.plant.position_index

    def miss(sol):
        return np.abs(sol.x_mean[steps - 1][:, pos] - desired).max()

    _, adjusted = sim6.tracking_targets(task, tp5, sol5, steps, iterations=3)
    sol_adj = solve(sim6.build_tracking(task, steps, adjusted).problem)
    assert miss(sol_adj) < 0.5 * miss(sol6)


def test_common_random_numbers_across_controllers(result):
    for e in ENGINES:
        a = result.data[f"{e}_optimal_hand_paths"]
        b = result.data[f"{e}_tracking_hand_paths"]
        np.testing.assert_array_equal(a[:, 0], b[:, 0])  # same initial states
        assert not np.array_equal(a[:, -1], b[:, -1])


def test_same_seed_gives_identical_summaries(result):
    again = sim6.run(sim6.Config.quick(), seed=5)
    s1, s2 = result.summary(), again.summary()
    s1.pop("runtime_s")
    s2.pop("runtime_s")
    assert s1 == s2


def test_plot_from_saved_result(result, tmp_path):
    save_result(result, tmp_path)
    figs = sim6.plot(load_result(tmp_path))
    assert set(figs) == {"paths", "variance", "effort"}
    for fig in figs.values():
        assert fig.axes
        assert any("engine:" in t.get_text() for t in fig.texts)
        plt.close(fig)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: sim6.Config(n_trials=0), "n_trials"),
        (lambda: sim6.Config(n_points=91), "n_points"),
        (lambda: sim6.Config(target_iterations=-1), "target_iterations"),
        (lambda: sim6.Config(task=None), "task"),
        (lambda: sim6.run(sim6.Config.quick(), seed=0, engine="x"), "engine"),
        (lambda: evaluate(sim5.build(sim5.ThrowTask()).problem, np.zeros((3, 2, 2)),
                          np.zeros(1)), "L must have shape"),
    ],
)
def test_errors(make, match):
    with pytest.raises(ValueError, match=match):
        make()


@pytest.mark.slow
def test_paper_size_claim():
    res = sim6.run(sim6.Config(), seed=0)
    assert res.claim("optimal_lower_task_cost").holds
