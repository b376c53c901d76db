r"""Experiment 2: sequences of 6 targets (condition A) against tracing smooth curves (B).

Notes, section 5.  The experiment: subjects moved through sequences of 6
targets (A) or traced smooth curves (B), over 6 target layouts and 8 curves;
the positional variance along the path gave, per block, a modulation index

.. math:: \mathrm{MI} = \frac{\max_s v(s) - \min_s v(s)}{\operatorname{mean}_s v(s)},
          \qquad 0.2 \le s \le 0.8,

(the middle 60% of the path, :func:`ofc_mj.sims.via_points.modulation_index`),
larger with targets (2.10 +- 0.11) than with curves (1.43 +- 0.08, p < 0.01).
The notes do not model Experiment 2; this simulation is the theory's prediction
for it, with our stimuli (reading R19: the layouts and curves are not given).

Model.  The 2D point mass of Sims 1-6 (:data:`ofc_mj.sims.common.POINT_MASS`)
and the via-point task of :mod:`ofc_mj.sims.via_points`, start at rest at the
origin, movement time ``duration_ms`` (1500 ms: Experiment 1's duration for a
path of about the same length), every stimulus a path of ``path_length_m``
(0.36 m) in the plane.

* Condition A, per layout: the start and 5 targets (4 via points and the end
  point, ``P = 5``; "6 targets" counts the start as Sim 3's "5 targets" does),
  the layout given by the headings of its 5 equal segments
  (:data:`LAYOUTS`).  The intermediate passage times minimise the expected
  cost, as in Sim 3 (a compass search from times proportional to the distance
  along the layout, ``Config.search``; quick size: those times unsearched).
* Condition B, per curve: tracing is read as passing through
  ``n_curve_points`` (21, the start included, ``P = 20``) points equally spaced
  in arc length along the curve (:data:`CURVES`), at the times of a
  minimum-jerk time course of the arc length, ``s(t)/S = 10 u^3 - 15 u^4 + 6 u^5``
  with ``u = t / T`` (reading R19: the notes give no timing for tracing).

The competitor (:func:`ofc_mj.sims.via_points.fit_path_tracker`): for every
stimulus, section 4's optimal trajectory-tracking controller of the optimal
controller's own mean path (20 targets equally spaced in time, the same body,
noise, delay, effort and start, targets adjusted to the nearest point of its
mean path).  It goes where the optimal controller goes and corrects every
deviation; the desired-trajectory hypothesis predicts the variance from the
path and its speed alone.  Both run with the same noise draws (one seed for
every controller) in the linear model and in MuJoCo.

The prediction ``targets_modulate_more_than_curves``: the mean MI over the
layouts exceeds the mean over the curves, by more than 2.33 standard errors of
the difference (the SE from the spread over the stimuli,
``sqrt(sd_A^2 / n_A + sd_B^2 / n_B)``, one-sided 1%: the notes' p < 0.01), in
every engine; untested with fewer than two layouts or curves (no spread).  The
trackers' means are tested the same way.  Every stimulus (its design, its
tracker, both runs) is one executor piece.  Figures:
:mod:`ofc_mj.sims.exp2_targets_curves_plot`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ofc_mj import solve, validation
from ofc_mj.executors import Piece
from ofc_mj.scene import Scene, check_trials, mujoco_qpos, via_markers
from ofc_mj.sims import competitors
from ofc_mj.sims import via_points as vp
from ofc_mj.sims.base import Claim
from ofc_mj.sims.exp2_targets_curves_plot import plot
from ofc_mj.sims.framework import Context, Outcome, PaperRow, SimSpec

__all__ = [
    "CONDITIONS",
    "CURVES",
    "LAYOUTS",
    "PAPER_MODULATION",
    "SPEC",
    "Z_THRESHOLD",
    "Config",
    "claims",
    "curve_stimulus",
    "layout_points",
    "minimum_jerk_steps",
    "plot",
    "run",
    "science",
    "stimulus",
]

#: Section 5: modulation index with targets and with curves (mean +- SE over blocks).
PAPER_MODULATION = {"targets": (2.10, 0.11), "curves": (1.43, 0.08)}
#: One-sided 1% (the notes' p < 0.01): the difference in standard errors it must exceed.
Z_THRESHOLD = 2.33
#: The two conditions, as the metrics name them.
CONDITIONS = ("targets", "curves")
#: Condition A's layouts (reading R19): headings (deg) of 5 equal segments from the start.
LAYOUTS: tuple[tuple[float, ...], ...] = (
    (40.0, -40.0, 40.0, -40.0, 40.0),  # zig-zag, 80 deg turns
    (0.0, 50.0, 100.0, 50.0, 0.0),  # a bump
    (0.0, 90.0, 0.0, -90.0, 0.0),  # a square wave
    (60.0, -60.0, 60.0, -60.0, 60.0),  # zig-zag, 120 deg turns
    (0.0, 45.0, 90.0, 135.0, 180.0),  # a U-turn
    (20.0, -70.0, 10.0, 80.0, -30.0),  # irregular
)


def _sine(periods: float, amplitude: float):
    return lambda u: np.c_[u, amplitude * np.sin(2 * np.pi * periods * u)]


def _arc(degrees: float):
    a = np.deg2rad(degrees)
    return lambda u: np.c_[np.sin(a * u), 1.0 - np.cos(a * u)]


#: Condition B's curves (reading R19): ``u in [0, 1] -> (x, y)``, rescaled to the path length.
CURVES = {
    "sine1": _sine(1.0, 0.12),
    "sine2": _sine(2.0, 0.08),
    "sine1.5": _sine(1.5, 0.12),
    "arc90": _arc(90.0),
    "arc180": _arc(180.0),
    "s_curve": lambda u: np.c_[u, 0.25 * np.tanh(6.0 * (u - 0.5))],
    "arch": lambda u: np.c_[u, 0.6 * u * (1.0 - u)],
    "spiral": lambda u: np.c_[(0.5 + 0.5 * u) * np.cos(1.5 * np.pi * u),
                              (0.5 + 0.5 * u) * np.sin(1.5 * np.pi * u)],
}
#: Samples of a curve before its arc-length resampling.
_CURVE_SAMPLES = 2001


@dataclasses.dataclass(frozen=True)
class Config:
    """Experiment 2's parameters (readings in the module docstring).

    Attributes:
      n_trials: Monte Carlo trials per controller and engine.
      layouts: condition A's layouts, headings (deg) of equal segments (reading R19).
      curves: condition B's curves, names in :data:`CURVES` (reading R19).
      path_length_m: the length of every stimulus's path.
      duration_ms: the movement time of every stimulus.
      n_curve_points: points along a curve, the start included.
      search: search condition A's passage times (else: times proportional to the
        distance along the layout, the search's start).
      step_sizes, polish, search_tol: the search's (:func:`via_points.search_passage_times`;
        no polish by default: with 4 passage times it costs 80 solves per round).
      n_tracking_points: points of a tracker on its mean path, the start included.
      tracking_iterations: the trackers' target adjustments.
      profile_points: grid of the variance profile along the path.
    """

    n_trials: int = 1000
    layouts: tuple[tuple[float, ...], ...] = LAYOUTS
    curves: tuple[str, ...] = tuple(CURVES)
    path_length_m: float = 0.36
    duration_ms: int = 1500
    n_curve_points: int = 21
    search: bool = True
    step_sizes: tuple[int, ...] = (8, 4, 2, 1)
    polish: bool = False
    search_tol: float = 1e-4
    n_tracking_points: int = 21
    tracking_iterations: int = 3
    profile_points: int = 201

    def __post_init__(self):
        validation.integer("n_trials", self.n_trials, low=2)
        layouts = []
        for i, lay in enumerate(self.layouts):
            h = validation.array(f"layouts[{i}]", lay, ndim=1)
            if h.size < 2:
                raise ValueError(f"layouts[{i}] must have at least 2 segments, got {h.size}")
            layouts.append(tuple(float(v) for v in h))
        if not layouts:
            raise ValueError("layouts must hold at least one layout, got none")
        object.__setattr__(self, "layouts", tuple(layouts))
        curves = tuple(validation.choice(f"curves[{i}]", c, tuple(CURVES))
                       for i, c in enumerate(self.curves))
        if not curves or len(set(curves)) != len(curves):
            raise ValueError(f"curves must be distinct names, at least one, got {list(curves)}")
        object.__setattr__(self, "curves", curves)
        validation.real("path_length_m", self.path_length_m, low=0, low_open=True)
        vp.step_of("duration_ms", self.duration_ms)
        validation.integer("n_curve_points", self.n_curve_points, low=3)
        validation.instance("search", self.search, bool)
        validation.array("step_sizes", self.step_sizes, ndim=1)
        sizes = tuple(validation.integer(f"step_sizes[{i}]", h, low=1)
                      for i, h in enumerate(self.step_sizes))
        if not sizes:
            raise ValueError("step_sizes must hold at least one step size, got none")
        object.__setattr__(self, "step_sizes", sizes)
        validation.instance("polish", self.polish, bool)
        validation.real("search_tol", self.search_tol, low=0, low_open=True)
        validation.integer("n_tracking_points", self.n_tracking_points, low=3)
        validation.integer("tracking_iterations", self.tracking_iterations, low=0)
        validation.integer("profile_points", self.profile_points, low=11)

    @classmethod
    def quick(cls) -> Config:
        """One layout and one curve, 100 trials, no search, one adjustment."""
        return cls(n_trials=100, layouts=LAYOUTS[:1], curves=tuple(CURVES)[:1], search=False,
                   tracking_iterations=1)


# --------------------------------------------------------------------------- stimuli
def layout_points(headings, path_length_m: float) -> np.ndarray:
    """Start (the origin) and targets of a layout: (K + 1, 2) m for K headings (deg)."""
    h = np.deg2rad(np.asarray(headings, dtype=float))
    seg = path_length_m / h.size * np.c_[np.cos(h), np.sin(h)]
    return np.vstack([np.zeros((1, 2)), np.cumsum(seg, axis=0)])


def minimum_jerk_steps(fractions, horizon: int) -> np.ndarray:
    """Steps at which a minimum-jerk time course covers ``fractions`` (0, 1] of the path.

    ``s(u) = 10 u^3 - 15 u^4 + 6 u^5`` inverted by bisection; step ``1 + (T - 1) u``
    rounded, the last at ``T``; strictly increasing (ValueError otherwise).
    """
    f = np.asarray(fractions, dtype=float)
    lo, hi = np.zeros_like(f), np.ones_like(f)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        below = 10 * mid**3 - 15 * mid**4 + 6 * mid**5 < f
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    steps = np.rint(1 + (horizon - 1) * 0.5 * (lo + hi)).astype(int)
    steps[-1] = horizon
    if np.any(np.diff(steps) <= 0) or steps[0] <= 1:
        raise ValueError(f"{f.size} points do not get distinct passage steps in {horizon} steps")
    return steps


def curve_stimulus(name: str, path_length_m: float, n_points: int, horizon: int):
    """``(curve (201, 2), targets (P, 2), steps (P,))`` of curve ``name`` (condition B)."""
    u = np.linspace(0.0, 1.0, _CURVE_SAMPLES)
    p = CURVES[name](u)
    p = (p - p[0]) * (path_length_m / vp.arc_length(p)[-1])
    pts, _ = vp.equal_arc_points(p, n_points)
    fractions = np.arange(1, n_points) / (n_points - 1)
    shown = vp.equal_arc_points(p, 201)[0]
    return shown, pts[1:], minimum_jerk_steps(fractions, horizon)


def _passage(config: Config, goals: np.ndarray, start: np.ndarray, T: int) -> np.ndarray:
    """Condition A's passage steps: proportional to the distance, then searched."""
    seg = np.linalg.norm(np.diff(np.vstack([start, goals]), axis=0), axis=1)
    frac = np.cumsum(seg) / seg.sum()
    initial = tuple(int(round(1 + (T - 1) * x)) for x in frac[:-1])
    if config.search:

        def cost(steps: tuple[int, ...]) -> float:
            tp = vp.build(goals, list(steps) + [T], horizon=T, start=start)
            return solve(tp.problem, tol=config.search_tol).cost

        initial = vp.search_passage_times(cost, initial, lower=1, upper=T,
                                          step_sizes=config.step_sizes,
                                          polish=config.polish).steps
    return np.array(initial + (T,))


def stimulus(config: Config, condition: str, index: int, *, seed: int, engine: str) -> dict:
    """One stimulus (an executor piece): its task, controller, tracker, both runs, reduced.

    Returns ``shown`` (the stimulus as drawn: a layout's points or the curve),
    ``targets`` (P, 2), ``steps`` (P,), ``mismatch`` (the tracker's, m), ``gap``
    (the largest time-matched distance of the two solver mean paths, m) and
    ``runs``: ``{"optimal" | "tracking": {engine: via_points.run_profiles entry}}``.
    """
    T = vp.step_of("duration_ms", config.duration_ms)
    start = np.zeros(2)
    if condition == "targets":
        shown = layout_points(config.layouts[index], config.path_length_m)
        goals = shown[1:]
        steps = _passage(config, goals, start, T)
    else:
        shown, goals, steps = curve_stimulus(config.curves[index], config.path_length_m,
                                             config.n_curve_points, T)
    tp = vp.build(goals, steps, horizon=T, start=start)
    sol = solve(tp.problem)
    fit = vp.fit_path_tracker(tp, sol, n_points=config.n_tracking_points - 1,
                              iterations=config.tracking_iterations)
    grid = np.linspace(0.0, 1.0, config.profile_points)
    runs = {
        name: vp.run_profiles(p, s, n_trials=config.n_trials, seed=seed, engine=engine,
                              label=f"{condition} {index + 1}, {name}", grid=grid)
        for name, (p, s) in (("optimal", (tp, sol)), ("tracking", (fit.task_problem,
                                                                   fit.solution)))
    }
    return {"shown": shown, "targets": goals, "steps": steps, "mismatch": fit.mismatch,
            "gap": competitors.tracking_gap(fit, sol.x_mean), "runs": runs,
            "cost": float(sol.cost)}


# --------------------------------------------------------------------------- science
def _mean_se(values: list[float]) -> tuple[float, float | None]:
    v = np.asarray(values, dtype=float)
    return float(v.mean()), (float(v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else None)


def _condition_metrics(results: list[dict], e: str, names: list[str]) -> dict:
    out: dict = {"stimuli": names, "steps": [r["steps"].tolist() for r in results],
                 "tracking_mismatch_m": [float(r["mismatch"][-1]) for r in results],
                 "tracking_gap_m": [float(r["gap"]) for r in results]}
    for key, who in (("modulation_index", "optimal"), ("tracking_modulation_index",
                                                       "tracking")):
        mi = [float(r["runs"][who][e]["modulation_index"]) for r in results]
        out[key] = mi
        out[f"{key}_mean"], out[f"{key}_se"] = _mean_se(mi)
    return out


def _difference(m: dict) -> dict:
    out = {}
    for who, key in (("optimal", "modulation_index"), ("tracking", "tracking_modulation_index")):
        a, b = m["targets"], m["curves"]
        d = a[f"{key}_mean"] - b[f"{key}_mean"]
        ses = (a[f"{key}_se"], b[f"{key}_se"])
        se = None if None in ses else math.hypot(*ses)
        out[who] = d
        out[f"{who}_se"] = se
        out[f"{who}_z"] = None if se is None or se == 0 else d / se
    return out


def science(config: Config, ctx: Context) -> Outcome:
    """Experiment 2 (module docstring): every stimulus a piece; MI per stimulus, averaged."""
    labels = {"targets": [f"layout {i + 1}" for i in range(len(config.layouts))],
              "curves": list(config.curves)}
    pieces = [Piece(f"{cond} {i + 1}", stimulus, (config, cond, i),
                    {"seed": ctx.seed, "engine": ctx.engine})
              for cond in CONDITIONS for i in range(len(labels[cond]))]
    done = list(ctx.run_pieces(pieces).values())
    results = {"targets": done[: len(config.layouts)], "curves": done[len(config.layouts):]}
    data: dict[str, np.ndarray] = {"grid_s": np.linspace(0.0, 1.0, config.profile_points)}
    metrics: dict[str, dict] = {}
    for e in ctx.engines:
        m = {c: _condition_metrics(results[c], e, labels[c]) for c in CONDITIONS}
        m["difference"] = _difference(m)
        metrics[e] = m
    for c in CONDITIONS:
        for i, r in enumerate(results[c]):
            key = f"{c}{i + 1}"
            data[f"{key}__shown"], data[f"{key}__targets"] = r["shown"], r["targets"]
            data[f"{key}__steps"] = r["steps"]
            for e in ctx.engines:
                for who, tag in (("optimal", ""), ("tracking", "_track")):
                    run = r["runs"][who][e]
                    data[f"{e}__{key}{tag}__profile"] = run["profile"]
                    data[f"{e}__{key}{tag}__mean_path"] = run["mean_path"]
    expected_cost = {f"{c}{i + 1}": r["cost"] for c in CONDITIONS
                     for i, r in enumerate(results[c])}
    return Outcome(expected_cost=expected_cost, metrics=metrics, data=data,
                   notes=_notes(config, metrics[ctx.engines[0]], ctx.engines[0]))


def _fmt(mean: float, se: float | None) -> str:
    return f"{mean:.2f}" + ("" if se is None else f" +- {se:.2f}")


def _notes(config: Config, m: dict, e0: str) -> str:
    t, c = m["targets"], m["curves"]
    opt = {k: _fmt(v["modulation_index_mean"], v["modulation_index_se"]) for k, v in m.items()
           if k in CONDITIONS}
    trk = {k: _fmt(v["tracking_modulation_index_mean"], v["tracking_modulation_index_se"])
           for k, v in m.items() if k in CONDITIONS}
    return (
        f"Readings (R19): {len(config.layouts)} layouts of a start and "
        f"{len(config.layouts[0])} targets, {len(config.curves)} curves traced through "
        f"{config.n_curve_points} points at minimum-jerk times, every path "
        f"{100 * config.path_length_m:.0f} cm in {config.duration_ms} ms; passage times "
        f"{'searched' if config.search else 'proportional to the distance (not searched)'}. "
        f"Modulation index ({e0}, mean +- SE over {len(t['stimuli'])} layouts and "
        f"{len(c['stimuli'])} curves): targets {opt['targets']}, curves {opt['curves']}; "
        f"trackers of the same mean paths: targets {trk['targets']}, curves {trk['curves']}. "
        f"Experiment (section 5): targets 2.10 +- 0.11, curves 1.43 +- 0.08."
    )


# --------------------------------------------------------------------------- claims
def _z_holds(z: float | None) -> bool:
    return z is not None and z > Z_THRESHOLD


def claims(metrics: dict, *, config: dict, expected_cost: dict) -> list[Claim]:
    """The prediction (module docstring), from the saved metrics (plain data)."""
    engines = {e: m for e, m in metrics.items() if e in ("linear", "mujoco")}
    testable = len(config["layouts"]) >= 2 and len(config["curves"]) >= 2
    values, rival = {}, {}
    for e, m in engines.items():
        d = m["difference"]
        for who, out, key in (("optimal", values, "modulation_index"),
                              ("tracking", rival, "tracking_modulation_index")):
            out[e] = {"targets_mean": m["targets"][f"{key}_mean"],
                      "curves_mean": m["curves"][f"{key}_mean"],
                      "difference": d[who], "se": d[f"{who}_se"], "z": d[f"{who}_z"],
                      "holds": _z_holds(d[f"{who}_z"])}
    return [
        Claim(
            id="targets_modulate_more_than_curves",
            text="Moving through sequences of targets modulates the positional variance along "
            "the path more than tracing smooth curves: the mean modulation index over the "
            "layouts exceeds the mean over the curves by more than "
            f"{Z_THRESHOLD} standard errors (one-sided 1%, as the notes' p < 0.01; "
            "experiment: 2.10 +- 0.11 vs 1.43 +- 0.08); the trackers of the same mean paths "
            "are tested the same way.",
            holds=all(v["holds"] for v in values.values()) if testable else None,
            reason="" if testable else "needs at least two layouts and two curves (a "
            "standard error over the stimuli)",
            values={"threshold_z": Z_THRESHOLD, "paper": PAPER_MODULATION} | values,
            kind="prediction",
            competitor="tracking",
            competitor_values=rival,
            competitor_holds=all(v["holds"] for v in rival.values()) if testable else None,
        )
    ]


# --------------------------------------------------------------------------- the spec
def _pm(mean_se: tuple[float, float]) -> str:
    return f"{mean_se[0]:.2f} \u00b1 {mean_se[1]:.2f}"


PAPER = (
    PaperRow("modulation index, sequences of 6 targets (ours: mean over the layouts)",
             _pm(PAPER_MODULATION["targets"]), r"(^|\.)targets\.modulation_index_mean$",
             "notes, section 5 (Experiment 2)"),
    PaperRow("modulation index, tracing smooth curves (ours: mean over the curves)",
             _pm(PAPER_MODULATION["curves"]), r"(^|\.)curves\.modulation_index_mean$",
             "notes, section 5 (Experiment 2)"),
)

def scene(config, *, seed, n_trials: int) -> Scene:
    """Condition A's first layout, at times proportional to the distance (no search)."""
    n_trials = check_trials(n_trials)
    T = vp.step_of("duration_ms", config.duration_ms)
    shown = layout_points(config.layouts[0], config.path_length_m)
    steps = _passage(dataclasses.replace(config, search=False), shown[1:], shown[0], T)
    tp = vp.build(shown[1:], steps, horizon=T, start=shown[0])
    markers = via_markers(shown[0], shown[1:], [0.008] * (len(shown) - 1),
                          [f"{10 * s} ms" for s in steps])
    return Scene(plant=tp.plant, qpos=mujoco_qpos(tp, n_trials=n_trials, seed=seed),
                 markers=markers,
                 title=f"Experiment 2: layout 1 (6 targets), {n_trials} trials")


SPEC = SimSpec(
    name="exp2",
    weight=2,
    title="Experiment 2: sequences of targets versus smooth curves",
    description=(
        "Experiment 2: 6-target sequences vs traced smooth curves over several layouts and "
        "curves; modulation index per stimulus against trackers of the same paths (section 5)"
    ),
    config=Config,
    science=science,
    claims=claims,
    plot=plot,
    scene=scene,
    paper=PAPER,
)
run = SPEC.run
