"""The generic battery, run over every registered simulation (as dm_control's suite tests).

Adding a simulation to the registry adds it here: summary schema and JSON round
trip, save -> load -> plot, determinism (bit-identical arrays for one seed),
linear-vs-MuJoCo agreement (one tolerance: :data:`ofc_mj.validate.REL_TOL`),
claims recomputed from the saved metrics, errors before any work, and (slow)
every claim at the paper's size.  Per-simulation test files keep only what is
specific to a simulation's science.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from conftest import assert_drawn_inside, quick_result

from ofc_mj import sims
from ofc_mj.sims.base import load_result, save_result
from ofc_mj.validate import REL_TOL

NAMES = sims.names()
SUMMARY_KEYS = {"sim", "seed", "quick", "size", "config", "expected_cost", "metrics", "claims",
                "runtime_s", "compile_s", "versions", "notes"}
#: Keys (metrics, data) holding wall-clock times, which no seed fixes.
TIMING = "timing"
#: Absolute floor of the engine agreement, for values that are zero in exact
#: arithmetic and come out at rounding level in both engines.
AGREE_ATOL = 1e-12


def _leaves(value, path=""):
    """Flatten nested dicts/lists to ``{dotted.path[i]: leaf}``."""
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _leaves(v, f"{path}.{k}" if path else str(k))
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            yield from _leaves(v, f"{path}[{i}]")
    else:
        yield path, value


def _same_arrays(a: dict, b: dict) -> None:
    assert set(a) == set(b)
    for k in a:
        if k.startswith(TIMING):
            continue
        x, y = np.asarray(a[k]), np.asarray(b[k])
        assert x.shape == y.shape and x.dtype == y.dtype, k
        assert np.array_equal(x, y, equal_nan=x.dtype.kind in "fc"), k


def _without_timings(value):
    """``value`` without wall-clock entries (the run's and any ``timing*`` key)."""
    if isinstance(value, dict):
        return {k: _without_timings(v) for k, v in value.items()
                if k not in ("runtime_s", "compile_s") and not str(k).startswith(TIMING)}
    if isinstance(value, list):
        return [_without_timings(v) for v in value]
    return value


def test_registry_is_consistent():
    specs = sims.specs()
    assert NAMES and list(specs) == NAMES
    for name, spec in specs.items():
        assert spec.name == name and spec.title and spec.description
        assert "\n" not in spec.description
        paper, quick = spec.config(), spec.config.quick()
        assert dataclasses.is_dataclass(paper) and paper != quick
        assert spec.size(paper) == "paper" and spec.size(quick) == "quick"
    with pytest.raises(ValueError, match="unknown simulation 'nosuch'"):
        sims.get("nosuch")
    with pytest.raises(ValueError, match="already registered"):
        sims.register(specs[NAMES[0]])


@pytest.mark.parametrize("name", NAMES)
def test_summary_schema_and_json_round_trip(name):
    result = quick_result(name)
    s = result.summary()
    assert SUMMARY_KEYS <= s.keys()
    assert s["sim"] == name and s["seed"] == 0
    assert s["quick"] is True and s["size"] == "quick"
    assert s["runtime_s"] >= 0 and s["compile_s"] >= 0
    assert {"linear", "mujoco"} <= set(s["metrics"])
    assert s["claims"], f"{name} checks no claim"
    for c in s["claims"]:
        assert {"id", "text", "holds", "values", "reason"} <= c.keys()
        assert isinstance(c["holds"], bool) or (c["holds"] is None and c["reason"])
    text = json.dumps(s, allow_nan=False)
    assert json.loads(text) == s


@pytest.mark.parametrize("name", NAMES)
def test_save_load_plot(name, tmp_path):
    result = quick_result(name)
    save_result(result, tmp_path)
    loaded = load_result(tmp_path)
    assert loaded.summary() == result.summary()
    _same_arrays(dict(result.data), dict(loaded.data))
    import matplotlib.pyplot as plt

    figures = sims.get(name).plot(loaded)
    assert figures
    for key, fig in figures.items():
        assert fig.axes
        assert_drawn_inside(fig, f"{name}/{key}")
        plt.close(fig)


@pytest.mark.parametrize("name", NAMES)
def test_same_seed_gives_bit_identical_results(name):
    spec = sims.get(name)
    first = quick_result(name)
    again = spec.run(spec.config.quick(), seed=0, engine="both")
    _same_arrays(dict(first.data), dict(again.data))
    assert _without_timings(again.summary()) == _without_timings(first.summary())


@pytest.mark.parametrize("name", NAMES)
def test_engines_agree(name):
    spec = sims.get(name)
    if not spec.exact_linear:
        pytest.skip(f"{name}: a nonlinear body; its engines differ by the physics gap")
    metrics = quick_result(name).summary()["metrics"]
    lin, mj = dict(_leaves(metrics["linear"])), dict(_leaves(metrics["mujoco"]))
    common = [k for k in lin if k in mj]
    assert common
    for k in common:
        a, b = lin[k], mj[k]
        if isinstance(a, float) and isinstance(b, float):
            assert abs(a - b) <= REL_TOL * max(abs(a), abs(b)) + AGREE_ATOL, (k, a, b)
        else:
            assert a == b, (k, a, b)


@pytest.mark.parametrize("name", NAMES)
def test_claims_recomputed_from_saved_metrics(name, tmp_path):
    result = quick_result(name)
    save_result(result, tmp_path)
    with open(tmp_path / "summary.json", encoding="utf-8") as fh:
        summary = json.load(fh)
    again = [dataclasses.asdict(c) for c in sims.get(name).claims_from(summary)]
    assert json.loads(json.dumps(again)) == summary["claims"]


@pytest.mark.parametrize("name", NAMES)
def test_bad_arguments_fail_before_any_work(name):
    spec = sims.get(name)
    with pytest.raises(TypeError, match=f"config must be a {name} Config"):
        spec.run(object(), seed=0)
    with pytest.raises(ValueError, match="engine must be one of"):
        spec.run(spec.config.quick(), seed=0, engine="bullet")
    with pytest.raises(ValueError, match="seed must be an integer >= 0"):
        spec.run(spec.config.quick(), seed=-1)
    with pytest.raises(TypeError, match="seed must be an integer"):
        spec.run(spec.config.quick(), seed=1.5)
    with pytest.raises(TypeError, match="n_trials must be an integer"):
        dataclasses.replace(spec.config.quick(), n_trials=True)


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_every_claim_is_tested_at_paper_size_and_only_the_known_ones_fail(name):
    spec = sims.get(name)
    result = spec.run(seed=0)
    assert result.size == "paper" and not result.quick
    untested = [c.id for c in result.claims if c.holds is None]
    assert not untested, f"{name}: at paper size these claims are not tested: {untested}"
    failing = sorted(c.id for c in result.claims if c.holds is False)
    assert failing == sorted(spec.known_failures), (
        f"{name}: at paper size these claims fail: {failing}; known: {spec.known_failures}")
    for c in result.claims:
        for _, v in _leaves(dict(c.values)):
            assert not (isinstance(v, float) and not math.isfinite(v)), c.id


@pytest.mark.parametrize("name", NAMES)
def test_every_simulation_makes_a_prediction_against_a_competitor(name):
    claims = quick_result(name).claims
    predictions = [c for c in claims if c.kind == "prediction"]
    assert predictions, f"{name} makes no prediction (only checks of the mathematics)"
    for c in predictions:
        assert c.competitor, c.id
        assert c.competitor_values or c.holds is None, c.id
