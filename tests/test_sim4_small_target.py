"""Sim 4 (via points with one smaller target)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ofc_mj.sims import base
from ofc_mj.sims import sim4_small_target as sim4

SEED = 4


@pytest.fixture(scope="module")
def result():
    return sim4.run(sim4.Config.quick(), seed=SEED, engine="both")


def test_summary_has_the_required_keys(result):
    s = result.summary()
    for key in ("sim", "seed", "quick", "config", "expected_cost", "metrics", "claims",
                "runtime_s", "versions"):
        assert key in s
    assert s["sim"] == "sim4"
    assert set(s["metrics"]) == {"linear", "mujoco"}
    for e in ("linear", "mujoco"):
        m = s["metrics"][e]
        assert len(m["variance_at_targets_m2"]) == 3
        assert len(m["variance_at_targets_normal_run_m2"]) == 3
        assert all(v > 0 for v in m["variance_at_targets_m2"])
        assert isinstance(m["variance_ratio_small_target"], float)
        assert m["passage_times_ms"] == [550, 950, 1400]
    assert set(s["expected_cost"]) == {"small", "normal"}
    # the smaller target costs more to hit: the optimal expected cost rises
    assert s["expected_cost"]["small"] > s["expected_cost"]["normal"]


def test_small_target_has_less_variance(result):
    # Theory: raising one target's error weight lowers the optimal variance there.  The
    # tolerance is the claim's own (ratio < 1): at quick size (200 trials, common random
    # numbers in both runs) the ratio's standard deviation over seeds is 0.03 around 0.69
    # (8 seeds; 0.693 with 5000 trials), so 1 is about 10 standard deviations away.
    claim = result.claim("small_target_less_variance")
    assert claim.holds is True
    for e in ("linear", "mujoco"):
        m = result.metrics[e]
        j = m["small_target"]
        ratio = m["variance_at_targets_m2"][j] / m["variance_at_targets_normal_run_m2"][j]
        assert m["variance_ratio_small_target"] == pytest.approx(ratio)
        assert claim.values[e]["variance_ratio_small_target"] < 1


def test_scale_one_gives_identical_runs():
    # with the "small" target of normal size both runs are the same task and the same noise
    cfg = dataclasses.replace(sim4.Config.quick(), n_trials=20, small_scale=1.0)
    r = sim4.run(cfg, seed=0, engine="linear")
    assert r.metrics["linear"]["variance_ratio_small_target"] == 1.0
    assert r.expected_cost["small"] == r.expected_cost["normal"]


def test_config_validation():
    q = sim4.Config.quick()
    with pytest.raises(ValueError, match="small_target"):
        sim4.run(dataclasses.replace(q, small_target=3), seed=0)
    with pytest.raises(ValueError, match="passage_ms"):
        sim4.run(dataclasses.replace(q, passage_ms=(550, 950)), seed=0)
    with pytest.raises(ValueError, match="passage_ms must increase"):
        sim4.run(dataclasses.replace(q, passage_ms=(550, 1950, 1400)), seed=0)
    with pytest.raises(ValueError, match="n_trials"):
        sim4.run(dataclasses.replace(q, n_trials=1), seed=0)
    with pytest.raises(ValueError, match="small_scale"):
        sim4.run(dataclasses.replace(q, small_scale=0.0), seed=0)


def test_same_seed_same_summary(result):
    again = sim4.run(sim4.Config.quick(), seed=SEED, engine="both")
    a, b = result.summary(), again.summary()
    a.pop("runtime_s"), b.pop("runtime_s")
    assert a == b


def test_plot_from_saved_result(result, tmp_path):
    import matplotlib.pyplot as plt

    base.save_result(result, tmp_path)
    loaded = base.load_result(tmp_path)
    np.testing.assert_array_equal(loaded.data["steps"], [55, 95, 140, 190])
    figs = sim4.plot(loaded)
    assert set(figs) == {"small_target"}
    for fig in figs.values():
        assert fig.axes
        plt.close(fig)


@pytest.mark.slow
def test_paper_size_run():
    r = sim4.run(sim4.Config(), seed=SEED, engine="both")
    assert r.claim("small_target_less_variance").holds is True
