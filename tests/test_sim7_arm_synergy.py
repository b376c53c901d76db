"""Tests of Sim 7 (telescopic arm, 4 targets, end-effector vs joint variance)."""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses

import matplotlib.pyplot as plt
import numpy as np
import pytest

from ofc_mj.sims import sim7_arm_synergy as sim7
from ofc_mj.sims.base import load_result, save_result

REQUIRED = (
    "endpoint_var_at_targets_m2",
    "joint_var_sum_m2",
    "endpoint_var_over_joint_var_sum",
    "joint_cov_at_targets_m2",
)
#: A small configuration for the determinism and executor tests.
SMALL = sim7.Config(Ms=(1, 3), n_trials=40)


@pytest.fixture(scope="module")
def result():
    return sim7.run(sim7.Config.quick(), seed=0, engine="both")


def _summary(res):
    s = res.summary()
    s.pop("runtime_s")
    return s


def test_quick_summary_has_required_keys(result):
    s = result.summary()
    for key in ("sim", "seed", "quick", "config", "expected_cost", "metrics", "claims",
                "runtime_s", "versions"):
        assert key in s
    assert s["sim"] == "sim7"
    assert set(s["metrics"]) == {"linear", "mujoco"}
    cfg = sim7.Config.quick()
    n_targets = len(cfg.target_ms)
    for e in ("linear", "mujoco"):
        assert set(s["metrics"][e]) == {f"M={M}" for M in cfg.Ms}
        for M in cfg.Ms:
            m = s["metrics"][e][f"M={M}"]
            for key in REQUIRED:
                assert key in m, (e, M, key)
            cov = np.array(m["joint_cov_at_targets_m2"])
            assert cov.shape == (n_targets, M, M)
            assert np.isfinite(m["endpoint_var_at_targets_m2"])
    assert set(s["expected_cost"]) == {f"M={M}" for M in cfg.Ms}
    assert {c["id"] for c in s["claims"]} == {f"synergy_M{M}" for M in cfg.Ms if M >= 2}


def test_synergy_claim_holds_for_every_M_above_one(result):
    # The ratio Var(e) / sum Var(X_i) is about 0.02 at every M >= 2.  With N = 200
    # trials each sample variance has a relative standard error sqrt(2 / (N - 1)) ~ 0.1,
    # so a ratio of 1 is about 50 standard errors away: the claim is decided by the
    # model, not by Monte Carlo error.
    for c in result.claims:
        assert c.holds, (c.id, c.values)
        for e in ("linear", "mujoco"):
            v = c.values[e]
            assert v["endpoint_var_at_targets_m2"] < v["joint_var_sum_m2"]
            assert v["offdiag_cov_sum_m2"] < 0


def test_single_mass_ratio_is_one(result):
    # M = 1: the end-effector is X_1, so the two variances are the same numbers.
    for e in ("linear", "mujoco"):
        m = result.metrics[e]["M=1"]
        assert m["endpoint_var_over_joint_var_sum"] == pytest.approx(1.0, rel=1e-12)


def test_endpoint_variance_is_sum_of_joint_covariances(result):
    # Var(sum X_i) = sum_ij Cov(X_i, X_j): the metrics must be consistent with the
    # stored covariance matrices (same samples, so equal to rounding).
    for e in ("linear", "mujoco"):
        for M in sim7.Config.quick().Ms:
            m = result.metrics[e][f"M={M}"]
            cov = np.asarray(m["joint_cov_at_targets_m2"])
            np.testing.assert_allclose(cov.sum(axis=(1, 2)), m["endpoint_var_per_target_m2"],
                                       rtol=1e-9)
            np.testing.assert_allclose(np.trace(cov, axis1=1, axis2=2),
                                       m["joint_var_sum_per_target_m2"], rtol=1e-9)


def test_monte_carlo_variances_match_exact_moments(result):
    # Sample variance with N = 200 trials: relative standard error sqrt(2/(N-1)) = 0.10 per
    # target; the mean over 4 targets is no worse, so 4 standard errors is 0.40.
    N = sim7.Config.quick().n_trials
    tol = 4 * np.sqrt(2 / (N - 1))
    for M in sim7.Config.quick().Ms:
        m = result.metrics["linear"][f"M={M}"]
        for key in ("endpoint_var_at_targets_m2", "joint_var_sum_m2"):
            assert abs(m[key] / m[key + "_exact"] - 1) < tol, (M, key)


def test_targets_are_reached_on_average(result):
    # The optimal controller passes near every target (a few mm of effort-induced bias,
    # far below the 0.3 m excursions).
    for e in ("linear", "mujoco"):
        for M in sim7.Config.quick().Ms:
            m = result.metrics[e][f"M={M}"]
            err = np.asarray(m["endpoint_mean_at_targets_m"]) - np.asarray(m["target_m"])
            assert np.abs(err).max() < 0.03


def test_task_reading():
    tp = sim7.build_task(sim7.Config(), 3)
    Q = tp.problem.Q
    assert Q.shape[0] == 100
    nonzero = [t + 1 for t in range(Q.shape[0]) if np.any(Q[t])]
    assert nonzero == [25, 50, 75, 100]
    # 1/(P+2) with P = 4 targets, no stopping: Q_t = (1/6) E'E with E = [endpoint, -target]
    c = tp.const_index
    row = np.asarray(tp.plant.endpoint)
    assert Q[24][0, 0] == pytest.approx(1 / 6 * row[0] ** 2)
    assert -Q[24][0, c] / Q[24][0, 0] == pytest.approx(0.9 + 0.3)  # target P + 0.3, P = 0.9
    assert -Q[74][0, c] / Q[74][0, 0] == pytest.approx(0.9 - 0.3)


def test_deterministic():
    a = sim7.run(SMALL, seed=5)
    b = sim7.run(SMALL, seed=5)
    assert _summary(a) == _summary(b)
    c = sim7.run(SMALL, seed=6)
    assert _summary(c) != _summary(a)


def test_executor_matches_serial():
    serial = sim7.run(SMALL, seed=2)
    with cf.ProcessPoolExecutor(2) as pool:
        parallel = sim7.run(SMALL, seed=2, executor=pool)
    assert _summary(parallel) == _summary(serial)
    for k in serial.data:
        np.testing.assert_array_equal(serial.data[k], parallel.data[k])


def test_single_engine():
    res = sim7.run(dataclasses.replace(SMALL, Ms=(2,)), seed=0, engine="linear")
    assert set(res.metrics) == {"linear"}
    assert res.claims[0].holds


def test_plot_from_saved_result(result, tmp_path):
    save_result(result, tmp_path)
    loaded = load_result(tmp_path)
    figs = sim7.plot(loaded)
    assert {"endpoint_mean_sd", "variance_vs_M", "joint_correlation_linear",
            "joint_correlation_mujoco"} <= set(figs)
    for fig in figs.values():
        assert fig.axes
        plt.close(fig)


def test_config_errors():
    with pytest.raises(ValueError, match="Ms"):
        sim7.run(sim7.Config(Ms=(0, 2)), seed=0)
    with pytest.raises(ValueError, match="Ms"):
        sim7.run(sim7.Config(Ms=(2, 2)), seed=0)
    with pytest.raises(ValueError, match="equal length"):
        sim7.run(sim7.Config(target_offsets_m=(0.3,)), seed=0)
    with pytest.raises(ValueError, match="within horizon_ms"):
        sim7.run(sim7.Config(horizon_ms=500.0), seed=0)
    with pytest.raises(ValueError, match="n_trials"):
        sim7.run(sim7.Config(n_trials=1), seed=0)
    with pytest.raises(ValueError, match="engine"):
        sim7.run(SMALL, seed=0, engine="gpu")
    with pytest.raises(ValueError, match="sim7.Config"):
        sim7.run(object(), seed=0)
