"""ofc-mj validate: linear model vs MuJoCo for every plant, and the notes' A/B check."""

import json

import numpy as np
import pytest
from conftest import assert_drawn_inside

from ofc_mj import validate

REQUIRED = {"plant", "max_abs_state_deviation", "max_rel_state_deviation", "n_trials", "horizon"}


@pytest.mark.parametrize("case", validate.CASES, ids=lambda c: c.label)
def test_every_plant_agrees_with_its_linear_model(case):
    # Few trials and the full horizon: the plants are linear, so any physics the
    # linear model misses shows up in every trial, not only in rare ones.
    entry = validate.run_case(case, n_trials=3, seed=1)
    assert REQUIRED <= entry.keys()
    assert entry["max_rel_state_deviation"] < validate.REL_TOL, entry
    assert entry["passed"]


def test_point_mass_matrices_match_the_notes_up_to_the_integrator():
    ab = validate._ab_check()
    assert ab["passed"], ab
    # The only difference from the notes' explicit Euler is dt^2/m in the p-f entries.
    assert ab["integrator_difference_dt2_over_m"] == pytest.approx(0.01**2, rel=1e-9)


def test_notes_matrices_are_the_printed_ones():
    A, B = validate.notes_point_mass()
    assert A[0, 2] == A[1, 3] == 0.01 and A[2, 4] == A[3, 5] == 0.01
    assert A[4, 4] == pytest.approx(np.exp(-0.25))
    assert B[4, 0] == B[5, 1] == 1.0 and np.count_nonzero(B) == 2


def test_report_is_written_as_json(tmp_path):
    report = validate.run(n_trials=2, cases=validate.CASES[:1], nonlinear=())
    path = validate.write(report, tmp_path)
    loaded = json.loads(path.read_text())
    assert loaded["passed"] is True
    assert loaded["plants"][0]["ab_check"]["passed"] is True
    assert "point_mass_2d" in validate.format_table(report)


def test_bad_trial_count_is_rejected():
    with pytest.raises(ValueError, match="n_trials must be an integer >= 1, got 0"):
        validate.run(n_trials=0)


def test_figures_overlay_both_engines_and_reach_the_report(tmp_path):
    from ofc_mj import report

    rep = validate.run(n_trials=3, cases=(validate.CASES[0], validate.CASES[-1]), nonlinear=())
    validate.write(rep, tmp_path)
    pngs = sorted(p.name for p in (tmp_path / "validation").glob("*.png"))
    # numbered in the cases' order, so that the report shows M = 10 after M = 4
    assert pngs == ["validation_01_point_mass_2d_filter_order_1.png",
                    "validation_02_telescopic_arm_M_10.png"]
    prof = rep["plants"][1]["profiles"]
    assert prof["names"][-1] == "end-effector" and len(prof["mean_mujoco"]) == 11
    # physical names with units in the legend, one colour per line
    assert prof["labels"][0] == "X1 (m)" and prof["labels"][-1] == "end-effector height (m)"
    figs = validate.plot(rep)
    for key, f in figs.items():
        assert_drawn_inside(f, key)
    fig = figs["validation_02_telescopic_arm_M_10"]
    texts = [t.get_text() for ax in fig.axes if ax.get_legend()
             for t in ax.get_legend().get_texts()]
    assert "X10 (m), linear model" in texts and not any("qpos:" in t for t in texts)
    colours = [tuple(line.get_color()) if not isinstance(line.get_color(), str)
               else line.get_color() for line in fig.axes[0].lines[::2]]
    assert len(set(colours)) == 11
    # common random numbers: the two engines' profiles agree to the state tolerance
    np.testing.assert_allclose(prof["mean_mujoco"], prof["mean_linear"], rtol=1e-6)
    html = report.build_html(tmp_path)
    assert "Mean paths and variance profiles" in html and html.count("data:image/png") == 2


# ------------------------------------------------------------------ nonlinear bodies
@pytest.fixture(scope="module")
def nonlinear_entries():
    return [validate.run_nonlinear_case(c, n_trials=20, seed=0)
            for c in validate.NONLINEAR_CASES]


def test_nonlinear_bodies_show_a_nonzero_gap_that_shrinks(nonlinear_entries):
    for e in nonlinear_entries:
        assert e["kind"] == "nonlinear" and e["passed"], e["plant"]
        assert e["ilqg"]["converged"]
        # MuJoCo is not the linear model: the paired gap is resolved (several standard errors)
        pr = e["gap"]["paired"]
        assert pr["endpoint_mean_diff_m"] > 3 * pr["endpoint_mean_diff_m_se"]
        assert e["max_rel_state_deviation"] > 1e-4
        # ... and it is of second order: a fraction of itself at half amplitude and noise
        assert e["gap_ratio_half"] < validate.GAP_RATIO_TOL
        # re-linearisation buys: the single-linearisation pipeline misses by far more
        single = e["gap_single_linearisation"]["errors"]["endpoint_mean_error_m"]
        assert single > 10 * e["gap"]["errors"]["endpoint_mean_error_m"]
        assert e["explanation"]


def test_nonlinear_entries_reach_the_table_json_and_figures(nonlinear_entries, tmp_path):
    rep = {"rel_tol": validate.REL_TOL, "n_trials": 20, "seed": 0, "passed": True,
           "plants": nonlinear_entries}
    path = validate.write(rep, tmp_path)
    loaded = json.loads(path.read_text())
    assert [p["kind"] for p in loaded["plants"]] == ["nonlinear"] * len(nonlinear_entries)
    assert set(loaded["plants"][0]["gap"]["errors"]) >= {
        "endpoint_mean_error_m", "endpoint_mean_error_m_se", "endpoint_cov_rel_error",
        "endpoint_cov_rel_error_se", "cost_rel_error", "cost_rel_error_se"}
    table = validate.format_table(rep)
    assert "single linearisation vs MuJoCo" in table and "why:" in table
    assert len(list((tmp_path / "validation").glob("*.png"))) == len(nonlinear_entries)


def test_default_run_includes_the_nonlinear_bodies():
    assert {c.body for c in validate.NONLINEAR_CASES} == {"two_link_arm", "pendulum"}
    import inspect

    assert inspect.signature(validate.run).parameters["nonlinear"].default == (
        validate.NONLINEAR_CASES)
