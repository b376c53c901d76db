"""Tests of ofc_mj.sims.sim1_redundant_reach (Sim 1: redundant reach to a line)."""

from __future__ import annotations

import dataclasses
import math

import matplotlib.pyplot as plt
import numpy as np
import pytest

from ofc_mj.sims import sim1_redundant_reach as sim1
from ofc_mj.sims.base import load_result, save_result

REQUIRED = (
    "endpoint_std_along_line_m",
    "endpoint_std_across_line_m",
    "endpoint_std_ratio_along_across",
    "mean_endpoint_m",
)
#: Linear model vs MuJoCo: both engines get the same noise draws (common random
#: numbers) and the plant's step is exactly affine, its linear model from finite
#: differences of that step; trajectories then agree to the linearisation's
#: rounding (~1e-13 relative, measured 1e-14 absolute), so any metric computed
#: from them agrees far better than this project-wide engine-agreement tolerance
#: (tests/test_physics.py AGREE_RTOL). This is not a statistical tolerance.
AGREE_RTOL = 1e-6


@pytest.fixture(scope="module")
def result():
    return sim1.run(sim1.Config.quick(), seed=0, engine="both")


def test_quick_summary_has_required_keys(result):
    s = result.summary()
    for key in ("sim", "seed", "quick", "config", "expected_cost", "metrics", "claims",
                "runtime_s", "versions"):
        assert key in s
    assert s["sim"] == "sim1" and s["seed"] == 0
    assert set(s["metrics"]) == {"linear", "mujoco"}
    for engine in ("linear", "mujoco"):
        m = s["metrics"][engine]
        for key in REQUIRED:
            assert key in m
        assert len(m["mean_endpoint_m"]) == 2
    assert s["config"]["n_trials"] == 200
    assert isinstance(s["expected_cost"], float) and s["expected_cost"] > 0
    assert [c["id"] for c in s["claims"]] == ["along_exceeds_across"]


def test_claim_holds(result):
    # Theory (minimal intervention) guarantees it; the margin is statistical: the
    # relative standard error of a sample std is 1/sqrt(2(N-1)) = 5% at N = 200, so
    # of the ratio of two about 7%; the measured ratio ~3.9 is > 10 standard errors
    # above the threshold 2.
    claim = result.claim("along_exceeds_across")
    assert claim.holds
    for engine in ("linear", "mujoco"):
        assert claim.values[engine]["ratio"] > sim1.RATIO_THRESHOLD


def test_claim_is_computed_not_asserted():
    bad = {"endpoint_std_along_line_m": 0.01, "endpoint_std_across_line_m": 0.01,
           "endpoint_std_ratio_along_across": 1.0}
    good = {**bad, "endpoint_std_along_line_m": 0.03, "endpoint_std_ratio_along_across": 3.0}
    assert not sim1._claims({"linear": bad})[0].holds
    assert not sim1._claims({"linear": good, "mujoco": bad})[0].holds
    assert sim1._claims({"linear": good})[0].holds


def test_metrics_follow_from_the_endpoints(result):
    th = math.radians(-20.0)
    d = np.array([math.cos(th), math.sin(th)])
    n = np.array([-math.sin(th), math.cos(th)])
    for engine in ("linear", "mujoco"):
        ends = result.data[f"endpoints_{engine}"]
        assert ends.shape == (200, 2)
        assert result.data[f"paths_{engine}"].shape == (40, 50, 2)
        np.testing.assert_array_equal(result.data[f"paths_{engine}"][:, -1], ends[:40])
        np.testing.assert_allclose(result.data[f"paths_{engine}"][:, 0], [[0.2, 0.2]] * 40)
        m = result.metrics[engine]
        np.testing.assert_allclose(m["endpoint_std_along_line_m"], (ends @ d).std(ddof=1),
                                   rtol=1e-12)
        np.testing.assert_allclose(m["endpoint_std_across_line_m"], (ends @ n).std(ddof=1),
                                   rtol=1e-12)
        np.testing.assert_allclose(m["mean_endpoint_m"], ends.mean(axis=0), rtol=1e-12)
        # the reach ends near the foot of the perpendicular from the start onto the
        # line, (0.1124, -0.0409) m; the across-line bias (effort) is small next to
        # the 0.26 m start distance.
        assert abs(m["mean_distance_to_line_m"]) < 0.02
        assert abs(np.asarray(m["mean_endpoint_m"]) @ d - np.array([0.2, 0.2]) @ d) < 0.02


def test_engines_agree(result):
    lin, mj = result.metrics["linear"], result.metrics["mujoco"]
    for key in REQUIRED:
        np.testing.assert_allclose(mj[key], lin[key], rtol=AGREE_RTOL, err_msg=key)


def test_task_reading():
    """T = 50 states, R = r/50, Q_T = (tan(-20 deg) p_x - p_y)^2 / 3 + stopping / 3."""
    tp = sim1.build_task(sim1.Config())
    prob = tp.problem
    assert prob.T == 50
    np.testing.assert_allclose(prob.R[0], 0.002 / 50 * np.eye(2), rtol=1e-15)
    assert not np.any(prob.Q[:-1])
    z = np.zeros(prob.n)
    z[tp.const_index] = 1.0
    z[:2] = [0.3, 0.3 * math.tan(math.radians(-20.0))]  # on the line, at rest
    assert abs(z @ prob.Q[-1] @ z) < 1e-18
    z[:2] = [0.1, 0.05]
    err = math.tan(math.radians(-20.0)) * 0.1 - 0.05
    np.testing.assert_allclose(z @ prob.Q[-1] @ z, err**2 / 3, rtol=1e-12)
    np.testing.assert_allclose(prob.x1[:2], [0.2, 0.2])
    assert sim1.build_task(sim1.Config(horizon=51)).problem.T == 51


def test_deterministic(result):
    again = sim1.run(sim1.Config.quick(), seed=0, engine="both")
    a, b = result.summary(), again.summary()
    a.pop("runtime_s")
    b.pop("runtime_s")
    assert a == b
    for key, value in result.data.items():
        np.testing.assert_array_equal(again.data[key], value)


def test_other_seed_differs():
    a = sim1.run(sim1.Config(n_trials=20), seed=1, engine="linear")
    b = sim1.run(sim1.Config(n_trials=20), seed=2, engine="linear")
    assert set(a.metrics) == {"linear"}
    assert a.metrics["linear"]["endpoint_std_along_line_m"] != \
        b.metrics["linear"]["endpoint_std_along_line_m"]


def test_plot_from_saved_result(result, tmp_path):
    save_result(result, tmp_path)
    loaded = load_result(tmp_path)
    assert loaded.metrics == result.summary()["metrics"]
    figs = sim1.plot(loaded)
    assert set(figs) == {"sim1_endpoints"}
    fig = figs["sim1_endpoints"]
    try:
        axes = fig.get_axes()
        assert len(axes) == 4
        for ax in axes:
            assert ax.get_xlabel() == "x (m)" and ax.get_ylabel() == "y (m)"
        texts = " ".join(t.get_text() for t in fig.texts)
        assert "linear model" in texts and "MuJoCo physics" in texts
        fig.savefig(tmp_path / "sim1.png")
    finally:
        plt.close(fig)


def test_plot_one_engine(tmp_path):
    res = sim1.run(sim1.Config(n_trials=10, n_plotted=3), seed=0, engine="mujoco")
    save_result(res, tmp_path)
    figs = sim1.plot(load_result(tmp_path))
    try:
        assert len(figs["sim1_endpoints"].get_axes()) == 2
        assert "MuJoCo physics" in figs["sim1_endpoints"].texts[0].get_text()
    finally:
        plt.close(figs["sim1_endpoints"])


def test_config_validation():
    with pytest.raises(ValueError, match="n_trials"):
        sim1.Config(n_trials=1)
    with pytest.raises(ValueError, match="horizon"):
        sim1.Config(horizon=1.5)
    with pytest.raises(ValueError, match="start must have shape"):
        sim1.Config(start=(0.1, 0.2, 0.3))
    with pytest.raises(ValueError, match="angle_deg"):
        sim1.Config(angle_deg=90.0)
    with pytest.raises(ValueError, match="n_trials"):
        dataclasses.replace(sim1.Config(), n_trials=0)
    with pytest.raises(ValueError, match="engine"):
        sim1.run(sim1.Config.quick(), seed=0, engine="bullet")
    with pytest.raises(ValueError, match="config must be a sim1 Config"):
        sim1.run({"n_trials": 10}, seed=0)


@pytest.mark.slow
def test_default_size():
    res = sim1.run(sim1.Config(), seed=0)
    assert res.config["n_trials"] == 1000
    assert res.claim("along_exceeds_across").holds
