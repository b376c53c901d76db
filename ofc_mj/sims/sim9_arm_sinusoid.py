r"""Sim 9: the telescopic arm tracks a sinusoid; coordination vs frequency (notes, section 3).

The end-effector of the ``M = 2`` telescopic arm (Figure 1 of the notes; ``plants.load(
"telescopic_arm", M=2)``, end-effector height :math:`E = X_1 + X_2`) tracks

.. math::  E^*(s) = 0.6\,\mathrm{m} + 0.1\,\mathrm{m}\,\sin(2\pi f\, s\,\Delta t),
           \qquad s = 1, \dots, 500,

with a positional target at every step and no stopping term, so the task
error is :math:`\frac{1}{P+2}\sum_s (E(s) - E^*(s))^2` with ``P = 500``; one
optimal controller per frequency ``f = 1.5, 1.6, ..., 4.0`` Hz (26 controllers,
26 independent pieces through :mod:`ofc_mj.executors`).  Arm parameters are
``common.ARM`` (first-order 40 ms filters, no extra delay, ``sigma_u = sigma_s =
0.5``, ``r = 0.00002``, ``R = r/T I``, feedback of every actuator's length,
velocity and force, the gravity term through the constant-1 state).

Metrics per frequency (each engine, from the plant states of the trials; the
*steady window* is steps ``step_at(1000 ms) .. step_at(4500 ms)`` = 100..450):

* ``tracking_rms_error_m``: :math:`\sqrt{E[\overline{(E(s)-E^*(s))^2}]}`, the
  mean over trials of the per-trial mean squared error over the steady window.
* ``effort``: :math:`E[\sum_s u_s' R u_s]`, the effort term of the cost (cost
  units, all 499 controls); ``control_rms``: :math:`\sqrt{E[|u|^2]/m}` over the
  steady window (control units: newtons added per step, reading R6).
* ``relative_phase_deg``: the phase of :math:`X_2` relative to :math:`X_1` of
  their *mean* trajectories over trials: each mean is fitted by least squares on
  the steady window by :math:`c + a\cos\omega t + b\sin\omega t`
  (:math:`\omega = 2\pi f`; exact for any window length, unlike a DFT bin), its
  complex amplitude is :math:`z = a - i b`, and the relative phase is
  :math:`\arg(z_2 / z_1)` (0: in phase, :math:`\pm 180^\circ`: anti-phase),
  unwrapped along increasing ``f``.  ``amplitude_x1_m``, ``amplitude_x2_m``
  are :math:`|z_1|, |z_2|`; ``amplitude_ratio_re`` / ``_im`` are the complex
  ratio :math:`z_1/z_2`, which carries the same information without the phase's
  singularity at :math:`z_1 = 0`.  The linear engine also reports
  ``relative_phase_expected_deg`` from the solver's exact mean path
  (``Solution.x_mean``: no Monte Carlo error).
* ``control_correlation_mean``: Pearson correlation over the steady window of the
  *mean* control signals of the two single-joint actuators (``act_0_1``,
  ``act_1_2``); ``control_correlation_trial``: their trial-to-trial correlation
  at each step (from the covariance over trials), averaged over the window;
  ``joint_correlation_trial``: the same for :math:`X_1, X_2`.

Mode switch (reported, ``mode_switch`` in each engine's metrics; no longer a claim):
with :math:`\Delta\phi_i = |\phi(f_{i+1}) - \phi(f_i)|` of the unwrapped relative
phase, ``max_i Δφ_i / median_i Δφ_i`` (``ABRUPT_RATIO = 10`` marks "abrupt") and the
same ratio for the steps of the complex amplitude ratio :math:`z_1/z_2`.  How abrupt
the phase step looks depends on the grid: :math:`\mathrm{Re}(z_1/z_2)` moves linearly
through zero while :math:`\mathrm{Im}(z_1/z_2)` stays small (about 0.012), so the
phase is an arctangent of width about 0.09 Hz, which a 0.1 Hz grid shows as one step.

Transition (``metrics["transition"]``, :mod:`ofc_mj.sims.sim9_transition`): the
frequency where :math:`|\phi| = 90^\circ` (:math:`\mathrm{Re}(z_1/z_2) = 0`), and
where it is 45 and 135 deg (the width), located by Brent's method on the exact mean
path of the linear model with extra solves between the bracketing grid frequencies
(seed-free; any grid that contains 1.5 and 4 Hz gives the same frequencies to
``XTOL_HZ``), with the amplitude ratio along the path; for the optimal controller
and for the noise-free plan.

Claims and competitors (:mod:`ofc_mj.sims.sim9_claims`; both are predictions):

* ``phase_transition`` against the **noise-free plan**: the optimum of the same cost
  on the same body without motor noise (:func:`~ofc_mj.sims.sim9_tracking.plan_task`),
  i.e. the trajectory a planner that ignores the noise would choose; a trajectory
  tracker of it has that plan as its mean path.  It is the right rival for a
  statistic of the *mean* path: section 4's tracker of the optimal controller's own
  mean path reproduces that path by construction (``tracking_steady_mismatch_max_m``
  in the claim's values), so it shares every mean-path statistic and cannot test
  one; a planner that chooses its own path can.  If the plan shows the same crossing,
  the coordination change comes from the mechanics and the effort cost, not from the
  noise that optimal feedback control is about: the claim is then no evidence.
* ``perturbation_compensated`` against the **joint tracker**: section 4's optimal
  tracker of the mean joints :math:`X_1, X_2` (a target on both at every step, the
  same body, noise, effort and start, ``tracking_iterations`` rounds of target
  adjustment; :func:`ofc_mj.sims.competitors.fit_tracking`), the desired-trajectory
  hypothesis at the level of the joints (as Sim 8's joint tracker): it corrects every
  joint deviation, where the optimal controller corrects only the end-effector's.
  Its same statistics come from its exact expected response to the same
  perturbation (:func:`~ofc_mj.sims.sim9_tracking.perturbation_response` with its
  gains; ``metrics["competitors"]["tracking"]``).

Perturbation experiment ("an independent random number sampled from
:math:`N(0, 30^2)` was added to each signal, for 1 time step").  Readings:

* One draw :math:`\Delta \in R^m` (``m = 3`` actuators, independent
  :math:`N(0, 30^2)` entries, from ``piece_seed(seed, "perturbation")``) is
  added to the control signal :math:`u_s` of every actuator at the single step
  ``s = step_at(perturb_time_ms)`` (default 2500 ms, in the steady window), the
  same :math:`\Delta` in every trial and at every frequency, so the mean response
  is that of one perturbation (a random :math:`\Delta` per trial would average
  to a zero mean response).  It is added *after* the motor noise: an external
  disturbance, not scaled by the signal-dependent noise.  The controller does
  not expect it (its gains are those of the unperturbed problem).
* Model form (exact in both engines, no change to any shared module): the
  disturbance enters the plant as :math:`B\Delta`, which is additive process
  noise :math:`C_0 \xi_s` with :math:`C_0 = 30\,B` (plant rows; zero on the
  constant) and draws :math:`\xi_s = \Delta/30` at step ``s``, :math:`\xi = 0`
  at every other step.  The linear engine runs :func:`ofc_mj.simulate` on the
  problem with that ``C0`` (and the *unperturbed* solution's gains);
  :func:`ofc_mj.physics.run` adds the same :math:`C_0\xi_s` to the MuJoCo state
  after the step.  For the arm, ``B`` is non-zero only on the activations and
  MuJoCo's ``filterexact`` activation update is affine in ``ctrl`` (no control
  limits), so adding :math:`B\Delta` to ``act`` after the step equals adding
  :math:`\Delta` to ``ctrl`` at that step (``B`` from finite differences, exact
  to rounding).
* Common random numbers: the perturbed and unperturbed runs use the same noise
  draws; the response is the mean over the first ``perturb_trials`` trials of
  (perturbed - unperturbed) for every joint :math:`X_1, X_2`, the end-effector
  :math:`E`, every actuator force and control signal.  In the linear model the
  mean response equals exactly the noise-free recursion
  :func:`perturbation_response` (the multiplicative-noise term has zero mean
  given the past), reported as the linear engine's ``*_expected`` values.
* Compensation (per frequency): peak :math:`|\delta X_i|` and :math:`|\delta E|`
  within ``response_window_ms`` after the perturbation; ``compensation_time_s``:
  the time from the perturbation until :math:`|\delta E|` falls below
  ``compensation_fraction`` (10 %) of its peak and stays below for the rest of
  the window (``perturbation_target_phase_deg``: the phase ``360 f t`` of the target
  sinusoid at the perturbation, on which, with ``f``, the response depends: the gains are
  periodic in the movement, the filter's most (about 55 % peak-to-mean for ``K``,
  5 % for ``L``), because the motor noise and hence the estimation error scale
  with the control);
  ``joint_residual_fraction``: :math:`\max_i|\delta X_i|` at that
  time relative to :math:`\max_i` peak :math:`|\delta X_i|` (the joints'
  deviation that the end-effector no longer shows).

Other readings:

* **Time (reading R5).** Step ``s`` is at :math:`s\,\Delta t` (``step = msec/10``),
  so the target of step 1 is :math:`0.6 + 0.1\sin(2\pi f \Delta t)`, and the
  arm starts at rest at its rest lengths (``plant.x0``, zero force) at step 1.
* **Monte Carlo.**  ``n_trials = 1000`` per frequency (the notes give none;
  ``Config.quick``: 40 trials, 4 frequencies).  The same noise draws at every
  frequency (the seed ``piece_seed(seed, "noise")`` is shared: common random
  numbers across ``f``, so neighbouring frequencies differ by the controller,
  not by the sample) and in both engines.  Trials are processed in chunks of
  ``chunk_trials`` and only per-step means and covariances are accumulated
  (Chan's pairwise update), never the trials themselves, so memory does not
  grow with ``n_trials``.

This module holds the parameters and the science; the task at one frequency, its
perturbation, the chunked Monte Carlo and the competitors' paths are
:mod:`ofc_mj.sims.sim9_tracking`, the phase fits, mode switch and metrics
:mod:`ofc_mj.sims.sim9_analysis`, the grid-free transition
:mod:`ofc_mj.sims.sim9_transition`, the claims :mod:`ofc_mj.sims.sim9_claims`, the
figures :mod:`ofc_mj.sims.sim9_plot`.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from ofc_mj import tasks, validation
from ofc_mj.executors import Piece
from ofc_mj.scene import Scene, arm_scene, check_trials, mujoco_qpos
from ofc_mj.sims import common
from ofc_mj.sims.framework import Context, Outcome, SimSpec
from ofc_mj.sims.sim9_analysis import (
    ABRUPT_RATIO,
    competitor_metrics,
    engine_metrics,
    mode_switch,
    sinusoid_fit,
)
from ofc_mj.sims.sim9_claims import claims
from ofc_mj.sims.sim9_plot import plot
from ofc_mj.sims.sim9_tracking import (
    Moments,
    build_task,
    frequency_piece,
    perturbation_response,
    perturbed,
    plan_task,
    target_path,
)
from ofc_mj.sims.sim9_transition import transition_piece

__all__ = [
    "ABRUPT_RATIO",
    "FREQUENCIES_HZ",
    "SPEC",
    "Config",
    "Moments",
    "build_task",
    "claims",
    "mode_switch",
    "perturbation_response",
    "perturbed",
    "plan_task",
    "plot",
    "run",
    "science",
    "sinusoid_fit",
    "target_path",
]

#: The paper's frequencies: 1.5 Hz to 4 Hz in 0.1 Hz steps (26 controllers).
FREQUENCIES_HZ = tuple(round(1.5 + 0.1 * i, 1) for i in range(26))


@dataclasses.dataclass(frozen=True)
class Config:
    """Sim 9 parameters (paper defaults; readings in the module docstring).

    Attributes:
      n_trials: Monte Carlo trials per frequency (>= 2).
      frequencies_hz: the tracked frequencies (Hz), increasing.
      M: point masses of the arm (the notes: 2).
      center_m, amplitude_m: the sinusoid's centre and modulation (m).
      horizon: T, steps with a target (500).
      steady_start_ms, steady_stop_ms: the steady window (ms, step = msec/10).
      perturb_time_ms: the step of the one-step perturbation (ms).
      perturb_sd: standard deviation of each actuator's perturbation (control units).
      perturb_trials: trials of the perturbation pair (the first ones; at most n_trials).
      response_window_ms: the window after the perturbation for peaks and compensation.
      compensation_fraction: ``|dE|`` below this fraction of its peak = compensated.
      chunk_trials: trials simulated at once (memory bound, not a model parameter).
      tracking_iterations: rounds of section 4's target adjustment of the competing
        joint tracker (module docstring).
    """

    n_trials: int = 1000
    frequencies_hz: tuple[float, ...] = FREQUENCIES_HZ
    M: int = 2
    center_m: float = 0.6
    amplitude_m: float = 0.1
    horizon: int = 500
    steady_start_ms: float = 1000.0
    steady_stop_ms: float = 4500.0
    perturb_time_ms: float = 2500.0
    perturb_sd: float = 30.0
    perturb_trials: int = 200
    response_window_ms: float = 1000.0
    compensation_fraction: float = 0.1
    chunk_trials: int = 250
    tracking_iterations: int = 8

    def __post_init__(self):
        validation.integer("n_trials", self.n_trials, low=2)
        validation.integer("M", self.M, low=2)
        T = validation.integer("horizon", self.horizon, low=2)
        validation.integer("perturb_trials", self.perturb_trials, low=2)
        validation.integer("chunk_trials", self.chunk_trials, low=1)
        validation.integer("tracking_iterations", self.tracking_iterations, low=0)
        if not isinstance(self.frequencies_hz, (tuple, list, np.ndarray)):
            raise TypeError("frequencies_hz must be a sequence of frequencies (Hz), got "
                            f"{validation.describe(self.frequencies_hz)}")
        freqs = tuple(validation.real("frequencies_hz", f, low=0, low_open=True)
                      for f in self.frequencies_hz)
        if len(freqs) < 1 or any(b <= a for a, b in zip(freqs, freqs[1:], strict=False)):
            raise ValueError(f"frequencies_hz must be non-empty and increasing, got {freqs}")
        object.__setattr__(self, "frequencies_hz", freqs)
        for name in ("center_m", "amplitude_m", "perturb_sd", "steady_start_ms",
                     "steady_stop_ms", "perturb_time_ms", "response_window_ms"):
            value = validation.real(name, getattr(self, name), low=0, low_open=True)
            object.__setattr__(self, name, value)
        validation.real("compensation_fraction", self.compensation_fraction, low=0, high=1,
                        low_open=True, high_open=True)
        s0, s1 = tasks.step_at(self.steady_start_ms), tasks.step_at(self.steady_stop_ms)
        if not 1 <= s0 < s1 <= T:
            raise ValueError(
                f"steady_start_ms, steady_stop_ms must give steps 1 <= start < stop <= "
                f"horizon = {T}, got {s0}, {s1}"
            )
        k = tasks.step_at(self.perturb_time_ms)
        if not 1 <= k <= T - 2:
            raise ValueError(
                f"perturb_time_ms must give a step in 1..horizon-2 = 1..{T - 2}, got {k}"
            )
        tasks.step_at(self.response_window_ms)

    @classmethod
    def quick(cls) -> Config:
        """The ``--quick`` size: 4 frequencies, 40 trials (all of them perturbed), 4 rounds
        of the tracker's target adjustment."""
        return cls(n_trials=40, frequencies_hz=(1.5, 2.5, 3.0, 4.0), perturb_trials=40,
                   tracking_iterations=4)

    # derived steps (0-based indices into the state axis)
    @property
    def steady_index(self) -> slice:
        """State indices (0-based) of the steady window."""
        return slice(tasks.step_at(self.steady_start_ms) - 1, tasks.step_at(self.steady_stop_ms))

    @property
    def perturb_index(self) -> int:
        """0-based index of the perturbed control (u at step ``step_at(perturb_time_ms)``)."""
        return tasks.step_at(self.perturb_time_ms) - 1

    @property
    def n_perturbed(self) -> int:
        return min(self.perturb_trials, self.n_trials)


# --------------------------------------------------------------------------- science
def science(config: Config, ctx: Context) -> Outcome:
    """Sim 9 (module docstring): one piece per frequency, then metrics across ``f``."""
    z = np.random.default_rng(ctx.seed_for("perturbation")).standard_normal(
        common.load_linear_plant("telescopic_arm", M=config.M)[0].nu
    )
    noise_seed = ctx.seed_for("noise")
    pieces = [
        Piece(f"f={f:g}Hz", frequency_piece, (config, f, noise_seed, z, ctx.engines))
        for f in config.frequencies_hz
    ]
    results = list(ctx.run_pieces(pieces).values())
    metrics = {e: engine_metrics(config, results, e) for e in ctx.engines}
    t0 = time.perf_counter()
    transitions = _transitions(config, results, ctx)
    search_s = time.perf_counter() - t0
    metrics["competitors"] = competitor_metrics(config, results)
    metrics["transition"] = {c: {k: v for k, v in tr.items() if not k.startswith("path")}
                             for c, tr in transitions.items()}
    data = _data(config, results, ctx.engines, z)
    data.update(_competitor_data(config, results, transitions))
    data["timing_solve_s"] = np.array([r["solve_s"] for r in results])
    data["timing_competitors_s"] = np.array([r["competitor_s"] for r in results])
    data["timing_transition_s"] = np.array(search_s)
    for e in ctx.engines:
        data[f"timing_monte_carlo_{e}_s"] = np.array([r["mc_s"][e] for r in results])
    return Outcome(
        expected_cost={f"f={r['frequency_hz']:g}Hz": r["expected_cost"] for r in results},
        metrics=metrics,
        data=data,
        notes=_notes(config, metrics, ctx.engines, z),
    )


def _data(config: Config, results: list[dict], engines, z) -> dict:
    dt = common.ARM.dt
    k0 = config.perturb_index
    data = {
        "frequency_hz": np.array([r["frequency_hz"] for r in results]),
        "time_s": (np.arange(config.horizon) + 1) * dt,
        "targets_m": np.array([target_path(config, r["frequency_hz"]) for r in results]),
        "perturbation": config.perturb_sd * np.asarray(z),
        "perturb_time_s": np.array((k0 + 1) * dt),
        "response_time_s": (np.arange(results[0]["dx_expected"].shape[0]) + 1) * dt,
        "x_mean_expected": np.array([r["x_mean_expected"] for r in results]),
        "force_index": np.asarray(results[0]["force_index"]),
        "force_gain": np.asarray(results[0]["force_gain"]),
        "actuator_names": np.asarray(results[0]["actuator_names"]),
        "dx_expected": np.array([r["dx_expected"] for r in results]),
        "du_expected": np.array([r["du_expected"] for r in results]),
    }
    for e in engines:
        eng = [r["engines"][e] for r in results]
        data[f"{e}_x_mean"] = np.array([q["x_mean"] for q in eng])
        data[f"{e}_u_mean"] = np.array([q["u_mean"] for q in eng])
        data[f"{e}_dx_mean"] = np.array([q["dx_mean"] for q in eng])
        data[f"{e}_dx_sem"] = np.array([q["dx_sem"] for q in eng])
        data[f"{e}_du_mean"] = np.array([q["du_mean"] for q in eng])
    return data


def _transitions(config: Config, results: list[dict], ctx: Context) -> dict[str, dict]:
    """The grid-free transition of the optimal mean path and of the noise-free plan."""
    freqs = [r["frequency_hz"] for r in results]
    grid = {"optimal": [r["x_mean_expected"] for r in results],
            "noise_free_plan": [r["competitors"]["plan_x_mean"] for r in results]}
    pieces = [Piece(f"transition:{c}", transition_piece, (config, c, freqs, x))
              for c, x in grid.items()]
    return {r["controller"]: r for r in ctx.run_pieces(pieces).values()}


def _competitor_data(config: Config, results: list[dict], transitions: dict[str, dict]) -> dict:
    """The competitors' arrays for the figures (exact, seed-free; mean paths: joints only)."""
    comp = [r["competitors"] for r in results]
    M = config.M
    data = {
        "tracking_joints_mean_expected": np.array([c["tracking_x_mean"][:, :M] for c in comp]),
        "tracking_dx_expected": np.array([c["tracking_dx_expected"] for c in comp]),
        "tracking_du_expected": np.array([c["tracking_du_expected"] for c in comp]),
        "plan_joints_mean_expected": np.array([c["plan_x_mean"][:, :M] for c in comp]),
    }
    for c, tr in transitions.items():
        for key in ("path_hz", "path_ratio_re", "path_ratio_im"):
            data[f"transition_{c}_{key}"] = np.asarray(tr[key], dtype=float)
    return data


def _notes(config: Config, metrics: dict, engines, z) -> str:
    e = engines[0]
    m = metrics[e]
    ms = m["mode_switch"]
    f = m["frequency_hz"]
    parts = [
        f"Readings: M = {config.M}, target every step (P = {config.horizon}, w = 1/(P+2)), "
        f"no stopping, step s at s*10 ms (reading R5), ARM noise/effort; perturbation: one draw "
        f"{np.round(config.perturb_sd * np.asarray(z), 2).tolist()} added to the controls at "
        f"{config.perturb_time_ms:g} ms in every trial (as C0 = {config.perturb_sd:g} B, xi at "
        f"that step), common random numbers.",
        f"{m['n_trials']} trials per f ({e}): relative phase X2 vs X1 "
        f"{m['relative_phase_deg'][0]:.1f} deg at {f[0]:g} Hz, "
        f"{m['relative_phase_deg'][-1]:.1f} deg at {f[-1]:g} Hz; tracking rms error "
        f"{1e3 * m['tracking_rms_error_m'][0]:.1f} -> "
        f"{1e3 * m['tracking_rms_error_m'][-1]:.1f} mm; "
        f"control correlation (mean signals) {m['control_correlation_mean'][0]:.2f} -> "
        f"{m['control_correlation_mean'][-1]:.2f}.",
    ]
    tr = metrics.get("transition", {})
    for name, label in (("optimal", "Exact mean path (grid-free)"),
                        ("noise_free_plan", "noise-free plan (competitor)")):
        t = tr.get(name, {})
        if t.get("crossing_hz") is not None and t.get("width_hz") is not None:
            parts.append(
                f"{label}: |phase| crosses 90 deg at {t['crossing_hz']:.4f} Hz, 45 -> 135 deg "
                f"over {1e3 * t['width_hz']:.1f} mHz (Re X1/X2 slope "
                f"{t['ratio_re_slope_per_hz']:.3f}/Hz, Im {t['ratio_im'][1]:.4f} at the "
                f"crossing)."
            )
    if ms.get("abrupt") is not None:
        parts.append(
            f"On the grid: largest phase step {ms['largest_phase_jump_deg']:.1f} deg between "
            f"{ms['largest_jump_between_hz'][0]:g} and {ms['largest_jump_between_hz'][1]:g} Hz "
            f"({ms['phase_jump_ratio']:.0f} x the median), a property of the grid: the "
            f"complex amplitude ratio X1/X2 changes smoothly (largest/median step "
            f"{ms['amplitude_ratio_step_ratio']:.1f})."
        )
    p = m["perturbation_peak_joint_deviation_m"][0]
    parts.append(
        f"Perturbation at {f[0]:g} Hz: peak |dX1|, |dX2| = {1e3 * p[0]:.1f}, {1e3 * p[1]:.1f} mm, "
        f"peak |dE| = {1e3 * m['perturbation_peak_endpoint_deviation_m'][0]:.1f} mm, "
        f"compensated after {m['perturbation_compensation_time_s'][0]} s"
    )
    tc = [v for v in m["perturbation_compensation_time_s"] if v is not None]
    if tc:
        parts[-1] += (
            f" (over all f: {min(tc):.2f}-{max(tc):.2f} s, not monotonic in f: it depends on "
            "the phase of the movement at the perturbation and on f)"
        )
    trk = metrics.get("competitors", {}).get("tracking")
    if trk is not None:
        res = [v for v in trk["perturbation_joint_residual_fraction"] if v is not None]
        parts[-1] += (
            "; the joint tracker (competitor) corrects the joints too: peak |dE| / peak "
            f"|dX| {min(trk['perturbation_endpoint_to_joint_peak_ratio']):.2f}-"
            f"{max(trk['perturbation_endpoint_to_joint_peak_ratio']):.2f}"
            + (f", joints at {min(res):.2f}-{max(res):.2f} of their peak when the "
               "end-effector is compensated" if res else "")
        )
    parts[-1] += (". The notes give no numbers (the main text shows the phase and the "
                  "perturbation response).")
    return " ".join(parts)


def scene(config, *, seed, n_trials: int) -> Scene:
    """The middle frequency of ``config.frequencies_hz``: the sinusoid's range and centre."""
    n_trials = check_trials(n_trials)
    f = config.frequencies_hz[len(config.frequencies_hz) // 2]
    tp = build_task(config, f)
    qpos = mujoco_qpos(tp, n_trials=n_trials, seed=seed)
    c, a = config.center_m, config.amplitude_m
    lines = [(c + a, f"target {c:g} +- {a:g} m"), (c - a, ""), (c, "centre")]
    return arm_scene(tp, qpos, lines,
                     f"Sim 9: tracking a {f:g} Hz sinusoid, M = {config.M}, {n_trials} trials")


SPEC = SimSpec(
    name="sim9",
    weight=7,
    title="Arm tracking a sinusoid",
    description=(
        "Telescopic arm (M=2) tracking a 1.5-4 Hz sinusoid: joint phase, control correlation, "
        "one-step perturbation"
    ),
    config=Config,
    science=science,
    claims=claims,
    plot=plot,
    scene=scene,
)
run = SPEC.run
