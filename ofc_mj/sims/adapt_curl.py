r"""Adaptation to a curl force field (notes, section 6; Shadmehr & Mussa-Ivaldi 1994).

Centre-out reaches of the notes' point mass (:mod:`ofc_mj.sims.adapt_common`: 10 cm,
``T_m`` = 500 ms, a 200 ms hold at the target) in ``Config.n_directions`` directions,
with a velocity-dependent curl field on the hand

.. math:: F = B v, \qquad B = b \begin{bmatrix} 0 & 1 \\ -1 & 0 \end{bmatrix}, \quad
          b = 13 \text{ N s/m (Shadmehr \& Mussa-Ivaldi 1994)},

in four phases (the belief is what the estimator predicts with and the
controller is optimal for; :mod:`ofc_mj.mismatch`):

==========  =========================  ==============  =======================
phase       real body                  belief          controller
==========  =========================  ==============  =======================
baseline    no field                   no field        optimal for no field
field       field                      no field        the baseline's
adapted     field                      field           re-optimised for field
catch       no field                   field           the adapted one
==========  =========================  ==============  =======================

In MuJoCo the field is written into ``qfrc_applied`` before every step; in the
linear engine it is the affine term of the real body's model; the exact moments
of every phase come from :func:`ofc_mj.mismatch.evaluate` (``metrics["exact"]``).

Competitor (``feedforward``): adaptation without re-optimisation, the
desired-trajectory view.  The internal model learns the field (its estimator
predicts with it, as the adapted one does), and the motor command becomes the
baseline feedback law plus a feed-forward command ``u_ff,t`` that cancels the
field along the baseline mean path (:func:`ofc_mj.mismatch.feedforward_gains`:
least squares on the exact mean, which then follows the baseline mean path to
rounding).  It is the right rival because it explains straight adapted paths
and mirror after-effects without any change of the feedback gains: where the
two differ, only re-optimisation can be responsible.

Claims (thresholds argued here, before the numbers):

* ``field_deviates`` (check): the baseline controller in the field has a mean
  lateral deviation above 10 mm, three times the baseline's endpoint SD
  (3.3 mm): the field's effect must be visible above the noise to say anything.
* ``adapted_path_curved`` (prediction): the re-optimised mean path is *not*
  straight: its largest lateral deviation exceeds 5 mm (1.5 baseline endpoint
  SDs; the Monte Carlo SE of the pooled mean path is under 0.2 mm at the quick
  size) on the side opposite to the field's push.  The cost does not ask for
  straightness, and a curl field does no work (``F . v = 0``): a path bent
  against the field lets the field turn lateral velocity into forward velocity.
  The competitor's path is the baseline's (straight) by construction.
* ``mirror_after_effects`` (prediction): catch trials deviate to the side
  opposite to the field-on deviation by at least half its size (a mirror image,
  as Shadmehr & Mussa-Ivaldi report).  The competitor shows them too (its
  feed-forward is there in catch trials), so this is expected to be no evidence.
* ``precision_restored`` (prediction): the adapted endpoint SD is below 1.5
  times the baseline's (a variance of at most 2.25 times; the SD ratio's
  sampling SE is about 4 % at the quick size, 1.5 % at paper size), i.e.
  re-optimisation removes most of the field's extra variability; the competitor,
  whose gains ignore how the field couples the axes, is expected to fail it.
* ``adapted_cost_lowest`` (check): the exact expected cost of the re-optimised
  controller in the field is below the competitor's: a guarantee (it is optimal
  for that body).

Strength.  The notes' hand is a 1 kg point mass without intrinsic viscosity or
stiffness, lighter and less damped than an arm, so the experiment's 13 N s/m
pushes it much harder than it pushes a subject's hand: in the field phase the
baseline controller leaves the hand far from the target at ``T_m`` and comes back
only partly in the hold.  ``metrics["field_scan"]`` gives the exact phases at a
quarter, half and the full strength (first direction), to show which statements
depend on it.

Todorov (2005, Neural Computation 17:1084) simulates force-field adaptation with
this model class (an optimal controller for the believed dynamics).  Qualitatively
the same phases appear here: curved paths on first exposure, adapted paths near
the target with re-optimised gains, mirror after-effects.  Where we may differ:
our adapted mean paths bend against the field (``adapted_path_curved``) rather
than being straight, and our after-effects are larger than the field-on
deviations at full strength; we do not restate that paper's numbers, which this
package does not hold.

Results (seed 0, paper size, both engines alike): field on, the mean path deviates
by 80 mm (it loops: the 1 kg hand circles in the field) and ends 60 mm from the
target at 500 ms; adapted, it reaches the target (5.6 mm, as the baseline's
5.7 mm) along a path bent 28 mm against the field, with endpoint SD 3.3 mm (baseline
2.3 mm, ratio 1.43); catch trials deviate 208 mm the other way.  The feed-forward
competitor follows the baseline path (0.1 mm), with endpoint SD 6.2 mm (ratio
2.74), after-effects of 160 mm and 1.8 times the adapted controller's exact cost.
At a quarter of the field (3.25 N s/m) the field-on deviation is 32 mm, the
adapted bend 12 mm and the after-effect 41 mm: closer to the experiment's
proportions.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ofc_mj import mismatch, validation
from ofc_mj.controller import solve
from ofc_mj.evaluate import evaluate as evaluate_exact
from ofc_mj.fields import ForceField
from ofc_mj.params import DT
from ofc_mj.sims import adapt_common as ac
from ofc_mj.sims.base import Claim
from ofc_mj.sims.framework import Context, Outcome, SimSpec

__all__ = ["COMPETITOR", "PHASES", "SPEC", "Config", "claims", "phase_runs", "run", "science"]

COMPETITOR = "feedforward"
#: The phases (module docstring) and those the competitor has its own run in.
PHASES = ("baseline", "field", "adapted", "catch")
COMPETITOR_PHASES = ("adapted", "catch")
#: Thresholds (argued in the module docstring).
FIELD_DEVIATION_M = 0.010
CURVED_M = 0.005
MIRROR_FRACTION = 0.5
SD_RATIO = 1.5
#: Shadmehr & Mussa-Ivaldi (1994)'s field strength (N s/m).
PAPER_GAIN = 13.0


@dataclasses.dataclass(frozen=True)
class Config:
    """adapt_curl parameters (paper defaults).

    Attributes:
      n_trials: Monte Carlo trials per direction and phase (>= 2).
      n_directions: reach directions, equally spaced from 90 deg (up).
      distance: reach length (m).
      move_steps: ``T_m``, the step the target must be reached (51: 500 ms).
      hold_steps: steps of the hold at the target after ``T_m``.
      field_gain: ``b`` (N s/m).
      scan_fractions: field strengths of ``metrics["field_scan"]``, as fractions of b.
      n_plotted: trials per direction and phase kept for the figures.
    """

    n_trials: int = 200
    n_directions: int = 8
    distance: float = 0.1
    move_steps: int = 51
    hold_steps: int = 20
    field_gain: float = PAPER_GAIN
    scan_fractions: tuple[float, ...] = (0.25, 0.5, 1.0)
    n_plotted: int = 5

    def __post_init__(self):
        validation.integer("n_trials", self.n_trials, low=2)
        validation.integer("n_directions", self.n_directions, low=1)
        validation.real("distance", self.distance, low=0.0, low_open=True)
        validation.integer("move_steps", self.move_steps, low=3)
        validation.integer("hold_steps", self.hold_steps, low=0)
        validation.real("field_gain", self.field_gain)
        fr = tuple(validation.real("scan_fractions entry", v) for v in self.scan_fractions)
        object.__setattr__(self, "scan_fractions", fr)
        validation.integer("n_plotted", self.n_plotted, low=0)

    @classmethod
    def quick(cls) -> Config:
        """The ``--quick`` size: 25 trials per direction and phase."""
        return cls(n_trials=25)


def angles(config: Config) -> list[float]:
    """The reach directions (deg), from 90 deg counter-clockwise."""
    return [90.0 + 360.0 * k / config.n_directions for k in range(config.n_directions)]


def _field(config: Config, fraction: float = 1.0) -> ForceField:
    return ForceField.curl(fraction * config.field_gain / PAPER_GAIN)


@dataclasses.dataclass(frozen=True)
class _Direction:
    """The two bodies' tasks and the three controllers of one direction."""

    angle: float
    tp: object
    tpf: object
    baseline: object
    adapted: object
    feedforward: mismatch.Gains
    ff_residual_m: float


def _direction(config: Config, angle: float, field: ForceField) -> _Direction:
    tp = ac.reach_task(angle, distance=config.distance, move_steps=config.move_steps,
                       hold_steps=config.hold_steps)
    tpf = mismatch.with_field(tp, field)
    base, adapted = solve(tp.problem), solve(tpf.problem)
    rows = np.concatenate([tp.plant.position_index[:2], tp.plant.velocity_index[:2]])
    mean = evaluate_exact(tp.problem, base.L, base.K).x_mean[:, rows]
    ff, _, residual = mismatch.feedforward_gains(tpf, tpf, base, mean, rows=rows,
                                                 weights=[1.0, 1.0, DT, DT])
    return _Direction(angle, tp, tpf, base, adapted, ff, residual)


def phase_runs(d: _Direction) -> dict[str, tuple]:
    """``{phase: (controller, belief task, field on)}``; competitor phases prefixed ``ff_``."""
    return {
        "baseline": (d.baseline, d.tp, False),
        "field": (d.baseline, d.tp, True),
        "adapted": (d.adapted, d.tpf, True),
        "catch": (d.adapted, d.tpf, False),
        "ff_adapted": (d.feedforward, d.tpf, True),
        "ff_catch": (d.feedforward, d.tpf, False),
    }


def _exact(d: _Direction, config: Config) -> dict:
    out = {}
    pos = np.asarray(d.tp.plant.position_index[:2])
    for phase, (ctrl, belief, on) in phase_runs(d).items():
        real = d.tpf if on else d.tp
        ev = mismatch.evaluate(real.problem, belief.problem, ctrl.L, ctrl.K)
        stats = ac.exact_path_metrics(ev.x_mean, ev.x_cov, pos, d.angle,
                                      distance=config.distance, move_steps=config.move_steps,
                                      dt=DT)
        out[phase] = {**stats, "cost": float(ev.cost), "effort_cost": float(ev.effort_cost)}
    return out


def _group(per_phase: dict) -> dict:
    """``{phase: ..., "competitor": {phase: ...}}`` from the flat ``ff_`` names."""
    out = {p: per_phase[p] for p in PHASES}
    out["competitor"] = {p: per_phase[f"ff_{p}"] for p in COMPETITOR_PHASES}
    return out


def _field_scan(config: Config) -> dict:
    out = {}
    for fr in config.scan_fractions:
        d = _direction(config, angles(config)[0], _field(config, fr))
        ex = _exact(d, config)
        out[f"{fr * config.field_gain:g}"] = {
            "field_lateral_peak_m": ex["field"]["lateral_peak_m"],
            "adapted_lateral_peak_m": ex["adapted"]["lateral_peak_m"],
            "catch_lateral_peak_m": ex["catch"]["lateral_peak_m"],
            "adapted_sd_ratio": ex["adapted"]["endpoint_sd_m"] / ex["baseline"]["endpoint_sd_m"],
            "competitor_sd_ratio": (ex["ff_adapted"]["endpoint_sd_m"]
                                    / ex["baseline"]["endpoint_sd_m"]),
        }
    return out


def science(config: Config, ctx: Context) -> Outcome:
    """adapt_curl (module docstring): four phases per direction, both engines, exact moments."""
    field = _field(config)
    per = {e: {p: [] for p in phase_runs_names()} for e in ctx.engines}
    exact = {p: [] for p in phase_runs_names()}
    data: dict[str, list] = {}
    residual = 0.0
    k = min(config.n_plotted, config.n_trials)
    for i, angle in enumerate(angles(config)):
        d = _direction(config, angle, field)
        residual = max(residual, d.ff_residual_m)
        pos = np.asarray(d.tp.plant.position_index[:2])
        for phase, stats in _exact(d, config).items():
            exact[phase].append(stats)
        for phase, (ctrl, belief, on) in phase_runs(d).items():
            trajs = mismatch.run_engines(d.tp, ctrl, belief=belief, field=field if on else None,
                                         n_trials=config.n_trials, seed=ctx.seed_for(i),
                                         engine=ctx.engine)
            for e, tr in trajs.items():
                p = np.asarray(tr.x)[..., pos]
                per[e][phase].append(ac.path_metrics(p, angle, distance=config.distance,
                                                     move_steps=config.move_steps, dt=DT))
                data.setdefault(f"paths_{phase}_{e}", []).append(p[:k])
                data.setdefault(f"mean_{phase}_{e}", []).append(p.mean(axis=0))
    metrics = {e: _group({p: ac.pooled(v) for p, v in per[e].items()}) for e in ctx.engines}
    metrics["exact"] = _group({p: ac.pooled(v) for p, v in exact.items()})
    metrics["exact"]["feedforward_residual_m"] = residual
    metrics["field_scan"] = _field_scan(config)
    arrays = {key: np.asarray(v) for key, v in data.items()}
    arrays["targets_m"] = np.array([ac.target(a, config.distance) for a in angles(config)])
    ex = metrics["exact"]
    expected = {"baseline": ex["baseline"]["cost"], "adapted": ex["adapted"]["cost"],
                "feedforward": ex["competitor"]["adapted"]["cost"]}
    return Outcome(expected_cost=expected, metrics=metrics, data=arrays, notes=_notes(metrics))


def phase_runs_names() -> tuple[str, ...]:
    """Every run's name: the phases, then the competitor's (``ff_``)."""
    return PHASES + tuple(f"ff_{p}" for p in COMPETITOR_PHASES)


def _notes(metrics: dict) -> str:
    ex = metrics["exact"]
    mm = {p: 1e3 * ex[p]["lateral_peak_m"] for p in PHASES}
    c = ex["competitor"]
    return (
        f"Exact mean lateral peaks (mm, + = left of the reach): baseline {mm['baseline']:.1f}, "
        f"field {mm['field']:.1f}, adapted {mm['adapted']:.1f}, catch {mm['catch']:.1f}; "
        f"feed-forward competitor adapted {1e3 * c['adapted']['lateral_peak_m']:.1f}, catch "
        f"{1e3 * c['catch']['lateral_peak_m']:.1f}. Endpoint SD (mm): baseline "
        f"{1e3 * ex['baseline']['endpoint_sd_m']:.1f}, adapted "
        f"{1e3 * ex['adapted']['endpoint_sd_m']:.1f}, competitor "
        f"{1e3 * c['adapted']['endpoint_sd_m']:.1f}. Shadmehr & Mussa-Ivaldi report curved, "
        f"hooked paths, straight adapted paths and mirror-image after-effects (no numbers here)."
    )


# ----------------------------------------------------------------------------- claims
def _engines(metrics: dict) -> list[str]:
    return [e for e in ("linear", "mujoco") if e in metrics]


def _curved(m: dict, field_sign: float) -> tuple[float, bool]:
    lat = m["lateral_peak_m"]
    return lat, bool(abs(lat) > CURVED_M and np.sign(lat) == -field_sign)


def _mirror(field_lat: float, catch_lat: float) -> bool:
    return bool(np.sign(catch_lat) == -np.sign(field_lat)
                and abs(catch_lat) >= MIRROR_FRACTION * abs(field_lat))


def claims(metrics: dict, *, config: dict, expected_cost) -> list[Claim]:
    """The claims of the module docstring, from the saved metrics."""
    engines = _engines(metrics)
    field = {e: metrics[e]["field"]["lateral_peak_m"] for e in engines}
    out = [Claim(
        id="field_deviates",
        text=(f"In the field the baseline controller's mean path deviates laterally by more "
              f"than {1e3 * FIELD_DEVIATION_M:g} mm"),
        holds=all(abs(v) > FIELD_DEVIATION_M for v in field.values()),
        values={"threshold_m": FIELD_DEVIATION_M, **{e: {"lateral_peak_m": v}
                                                      for e, v in field.items()}},
    )]
    vals, rivals = {}, {}
    for e in engines:
        s = np.sign(field[e])
        vals[e] = _curved(metrics[e]["adapted"], s)
        rivals[e] = _curved(metrics[e]["competitor"]["adapted"], s)
    out.append(Claim(
        id="adapted_path_curved",
        text=(f"Re-optimised for the field, the mean path is not straight: it bends against "
              f"the field by more than {1e3 * CURVED_M:g} mm (the cost does not ask for "
              f"straightness); the feed-forward competitor keeps the baseline's straight path"),
        holds=all(v[1] for v in vals.values()),
        values={"threshold_m": CURVED_M, **{e: {"lateral_peak_m": v[0]} for e, v in vals.items()}},
        kind="prediction", competitor=COMPETITOR,
        competitor_values={e: {"lateral_peak_m": v[0]} for e, v in rivals.items()},
        competitor_holds=all(v[1] for v in rivals.values()),
    ))
    mirror = {e: metrics[e]["catch"]["lateral_peak_m"] for e in engines}
    rmirror = {e: metrics[e]["competitor"]["catch"]["lateral_peak_m"] for e in engines}
    out.append(Claim(
        id="mirror_after_effects",
        text=(f"Catch trials (field off, adapted controller) deviate to the other side, by at "
              f"least {MIRROR_FRACTION:g} of the field-on deviation (mirror-image after-effects)"),
        holds=all(_mirror(field[e], mirror[e]) for e in engines),
        values={"fraction": MIRROR_FRACTION, **{
            e: {"field_lateral_peak_m": field[e], "catch_lateral_peak_m": mirror[e]}
            for e in engines}},
        kind="prediction", competitor=COMPETITOR,
        competitor_values={e: {"catch_lateral_peak_m": v} for e, v in rmirror.items()},
        competitor_holds=all(_mirror(field[e], rmirror[e]) for e in engines),
    ))
    ratio = {e: metrics[e]["adapted"]["endpoint_sd_m"] / metrics[e]["baseline"]["endpoint_sd_m"]
             for e in engines}
    rratio = {e: (metrics[e]["competitor"]["adapted"]["endpoint_sd_m"]
                  / metrics[e]["baseline"]["endpoint_sd_m"]) for e in engines}
    out.append(Claim(
        id="precision_restored",
        text=(f"After adaptation the endpoint SD is below {SD_RATIO:g} times the baseline's "
              f"(re-optimised gains remove most of the field's extra variability)"),
        holds=all(v < SD_RATIO for v in ratio.values()),
        values={"threshold": SD_RATIO, **{e: {"sd_ratio": v} for e, v in ratio.items()}},
        kind="prediction", competitor=COMPETITOR,
        competitor_values={e: {"sd_ratio": v} for e, v in rratio.items()},
        competitor_holds=all(v < SD_RATIO for v in rratio.values()),
    ))
    ex = metrics["exact"]
    opt, ff = ex["adapted"]["cost"], ex["competitor"]["adapted"]["cost"]
    out.append(Claim(
        id="adapted_cost_lowest",
        text="In the field, the re-optimised controller's exact expected cost is below the "
             "feed-forward competitor's (a guarantee: it is optimal for that body)",
        holds=bool(opt < ff), values={"adapted": opt, "feedforward": ff},
    ))
    return out


from ofc_mj.sims.adapt_curl_plot import plot, scene  # noqa: E402  (uses this module)

SPEC = SimSpec(
    name="adapt_curl",
    weight=5,
    title="Adaptation to a curl force field",
    description="Centre-out reaches in a curl field: baseline, field, adapted, catch trials",
    config=Config,
    science=science,
    claims=claims,
    plot=plot,
    scene=scene,
)
run = SPEC.run
