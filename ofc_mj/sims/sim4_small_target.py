r"""Sim 4: via points with one smaller target.

Notes, section 3 (Sim 4): the via-point task of Sim 3 (section 2; the Sims 1-6
setting :data:`ofc_mj.sims.common.POINT_MASS`, second-order filters, 4 steps of
extra delay) with "the spatial error at the smaller target scaled by a factor
of 2" (its diameter was half that of the others), and the predefined passage
times 550, 950 and 1400 ms.  The task is built by
:func:`ofc_mj.sims.via_points.build` (shared with Sim 3).

Readings:

* reading R10: the scaling multiplies the small target's error rows by 2
  (``Constraint.scale = 2``, its ``Q`` by 4); ``P`` (and so ``w = 1/(P+2)``)
  is unchanged.
* Layout (reading R13: Fig 3B of the main text is not available): start
  (0, 0), intermediate targets (0.10, 0.06), (0.18, 0.0), (0.26, 0.07) m and
  end point (0.34, 0.02) m, a zig-zag of about 42 cm (``Config.targets``).
  The start is the exact initial state, at rest; ``P = 4`` (three
  intermediate targets and the end point).
* Which target is small: the second intermediate one (at 950 ms) by default
  (``Config.small_target``, 0-based among the intermediate targets; it must be
  an intermediate target in both timings below, so not the last one).
* Variance at a target: the trace of the 2x2 positional covariance over
  trials at its passage step (as in Sim 3).

Timing (reading R16): two readings, both run side by side.

* ``end_after`` (the default): the three times are the *intermediate*
  targets' passage times and the movement ends later, at ``Config.duration_ms``
  = 1900 ms (500 ms after the last intermediate target, about the first
  interval, 550 ms, which also includes a start from rest); ``T = 190``
  (reading R5: ``x_t`` at ``10 t`` ms, a time ``ms`` is step ``ms / 10``),
  stopping at ``T``; ``P = 4``.
* ``end_at_last``: the last of the three times is the movement's end: the
  movement ends at 1400 ms (``T = 140``) at the last intermediate target of the
  default layout, which becomes the end point (stopping there); the end point
  (0.34, 0.02) m is dropped, two intermediate targets at 550 and 950 ms remain
  (``P = 3``).  The small target is the same point at the same time.

The default is ``end_after`` because the notes' Sim 4 is "the via-point task of
Sim 3", and in Sim 3 "passage times" are the intermediate targets' times (the
ones the search optimises), three of them, with the movement's end given
apart; three "predefined passage times" then read as Sim 3's three
intermediate times, fixed instead of searched, on a layout with the same number
of targets.  Its weakness is that the end time (1900 ms) is not in the notes;
the ``end_at_last`` reading needs no invented time, and its 1400 ms is close to
Sim 3's 1520 ms, but it drops one of Sim 3's targets.  Both readings are
reported; the claims are computed for both (ids suffixed ``_end_at_last`` for
the second); the default's numbers are the metrics' top level, the other's
are under ``metrics[engine]["end_at_last"]``.

The comparison run is otherwise identical with all targets of normal size; both
controllers run with the same noise draws (common random numbers) in every
engine, so ``variance_ratio_small_target`` (small-run variance at the small
target over normal-run variance there) compares like with like.

Competitor (:func:`ofc_mj.sims.competitors.fit_tracking`): section 4's optimal
trajectory-tracking controller of each run's own mean path (the small run's
path for the small run, the normal run's for the normal run), with position
targets at ``Config.tracking_points`` steps equally spaced in time and the
task's stopping term, ``Config.tracking_iterations`` rounds of target
adjustment, on the same body, noise, delay, effort weight and initial state.
It is the desired-trajectory account of the experiment: plan the path (the
same one the optimal controller takes, small target included), then track it.
The tracker does not see target size, only the planned path, so whatever it
does differently at the small target comes from the path alone.  Its gains run
on the same task with the same noise draws, and the same statistics are
computed for it.

Predictions (each against the tracker, in each reading):

* ``small_target_less_variance``: the variance at the small target is lower
  than at the same target of normal size, by more than ``MARGIN`` = 10 %
  (ratio < 0.9).  For the optimal controller this is close to a guarantee of
  the mathematics (a larger weight on one error); what makes it a prediction is
  whether the rival gets it too.  It does: the trackers' ratio is about 0.88
  (0.83 in the ``end_at_last`` reading; the small run's mean path alone lowers
  the variance there), so this prediction is reported as no evidence.
* ``variance_rises_after_small_target``: between the small target and the next
  target the variance rises higher than in the normal run (peak ratio
  > 1 + ``MARGIN``).  Theory: at the small target only its position matters, so
  the optimal controller buys positional precision there with velocity
  variance (task-irrelevant at that instant: the velocity variance at the small
  target rises by a third, ratio 1.34 in both readings at the paper's size,
  ``velocity_variance_ratio_small_target``, where the trackers' falls by about
  15 %), which
  turns into positional variance once the target is passed and is corrected
  only as the next target approaches.  A tracker corrects velocity deviations
  from the planned path as well and shows no such rise (peak ratio about 1).

``MARGIN`` is argued from the sampling error: the ratios' standard deviation
over seeds at the quick size (200 trials, common random numbers; seeds 1-8,
both statistics, both controllers, both readings) is 0.02-0.05, about 0.03
typically, and 10 % is 3 such standard deviations: a change that a quick run
tells from none, in either direction (at the paper's 1000 trials the standard
deviations are :math:`\sqrt 5` times smaller, so 10 % is 4-11 of them).  The
margin decides one verdict against the tracker: without it (peak ratio > 1)
the ``end_at_last`` trackers' peak ratio (1.03 +- 0.04 over seeds, 1.06 at
seed 0 quick) would meet the second prediction too, by a change of the size of
the sampling error.  At the quick size a verdict within 2 standard deviations
of its bound can flip with the seed (that tracker's, and the ``end_at_last``
optimal peak ratio, 1.22 +- 0.05).

The statistics beside the claims: the peak's time (``after_small_peak_ms``),
the rise from the small target to the peak in each run (``after_small_rise``),
and the trackers' fit (their mean paths' largest gap to the optimal ones, time
matched, ``tracking.mean_path_gap_m``: 0.4-0.7 mm, a fifth of the smallest
positional SD at a target, 3 mm).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ofc_mj import solve, validation
from ofc_mj.scene import Scene, check_trials, mujoco_qpos, via_markers
from ofc_mj.sims import common, competitors
from ofc_mj.sims import via_points as vp
from ofc_mj.sims.base import Claim
from ofc_mj.sims.framework import Context, Outcome, SimSpec
from ofc_mj.sims.sim4_small_target_plot import plot

__all__ = [
    "COMPETITOR",
    "DEFAULT_TARGETS",
    "MARGIN",
    "READINGS",
    "RUNS",
    "SPEC",
    "Config",
    "Layout",
    "claims",
    "layouts",
    "plot",
    "run",
    "science",
]

#: Reading of the Fig 3B layout (reading R13): start, 3 intermediate targets, end (m).
DEFAULT_TARGETS = ((0.0, 0.0), (0.10, 0.06), (0.18, 0.0), (0.26, 0.07), (0.34, 0.02))
#: The two runs: one target small, all of normal size.
RUNS = ("small", "normal")
#: The two readings of the notes' timing (reading R16), the default first.
READINGS = ("end_after", "end_at_last")
#: The competitor's name in the claims: section 4's tracker of each run's mean path.
COMPETITOR = "tracking"
#: The smallest relative change the claims count (module docstring: 3 standard
#: deviations of the ratios at the quick size).
MARGIN = 0.1


@dataclasses.dataclass(frozen=True)
class Config:
    """Sim 4 parameters (notes defaults; readings in the module docstring).

    Attributes:
      n_trials: Monte Carlo trials per run, controller and engine (the notes give none).
      targets: start, intermediate targets and end point, (K, 2) in m.
      passage_ms: passage times of the intermediate targets (notes: 550, 950, 1400 ms).
      duration_ms: movement end, the end point's step (reading ``end_after``: 1900 ms).
      small_target: which intermediate target is small (0-based; not the last).
      small_scale: factor on the small target's error rows (reading R10: 2).
      target_diameter_m: drawn diameter of a normal target (figure only; the small
        one is drawn ``1 / small_scale`` as large).
      tracking_points: targets of the competing trackers, equally spaced in time.
      tracking_iterations: rounds of the trackers' target adjustment.
    """

    n_trials: int = 1000
    targets: tuple[tuple[float, float], ...] = DEFAULT_TARGETS
    passage_ms: tuple[int, ...] = (550, 950, 1400)
    duration_ms: int = 1900
    small_target: int = 1
    small_scale: float = 2.0
    target_diameter_m: float = 0.02
    tracking_points: int = 20
    tracking_iterations: int = 2

    def __post_init__(self):
        validation.integer("n_trials", self.n_trials, low=2)
        targets = vp.check_targets(self.targets)
        object.__setattr__(self, "targets", targets)
        k = len(targets) - 2
        if k < 2:
            raise ValueError(
                f"targets must have at least 2 intermediate targets (the end_at_last reading "
                f"ends at the last one), got {k}"
            )
        vp.passage_steps("passage_ms", self.passage_ms, count=k, duration_ms=self.duration_ms)
        validation.integer("small_target", self.small_target, low=0, high=k - 2)
        validation.real("small_scale", self.small_scale, low=0, low_open=True)
        validation.real("target_diameter_m", self.target_diameter_m, low=0, low_open=True)
        validation.integer("tracking_points", self.tracking_points, low=1,
                           high=self.passage_ms[-1] // 10)
        validation.integer("tracking_iterations", self.tracking_iterations, low=0)

    @classmethod
    def quick(cls) -> Config:
        """Small size: fewer trials."""
        return cls(n_trials=200)


@dataclasses.dataclass(frozen=True, eq=False)
class Layout:
    """One reading of the timing: where and when the targets are.

    Attributes:
      reading: ``"end_after"`` or ``"end_at_last"`` (module docstring).
      start: (2,) the start, m.
      goals: (P, 2) the intermediate targets and the end point, m.
      steps: (P,) their steps; the last is ``T``.
      scales: ``{"small": (P,), "normal": (P,)}`` error-row factors of each run.
      small: the small target's index among ``goals``.
    """

    reading: str
    start: np.ndarray
    goals: np.ndarray
    steps: np.ndarray
    scales: dict[str, np.ndarray]
    small: int

    @property
    def T(self) -> int:
        """The movement's last step (the end point's)."""
        return int(self.steps[-1])

    @property
    def via(self) -> np.ndarray:
        """The intermediate targets' steps."""
        return self.steps[:-1]


def layouts(config: Config) -> dict[str, Layout]:
    """Both readings of the timing (:data:`READINGS`), the default first."""
    g = np.asarray(config.targets, dtype=float)
    via = np.array(vp.passage_steps("passage_ms", config.passage_ms, count=len(g) - 2,
                                    duration_ms=config.duration_ms))
    T = vp.step_of("duration_ms", config.duration_ms)
    out = {}
    for reading, goals, steps in (("end_after", g[1:], np.r_[via, T]),
                                  ("end_at_last", g[1:-1], via)):
        small = np.ones(len(steps))
        small[config.small_target] = config.small_scale
        out[reading] = Layout(reading, g[0], goals, steps,
                              {"small": small, "normal": np.ones(len(steps))},
                              config.small_target)
    return out


# --------------------------------------------------------------------------- design and runs
def _design(layout: Layout, config: Config) -> dict[str, tuple]:
    """``{run: (task problem, optimal solution, tracker)}`` for one reading."""
    out = {}
    for run_name in RUNS:
        tp = vp.build(layout.goals, layout.steps, horizon=layout.T, start=layout.start,
                      scales=layout.scales[run_name])
        sol = solve(tp.problem)
        fit = competitors.fit_tracking(tp, sol.x_mean, n_points=config.tracking_points,
                                       iterations=config.tracking_iterations,
                                       stop=tp.task.stop)
        competitors.check_same_layout(tp, fit.task_problem)
        out[run_name] = (tp, sol, fit)
    return out


def _prefix(reading: str) -> str:
    """Data keys of the default reading have no prefix (as before the second reading)."""
    return "" if reading == READINGS[0] else f"{reading}__"


def _run_reading(layout: Layout, design: dict, config: Config, ctx: Context):
    """Run both runs' optimal controllers and trackers; ``(variances, data)``.

    ``variances[engine][controller][run] = (position variance (T,), velocity variance (T,))``
    with controller ``"optimal"`` or ``"tracking"``.
    """
    pre = _prefix(layout.reading)
    data: dict[str, np.ndarray] = {}
    if pre:
        data.update({f"{pre}targets": layout.goals, f"{pre}steps": layout.steps,
                     f"{pre}scales_small": layout.scales["small"]})
    out = {e: {"optimal": {}, "tracking": {}} for e in ctx.engines}
    for run_name in RUNS:
        tp, sol, fit = design[run_name]
        for who, gains, tag in (("optimal", sol, ""), ("tracking", fit.solution, "__tracking")):
            runs = vp.run_positions(tp, gains, n_trials=config.n_trials, seed=ctx.seed,
                                    engine=ctx.engine, label=f"{run_name}{tag}")
            for e, r in runs.items():
                velocity = vp.positional_variance(r.velocities)  # trace, (m/s)^2
                out[e][who][run_name] = (r.variance, velocity)
                data[f"{pre}{e}__{run_name}{tag}__variance"] = r.variance
                if who == "optimal":
                    data[f"{pre}{e}__{run_name}__mean_path"] = r.mean_path
    return out, data


# --------------------------------------------------------------------------- metrics
def _metrics(small: np.ndarray, normal: np.ndarray, layout: Layout) -> dict:
    """The variance at the intermediate targets of both runs, and their ratio."""
    j = layout.small
    return {
        "variance_at_targets_m2": small.tolist(),
        "variance_at_targets_normal_run_m2": normal.tolist(),
        "variance_ratio_small_target": float(small[j] / normal[j]),
        "variance_ratio_per_target": (small / normal).tolist(),
        "passage_times_ms": [10 * int(t) for t in layout.via],
        "small_target": j,
    }


def _after_small(runs: dict, layout: Layout) -> dict:
    """The variance between the small target and the next one, in both runs."""
    t0, t1 = int(layout.via[layout.small]), int(layout.steps[layout.small + 1])
    window = slice(t0, t1 - 1)  # steps t0 + 1 .. t1 - 1 (0-based t0 .. t1 - 2)
    (pos_s, vel_s), (pos_n, vel_n) = runs["small"], runs["normal"]
    peak_s, peak_n = float(pos_s[window].max()), float(pos_n[window].max())
    out = {
        "after_small_peak_variance_m2": peak_s,
        "after_small_peak_variance_normal_run_m2": peak_n,
        "after_small_peak_ratio": peak_s / peak_n,
        "after_small_peak_ms": 10 * (t0 + 1 + int(np.argmax(pos_s[window]))),
        "after_small_rise": peak_s / float(pos_s[t0 - 1]),
        "after_small_rise_normal_run": peak_n / float(pos_n[t0 - 1]),
        "velocity_variance_ratio_small_target": float(vel_s[t0 - 1] / vel_n[t0 - 1]),
    }
    common.finite_or_raise("sim4 metrics", out.values())
    return out


def _controller_metrics(runs: dict, layout: Layout) -> dict:
    """The statistics of one controller (both runs) in one reading and engine."""
    via = layout.via - 1
    return {**_metrics(runs["small"][0][via], runs["normal"][0][via], layout),
            **_after_small(runs, layout)}


def _reading_metrics(variances: dict, layout: Layout, design: dict) -> dict:
    """``{engine: metrics}`` of one reading: the optimal controllers', the trackers' inside."""
    gaps = {r: competitors.tracking_gap(design[r][2], design[r][1].x_mean) for r in RUNS}
    out = {}
    for e, by in variances.items():
        m = _controller_metrics(by["optimal"], layout)
        m["reading"] = layout.reading
        m["movement_end_ms"] = 10 * layout.T
        m["tracking"] = {**_controller_metrics(by["tracking"], layout),
                         "mean_path_gap_m": gaps}
        out[e] = m
    return out


# --------------------------------------------------------------------------- science
def science(config: Config, ctx: Context) -> Outcome:
    """Sim 4 (module docstring): both runs' controllers and trackers, in both timings."""
    lays = layouts(config)
    default, other = (lays[r] for r in READINGS)
    data: dict[str, np.ndarray] = {
        "targets": default.goals,
        "start": default.start,
        "steps": default.steps,
        "scales_small": default.scales["small"],
        "target_diameter_m": np.array(config.target_diameter_m),
    }
    metrics: dict[str, dict] = {}
    costs = {}
    for layout in (default, other):
        design = _design(layout, config)
        variances, arrays = _run_reading(layout, design, config, ctx)
        data.update(arrays)
        by_engine = _reading_metrics(variances, layout, design)
        if layout is default:
            metrics = by_engine
            costs = {r: float(design[r][1].cost) for r in RUNS}
        else:
            for e, m in by_engine.items():
                metrics[e][layout.reading] = m
    e0 = ctx.engines[0]
    m0, o0 = metrics[e0], metrics[e0][other.reading]
    j = config.small_target
    notes = (
        f"Readings: T = {default.T} (end at {config.duration_ms} ms, stop there; reading R16, "
        f"default), layout {np.asarray(config.targets).tolist()} m (reading R13), passage times "
        f"{list(config.passage_ms)} ms (notes), small target = intermediate target {j} (at "
        f"{config.passage_ms[j]} ms), error rows x {config.small_scale:g} (reading R10), "
        f"P = {len(default.steps)}. Variance ratio at the small target ({e0}): "
        f"{m0['variance_ratio_small_target']:.3f} (trackers of each run's mean path: "
        f"{m0['tracking']['variance_ratio_small_target']:.3f}); per target "
        f"{np.round(m0['variance_ratio_per_target'], 3).tolist()}. After the small target the "
        f"variance peaks at {m0['after_small_peak_ratio']:.2f} x the normal run's (trackers "
        f"{m0['tracking']['after_small_peak_ratio']:.2f}). Other reading (end at "
        f"{10 * other.T} ms at the last intermediate target, P = {len(other.steps)}): ratio at "
        f"the small target {o0['variance_ratio_small_target']:.3f} (trackers "
        f"{o0['tracking']['variance_ratio_small_target']:.3f}), peak after it "
        f"{o0['after_small_peak_ratio']:.2f} (trackers "
        f"{o0['tracking']['after_small_peak_ratio']:.2f})."
    )
    return Outcome(expected_cost=costs, metrics=metrics, data=data, notes=notes)


# --------------------------------------------------------------------------- claims
#: The claims: id, metric, direction (-1: below 1 - MARGIN, +1: above 1 + MARGIN), text.
_PREDICTIONS = (
    ("small_target_less_variance", "variance_ratio_small_target", -1,
     "Positional variance at the smaller target is lower than at the same target of normal "
     "size by more than {margin:.0%} (ratio < {bound:g}) in every engine"),
    ("variance_rises_after_small_target", "after_small_peak_ratio", +1,
     "Between the smaller target and the next one the positional variance rises higher than "
     "in the run with all targets of normal size, by more than {margin:.0%} (peak ratio > "
     "{bound:g}) in every engine"),
)


def _passes(value: float, direction: int) -> bool:
    return value < 1 - MARGIN if direction < 0 else value > 1 + MARGIN


def _prediction(claim_id: str, key: str, direction: int, text: str, by_engine: dict,
                reading: str) -> Claim:
    """One prediction in one reading, optimal and trackers side by side."""
    bound = 1 - MARGIN if direction < 0 else 1 + MARGIN
    suffix = "" if reading == READINGS[0] else f"_{reading}"
    ends = {m["movement_end_ms"] for m in by_engine.values() if "movement_end_ms" in m}
    words = text.format(margin=MARGIN, bound=bound) + (
        f"; timing reading {reading}" + (f", the movement ending at {ends.pop()} ms"
                                         if len(ends) == 1 else ""))
    if not by_engine or not all(key in m for m in by_engine.values()):
        return Claim(id=claim_id + suffix, text=words, holds=None, kind="prediction",
                     competitor=COMPETITOR, values={"bound": bound},
                     reason=f"the saved metrics have no {key!r} for the {reading} reading "
                     "(a result from before it was computed)")
    values = {e: {key: m[key]} for e, m in by_engine.items()}
    holds = all(_passes(v[key], direction) for v in values.values())
    if all(key in m.get("tracking", {}) for m in by_engine.values()):
        rival = {e: {key: m["tracking"][key]} for e, m in by_engine.items()}
        rival_holds = all(_passes(v[key], direction) for v in rival.values())
    else:
        rival, rival_holds = {}, None
    return Claim(id=claim_id + suffix, text=words, holds=holds, values={"bound": bound, **values},
                 kind="prediction", competitor=COMPETITOR, competitor_values=rival,
                 competitor_holds=rival_holds)


def claims(metrics: dict, *, config: dict, expected_cost: dict) -> list[Claim]:
    """The predictions in both readings, from the saved metrics (plain data)."""
    engines = {e: m for e, m in metrics.items() if e in ("linear", "mujoco")}
    out = []
    for reading in READINGS:
        by_engine = (engines if reading == READINGS[0]
                     else {e: m[reading] for e, m in engines.items() if reading in m})
        out += [_prediction(*spec, by_engine, reading) for spec in _PREDICTIONS]
    return out


def scene(config, *, seed, n_trials: int) -> Scene:
    """The run with the small target (its error rows scaled), default timing, targets to size."""
    n_trials = check_trials(n_trials)
    lay = layouts(config)[READINGS[0]]
    scales = lay.scales["small"]
    tp = vp.build(lay.goals, lay.steps, horizon=lay.T, start=lay.start, scales=scales)
    qpos = mujoco_qpos(tp, n_trials=n_trials, seed=seed)
    radii = [0.5 * config.target_diameter_m / sc for sc in scales]
    labels = [f"{10 * s} ms" + (" (small)" if j == config.small_target else "")
              for j, s in enumerate(lay.steps)]
    markers = via_markers(lay.start, lay.goals, radii, labels)
    return Scene(plant=tp.plant, qpos=qpos, markers=markers,
                 title=f"Sim 4: via points, a small target, {n_trials} trials")


SPEC = SimSpec(
    name="sim4",
    weight=4,
    title="Via points with one small target",
    description=(
        "Via points with one target half the size: variance at and after it, vs trackers, "
        "two timings (Sim 4)"
    ),
    config=Config,
    science=science,
    claims=claims,
    plot=plot,
    scene=scene,
)
run = SPEC.run
