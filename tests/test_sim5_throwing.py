"""Sim 5 (throwing): quick runs in both engines, the ball's MuJoCo flight, saved-result plots."""

from __future__ import annotations

import dataclasses
import json

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from ofc_mj import solve  # noqa: E402
from ofc_mj.sims import sim5_throwing as sim5  # noqa: E402
from ofc_mj.sims.base import ENGINES, load_result, save_result  # noqa: E402

#: The plant is exactly affine and its linear model comes from finite differences of
#: MuJoCo's step (linearize: ~1e-13 per entry), so under common random numbers the two
#: engines agree to rounding; 1e-6 relative is the project's engine-agreement bound
#: (tests/test_physics.py AGREE_RTOL).
AGREE_RTOL = 1e-6
#: A free ball in MuJoCo's Euler step: v' = v, p' = p + dt v, so 50 steps give
#: p + 0.5 v up to 50 roundings of |p| ~ 2 m (~1e-14); the brief's bound is 1e-9.
FLIGHT_ATOL = 1e-9
REQUIRED = ("ball_landing_std_m", "release_position_std_m", "ball_landing_std_if_independent_m",
            "ball_landing_mean_m", "release_mean_m")


@pytest.fixture(scope="module")
def result():
    return sim5.run(sim5.Config.quick(), seed=3)


@pytest.fixture(scope="module")
def solved():
    tp = sim5.build(sim5.ThrowTask())
    return tp, solve(tp.problem)


def test_summary_has_required_keys(result):
    s = result.summary()
    for key in ("sim", "seed", "quick", "config", "expected_cost", "metrics", "claims",
                "runtime_s", "versions"):
        assert key in s
    assert s["sim"] == "sim5" and s["seed"] == 3
    assert set(s["metrics"]) == set(ENGINES)
    for e in ENGINES:
        for k in REQUIRED:
            assert k in s["metrics"][e], (e, k)
        assert isinstance(s["metrics"][e]["ball_landing_std_m"], float)
        assert len(s["metrics"][e]["ball_landing_mean_m"]) == 2
    assert isinstance(s["expected_cost"], float)
    json.dumps(s, allow_nan=False)


def test_claim_is_computed_from_the_metrics(result):
    c = result.claim("covariation_reduces_ball_error")
    assert isinstance(c.holds, bool)
    m = result.metrics
    want = all(
        m[e]["ball_landing_std_m"] < m[e]["ball_landing_std_if_independent_m"] for e in ENGINES
    )
    assert c.holds == want
    for e in ENGINES:
        assert c.values[e]["ball_landing_std_m"] == result.metrics[e]["ball_landing_std_m"]


def test_mujoco_ball_lands_at_p_plus_half_v_of_its_release_state(result):
    d = result.data
    p, v = d["mujoco_release_pos"], d["mujoco_release_vel"]
    np.testing.assert_allclose(d["mujoco_landing"], p + 0.5 * v, rtol=0, atol=FLIGHT_ATOL)
    # and the ball path really starts at the release point and moves in MuJoCo
    paths = d["mujoco_ball_paths"]
    np.testing.assert_array_equal(paths[:, 0], p[: paths.shape[0]])


def test_fly_is_free_flight_for_the_ball_and_the_linear_model_for_the_hand(solved):
    tp, _ = solved
    plant, model = sim5.load_plant()
    rng = np.random.default_rng(0)
    x = rng.normal(size=(5, plant.nx))
    out = sim5.fly(plant, x, 50)
    bp, bv = plant.ball_position_index, plant.ball_velocity_index
    np.testing.assert_allclose(out[:, -1, bp], x[:, bp] + 0.5 * x[:, bv], rtol=0, atol=FLIGHT_ATOL)
    np.testing.assert_array_equal(out[:, -1, bv], x[:, bv])
    # the hand coasts with zero control: x' = A x + c of the plant's affine model
    pred = x.copy()
    for _ in range(50):
        pred = pred @ model.A.T + model.c
    # linearize's documented 100-step prediction bound is 1e-10 relative
    np.testing.assert_allclose(out[:, -1], pred, rtol=1e-10, atol=1e-10 * np.abs(pred).max())
    assert sim5.fly(plant, x, 0).shape == (5, 1, plant.nx)


def test_engines_agree_on_landing_under_common_random_numbers(result):
    d = result.data
    np.testing.assert_allclose(d["mujoco_landing"], d["linear_landing"], rtol=AGREE_RTOL,
                               atol=AGREE_RTOL)
    for k in ("ball_landing_std_m", "ball_landing_std_if_independent_m",
              "release_position_std_m"):
        np.testing.assert_allclose(result.metrics["mujoco"][k], result.metrics["linear"][k],
                                   rtol=AGREE_RTOL)
    np.testing.assert_allclose(result.metrics["mujoco"]["ball_landing_mean_m"],
                               result.metrics["linear"]["ball_landing_mean_m"], rtol=AGREE_RTOL)


def test_ball_rides_the_hand_until_release_then_flies(solved):
    tp, sol = solved
    plant, r = tp.plant, tp.release
    assert r == 75 and tp.problem.T == 90
    hand = np.concatenate([plant.position_index, plant.velocity_index])
    ball = np.concatenate([plant.ball_position_index, plant.ball_velocity_index])
    x = sol.x_mean
    np.testing.assert_allclose(x[:r, ball], x[:r, hand], rtol=0, atol=1e-12)
    p, v = x[r - 1, plant.position_index], x[r - 1, plant.velocity_index]
    np.testing.assert_allclose(x[-1, plant.ball_position_index], p + 0.15 * v, atol=1e-12)
    assert np.abs(x[-1, plant.position_index] - x[-1, plant.ball_position_index]).max() > 0.1


def test_monte_carlo_cost_matches_the_solver(result):
    # the mean of N trial costs has standard error cost_sem; 4 SE: a false alarm rate of 6e-5
    for e in ENGINES:
        m = result.metrics[e]
        assert abs(m["cost_mean"] - result.expected_cost) < 4 * m["cost_sem"]


def test_permutation_is_fixed_by_the_seed():
    a, b = sim5.permutation(3, 50), sim5.permutation(3, 50)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(np.sort(a), np.arange(50))
    assert not np.array_equal(a, sim5.permutation(4, 50))


def test_same_seed_gives_identical_summaries(result):
    again = sim5.run(sim5.Config.quick(), seed=3)
    s1, s2 = result.summary(), again.summary()
    s1.pop("runtime_s")
    s2.pop("runtime_s")
    assert s1 == s2
    for k in result.data:
        np.testing.assert_array_equal(result.data[k], again.data[k])


def test_plot_from_saved_result(result, tmp_path):
    save_result(result, tmp_path)
    loaded = load_result(tmp_path)
    figs = sim5.plot(loaded)
    assert set(figs) == {"throw", "covariation"}
    for fig in figs.values():
        assert fig.axes
        assert any("engine:" in t.get_text() for t in fig.texts)
        plt.close(fig)


def test_single_engine_run_and_plot():
    res = sim5.run(dataclasses.replace(sim5.Config.quick(), n_trials=20, n_plot=5), seed=1,
                   engine="linear")
    assert set(res.metrics) == {"linear"}
    for fig in sim5.plot(res).values():
        plt.close(fig)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: sim5.Config(n_trials=1), "n_trials"),
        (lambda: sim5.Config(task="x"), "task"),
        (lambda: sim5.ThrowTask(release_ms=755), "ms"),
        (lambda: sim5.ThrowTask(release_ms=950), "release_ms"),
        (lambda: sim5.ThrowTask(start=(1.0,)), "start"),
        (lambda: sim5.ThrowTask(start_std=-1), "start_std"),
        (lambda: sim5.run(sim5.Config.quick(), seed=0, engine="bullet"), "engine"),
        (lambda: sim5.fly(sim5.load_plant()[0], np.zeros((2, 3)), 5), "shape"),
        (lambda: sim5.fly(sim5.load_plant()[0], np.zeros((2, 12)), -1), "n_steps"),
    ],
)
def test_errors(make, match):
    with pytest.raises(ValueError, match=match):
        make()


@pytest.mark.slow
def test_paper_size_run():
    res = sim5.run(sim5.Config(), seed=0)
    assert isinstance(res.claim("covariation_reduces_ball_error").holds, bool)
    np.testing.assert_allclose(res.metrics["mujoco"]["ball_landing_std_m"],
                               res.metrics["linear"]["ball_landing_std_m"], rtol=AGREE_RTOL)
