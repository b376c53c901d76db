"""Tests of ofc_mj.sims.sim9_arm_sinusoid (Sim 9: the arm tracks a sinusoid)."""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses

import matplotlib.pyplot as plt
import numpy as np
import pytest

from ofc_mj import physics, simulate, solve
from ofc_mj.sims import sim9_arm_sinusoid as sim9
from ofc_mj.sims.base import load_result, save_result
from ofc_mj.simulate import draw_noise

REQUIRED = (
    "frequency_hz",
    "tracking_rms_error_m",
    "effort",
    "relative_phase_deg",
    "control_correlation_mean",
    "control_correlation_trial",
    "perturbation_peak_joint_deviation_m",
    "perturbation_peak_endpoint_deviation_m",
    "perturbation_compensation_time_s",
    "mode_switch",
)
#: Linear model vs MuJoCo under common random numbers: the arm's step is exactly
#: affine and its linear model comes from finite differences, so the trajectories
#: agree to rounding (measured ~1e-11 m); this project-wide engine tolerance is not
#: statistical (tests/test_physics.py AGREE_RTOL).
AGREE_RTOL = 1e-6

#: A short version of the task (same model, 150 steps) for the exactness tests.
SHORT = dict(horizon=150, steady_start_ms=300.0, steady_stop_ms=1400.0, perturb_time_ms=600.0,
             response_window_ms=500.0)


@pytest.fixture(scope="module")
def result():
    return sim9.run(sim9.Config.quick(), seed=0, engine="both")


def test_quick_summary_has_required_keys(result):
    s = result.summary()
    for key in ("sim", "seed", "quick", "config", "expected_cost", "metrics", "claims",
                "runtime_s", "versions"):
        assert key in s
    assert s["sim"] == "sim9" and set(s["metrics"]) == {"linear", "mujoco"}
    nf = len(sim9.Config.quick().frequencies_hz)
    for engine in ("linear", "mujoco"):
        m = s["metrics"][engine]
        for key in REQUIRED:
            assert key in m, key
        for key in REQUIRED[:-1]:
            assert len(m[key]) == nf, key
    assert len(s["expected_cost"]) == nf
    assert all(v > 0 for v in s["expected_cost"].values())
    assert [c["id"] for c in s["claims"]] == ["mode_switch", "perturbation_compensated"]


def test_engines_agree(result):
    lin, mj = result.metrics["linear"], result.metrics["mujoco"]
    for key in ("tracking_rms_error_m", "effort", "relative_phase_deg",
                "control_correlation_trial", "perturbation_peak_endpoint_deviation_m"):
        np.testing.assert_allclose(mj[key], lin[key], rtol=AGREE_RTOL, err_msg=key)
    scale = np.abs(result.data["linear_dx_mean"]).max()
    np.testing.assert_allclose(result.data["mujoco_dx_mean"], result.data["linear_dx_mean"],
                               rtol=0, atol=AGREE_RTOL * scale)


def test_mean_response_equals_exact_prediction_within_sampling_error(result):
    # E[perturbed - unperturbed] is the noise-free recursion exactly (the multiplicative
    # term has zero mean given the past); the sample mean of N = 40 paired differences
    # deviates by its standard error (dx_sem), so 5 SE bounds every one of the ~2800
    # entries (two-sided normal tail 6e-7 each); entries without noise (the first step,
    # B delta) have SE 0 and must agree to rounding (1e-9 of the response scale).
    mean, sem = result.data["linear_dx_mean"], result.data["linear_dx_sem"]
    exact = result.data["dx_expected"]
    scale = np.abs(exact).max()
    assert np.all(np.abs(mean - exact) <= 5 * sem + 1e-9 * scale)


def test_perturbation_response_is_exact_per_trial():
    config = sim9.Config(n_trials=20, frequencies_hz=(2.0,), perturb_trials=20, **SHORT)
    tp = sim9.build_task(config, 2.0)
    sol = solve(tp.problem)
    noise = draw_noise(tp.problem, 20, np.random.default_rng(3))
    z = np.array([0.5, -1.0, 2.0])
    k = config.perturb_index
    tp2, noise2 = sim9.perturbed(tp, noise, k, z, config.perturb_sd)
    d_lin = simulate(tp2.problem, sol, noise=noise2).x - simulate(tp.problem, sol, noise=noise).x
    dx, du = sim9.perturbation_response(tp.problem, sol, k, config.perturb_sd * z,
                                        eps=noise.eps)
    scale = np.abs(dx).max()
    np.testing.assert_allclose(d_lin, dx, rtol=0, atol=1e-12 * scale)
    assert np.all(dx[:, : k + 1] == 0)  # nothing before the perturbed control acts
    # the one-step disturbance reaches only the activations first: B delta
    B = tp.problem.B[0]
    np.testing.assert_allclose(dx[:, k + 1], np.broadcast_to(B @ (config.perturb_sd * z),
                                                             dx[:, k + 1].shape), atol=1e-12)
    # MuJoCo: C0 xi on the activations after the step = the same ctrl perturbation
    d_mj = physics.run(tp2, sol, noise=noise2).x - physics.run(tp, sol, noise=noise).x
    np.testing.assert_allclose(d_mj, dx, rtol=0, atol=AGREE_RTOL * scale)


def test_perturbation_response_validates():
    config = sim9.Config(n_trials=2, frequencies_hz=(2.0,), perturb_trials=2, **SHORT)
    tp = sim9.build_task(config, 2.0)
    sol = solve(tp.problem)
    with pytest.raises(ValueError, match="delta must have shape"):
        sim9.perturbation_response(tp.problem, sol, 10, np.zeros(2))
    with pytest.raises(ValueError, match="index must be"):
        sim9.perturbation_response(tp.problem, sol, tp.problem.T - 1, np.zeros(3))
    with pytest.raises(ValueError, match="eps must have shape"):
        sim9.perturbation_response(tp.problem, sol, 10, np.zeros(3), eps=np.zeros((2, 5, 3)))


def test_chunked_statistics_equal_one_chunk():
    base = sim9.Config(n_trials=30, frequencies_hz=(1.5, 3.5), perturb_trials=30, **SHORT)
    one = sim9.run(base, seed=1, engine="linear")
    many = sim9.run(dataclasses.replace(base, chunk_trials=7), seed=1, engine="linear")
    for key in ("linear_x_mean", "linear_u_mean", "linear_dx_mean"):
        np.testing.assert_allclose(many.data[key], one.data[key], rtol=1e-12, atol=1e-14)
    a, b = one.metrics["linear"], many.metrics["linear"]
    for key in ("tracking_rms_error_m", "effort", "control_correlation_trial",
                "joint_correlation_trial", "relative_phase_deg"):
        np.testing.assert_allclose(b[key], a[key], rtol=1e-9, err_msg=key)


def test_moments_match_direct_computation():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(23, 5, 3)) + 10.0
    mom, var = sim9.Moments(), sim9.Moments(outer=False)
    for chunk in np.array_split(x, [4, 5, 17]):
        mom.add(chunk)
        var.add(chunk)
    np.testing.assert_allclose(mom.mean, x.mean(axis=0), rtol=1e-13)
    direct = np.stack([np.cov(x[:, t].T) for t in range(5)])
    np.testing.assert_allclose(mom.cov, direct, rtol=1e-10)
    np.testing.assert_allclose(var.cov, x.var(axis=0, ddof=1), rtol=1e-10)
    np.testing.assert_allclose(var.sem, x.std(axis=0, ddof=1) / np.sqrt(23), rtol=1e-10)


def test_sinusoid_fit_recovers_amplitude_and_phase():
    t = np.arange(100, 450) * 0.01
    f, amp, ph = 2.7, 0.03, 0.8
    z = sim9.sinusoid_fit(0.3 + amp * np.cos(2 * np.pi * f * t + ph), t, f)
    assert abs(z) == pytest.approx(amp, rel=1e-12)
    assert np.angle(z) == pytest.approx(ph, rel=1e-12)


def test_mode_switch_and_claims_are_computed():
    f = np.round(np.arange(1.5, 4.01, 0.1), 1)
    step = np.where(f < 3.0, 0.0, -180.0) + 0.5 * (f - 1.5)
    ramp = np.linspace(0.0, -180.0, f.size)
    ratio = np.ones(f.size, dtype=complex)
    assert sim9.mode_switch(f, step, ratio)["abrupt"] is True
    assert sim9.mode_switch(f, ramp, ratio)["abrupt"] is False
    assert sim9.mode_switch(f[:2], ramp[:2], ratio[:2])["abrupt"] is None
    config = sim9.Config.quick()
    m = {"mode_switch": sim9.mode_switch(f, ramp, ratio),
         "perturbation_endpoint_to_joint_peak_ratio": [0.5],
         "perturbation_compensation_time_s": [None],
         "perturbation_joint_residual_fraction": [None]}
    claims = sim9._claims(config, {"linear": m})
    assert [c.holds for c in claims] == [False, False]
    m = {**m, "mode_switch": sim9.mode_switch(f, step, ratio),
         "perturbation_compensation_time_s": [0.2], "perturbation_joint_residual_fraction": [0.9]}
    assert [c.holds for c in sim9._claims(config, {"linear": m})] == [True, True]


def test_perturbation_compensated_claim_holds(result):
    # Minimal intervention in the linear closed loop: the controller corrects the
    # end-effector error and leaves the joint deviation that cancels at the
    # end-effector; measured with 40 trials the peak ratio is ~0.2 and the joints
    # keep ~90% of their peak deviation when the end-effector is back within 10%.
    assert result.claim("perturbation_compensated").holds


def test_plot_from_saved_result(result, tmp_path):
    save_result(result, tmp_path)
    loaded = load_result(tmp_path)
    figs = sim9.plot(loaded)
    assert set(figs) == {"sim9_phase", "sim9_correlation", "sim9_error_effort", "sim9_traces",
                         "sim9_perturbation", "sim9_compensation"}
    for fig in figs.values():
        assert any("engine:" in t.get_text() for t in fig.texts)
        plt.close(fig)


def test_process_pool_gives_identical_results(result):
    # also the determinism check: a second run (in other processes) gives the same summary
    with cf.ProcessPoolExecutor(2) as pool:
        other = sim9.run(sim9.Config.quick(), seed=0, engine="both", executor=pool)
    a, b = result.summary(), other.summary()
    a.pop("runtime_s")
    b.pop("runtime_s")
    assert a == b
    for key, value in result.data.items():
        if not key.startswith("timing_"):
            np.testing.assert_array_equal(other.data[key], value, err_msg=key)


def test_config_validation():
    with pytest.raises(ValueError, match="frequencies_hz must be non-empty and increasing"):
        sim9.Config(frequencies_hz=(2.0, 1.5))
    with pytest.raises(ValueError, match="n_trials must be an integer >= 2"):
        sim9.Config(n_trials=1)
    with pytest.raises(ValueError, match="perturb_time_ms must give a step"):
        sim9.Config(perturb_time_ms=5000.0)
    with pytest.raises(ValueError, match="steady_start_ms, steady_stop_ms"):
        sim9.Config(steady_start_ms=4000.0, steady_stop_ms=3000.0)
    with pytest.raises(ValueError, match="compensation_fraction must be in"):
        sim9.Config(compensation_fraction=1.5)
    with pytest.raises(ValueError, match="config must be a sim9 Config"):
        sim9.run(object(), seed=0)
    with pytest.raises(ValueError, match="engine must be one of"):
        sim9.run(sim9.Config.quick(), seed=0, engine="bullet")
