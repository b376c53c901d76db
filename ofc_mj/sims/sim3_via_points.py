r"""Sim 3: via points, 5 targets (A) versus 21 targets on the same path (B), and a sweep.

Notes, section 3 (Sim 3), section 4 (trajectory-tracking controllers) and
section 5 (modulation index).  The 2D point mass of section 2 with the Sims 1-6
setting (:data:`ofc_mj.sims.common.POINT_MASS`: second-order force filters,
4 steps of extra delay, ``sigma_u = sigma_s = 0.4``, ``r = 0.002``), task
error and stopping as in :mod:`ofc_mj.sims.via_points`; the controllers are
built by :mod:`ofc_mj.sims.sim3_design` and the claims by
:mod:`ofc_mj.sims.sim3_claims`.

Condition A.  Five targets: the start (the exact initial state, at rest) and
four positional targets, three intermediate ones at ``t_1 < t_2 < t_3`` and the
end point at ``T`` (so ``P = 4``, ``w = 1/6``).  ``T = 1520 ms / 10 ms = 152``
(reading R5).  The intermediate passage times minimise the expected total cost
(:attr:`ofc_mj.Solution.cost`): a compass search on integer steps from equally
spaced times, each candidate a full solve, each round's candidates executor
pieces (:func:`~ofc_mj.sims.sim3_design.find_passage_times`).  The notes'
optimum is (460, 750, 1050) ms, the experiment's (400, 720, 1040) ms.

Condition B.  21 targets on "the same path", read as: the path is the mean
path of condition A (the solver's noise-free mean, ``Solution.x_mean``), the 21
targets equally spaced in arc length along it, its two ends included (the first
is the start, so ``P = 20``); their passage times are the steps at which A's
mean path passes nearest to each (notes: "we modeled conditions A and B with
identical timing").

The sweep ("the number of via points was varied").  ``Config.sweep_targets``
conditions (paper: 3, 5, 7, 11, 21 targets, start included), each built as B
is: the targets equally spaced in arc length on A's mean path, A's timing.  The
21-target condition is B itself; the 5-target one is not A (its targets are at
equal arc length, not at A's corners).  Each condition and its tracker are one
executor piece (:func:`~ofc_mj.sims.sim3_design.sweep_condition`); its
modulation index is reported against the number of targets, beside its
tracker's.

Target layout (reading R13: the main text's Fig 3A is not available): a planar
zig-zag of four equal 9.2 cm segments, start (0, 0), targets (0.07, 0.06),
(0.14, 0), (0.21, 0.06), (0.28, 0) m, path about 37 cm (``Config.targets``).

Variance along the path and modulation index: the readings of
:mod:`ofc_mj.sims.via_points` (trace of the 2x2 positional covariance over
trials at each step, placed by the normalised arc length of that controller's
mean path over trials in that engine; ``(max - min) / mean`` over the middle
60% of the arc length).  Section 5's experimental indices, 2.10 +- 0.11 with
targets versus 1.43 +- 0.08 with curves, come from Experiment 2 (other
layouts; simulated by :mod:`ofc_mj.sims.exp2_targets_curves`), so they are
recorded here for comparison, not matched.

The competitor: section 4's trajectory-tracking controllers
(:func:`ofc_mj.sims.via_points.fit_path_tracker`, the shared
:func:`ofc_mj.sims.competitors.fit_tracking` with ``match="nearest"``).  For
each condition, 20 targets at steps equally spaced in time on its solver mean
path (``Config.n_tracking_points`` = 21 points, the start included), the same
body, noise, delay, effort and start, stopping at ``T`` enforced as in the task
(``Config.tracking_stop``); the targets are adjusted ``tracking_iterations``
times by the vector from each desired point to the nearest point of the
tracker's mean path.  The tracker goes where the optimal controller goes, at its
speed, and corrects every deviation from that path: it is the desired-trajectory
hypothesis in its strongest form, so what differs in the variance comes from how
the two correct, not from where they go.

Section 4's test, made non-degenerate.  In the experiment the conditions differ
in duration (A 1520 ms, B 1660 ms: the notes' Figure 2B), and section 4 fits a
tracker to each condition's own mean behaviour.  Before, both trackers were fitted
to A and B as Sim 3 models them, with identical timing, so the two trackers were
nearly the same controller and "their difference is an offset" held trivially.
Now B is also built with its own timing (``B_exp``: B's targets, B's passage
times stretched by ``duration_B_ms / duration_ms``, reading R17), a tracker is
fitted to each of the two different mean paths, and the test asks of the ratio
of the two variance profiles along the path: nearly constant (an offset: the
faster condition A has more signal-dependent noise) for the trackers, varying
(a change in modulation) for the task-optimal controllers A and B_exp.  Both
numbers are reported (``metrics[engine]["section4"]``), with the same-timing
pair's beside them (``section4.same_timing``).

The predictions (:mod:`ofc_mj.sims.sim3_claims`, thresholds argued there): A's
modulation index exceeds B's; the variance dips at A's intermediate targets
(reading R18: lower at the targets than midway between them); section 4's
ratio test; the modulation index falls along the sweep.  Each is computed for
the trackers too.

Engines: every controller is designed once and run in the linear model and in
MuJoCo with common random numbers (the same seed for every controller).  The
figures are drawn by :mod:`ofc_mj.sims.sim3_via_points_plot`.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np

from ofc_mj import tasks, validation
from ofc_mj.executors import Piece
from ofc_mj.scene import Scene, check_trials, mujoco_qpos, via_markers
from ofc_mj.sims import via_points as vp
from ofc_mj.sims.framework import Context, Outcome, PaperRow, SimSpec
from ofc_mj.sims.sim3_claims import claims
from ofc_mj.sims.sim3_design import (
    TRACKED,
    Design,
    design,
    find_passage_times,
    fit_tracker,
    passage_cost,
    sweep_condition,
)
from ofc_mj.sims.sim3_via_points_plot import plot

__all__ = [
    "CONTROLLERS",
    "DEFAULT_TARGETS",
    "PAPER",
    "PAPER_EXPERIMENT_MS",
    "PAPER_MODEL_MS",
    "PAPER_MODULATION",
    "SPEC",
    "Config",
    "claims",
    "find_passage_times",
    "fit_tracker",
    "passage_cost",
    "plot",
    "run",
    "science",
]

#: Reading of the Fig 3A layout (reading R13): start + 3 intermediate targets + end, metres.
DEFAULT_TARGETS = ((0.0, 0.0), (0.07, 0.06), (0.14, 0.0), (0.21, 0.06), (0.28, 0.0))
#: The notes' passage times (ms): the model's optimum and the experiment's.
PAPER_MODEL_MS = (460, 750, 1050)
PAPER_EXPERIMENT_MS = (400, 720, 1040)
#: Section 5 (Experiment 2): modulation index with targets and with curves (mean +- SE).
PAPER_MODULATION = {"targets": (2.10, 0.11), "curves": (1.43, 0.08)}
#: Controllers, in the order they are run.
CONTROLLERS = ("A", "B", "track_A", "track_B", "B_exp", "track_B_exp")
#: Points of the coarse variance profile written into the metrics.
METRIC_PROFILE_POINTS = 51


@dataclasses.dataclass(frozen=True)
class Config:
    """Sim 3 parameters (notes defaults; readings in the module docstring).

    Attributes:
      n_trials: Monte Carlo trials per controller and engine (the notes give none).
      targets: start and targets of condition A, (5, 2) in m (reading R13).
      duration_ms: movement duration (notes: 1520 ms), the step of the end point.
      n_targets_B: targets of condition B, ends included (notes: 21).
      initial_passage_ms: start of the passage-time search (None: equally spaced).
      step_sizes: compass-search move sizes in steps, decreasing.
      polish: finish the search in the full neighbourhood of the last step size.
      search_tol: solver tolerance for the search candidates.  The cost converges
        much faster than the gains (at 1e-4 it is within ~1e-9 relative of the
        converged cost, while moving one passage time by one step changes it by
        ~1e-3); the chosen passage times are re-solved at the default tolerance.
      n_tracking_points: points extracted from a mean path, ends included (notes: 21).
      tracking_iterations: target adjustments of the trackers (notes: "a couple").
      tracking_stop: enforce stopping at T in the tracking tasks.
      profile_points: grid of the variance profile along the path.
      encoding: target encoding of the via-point tasks ("constant" or "state").
      duration_B_ms: condition B's duration in the experiment (notes, Figure 2B:
        1660 ms), the section-4 test's ``B_exp``.
      sweep_targets: the sweep's numbers of targets, start included, increasing.
    """

    n_trials: int = 1000
    targets: tuple[tuple[float, float], ...] = DEFAULT_TARGETS
    duration_ms: int = 1520
    n_targets_B: int = 21
    initial_passage_ms: tuple[int, ...] | None = None
    step_sizes: tuple[int, ...] = (8, 4, 2, 1)
    polish: bool = True
    search_tol: float = 1e-4
    n_tracking_points: int = 21
    tracking_iterations: int = 3
    tracking_stop: bool = True
    profile_points: int = 201
    encoding: str = "constant"
    duration_B_ms: int = 1660
    sweep_targets: tuple[int, ...] = (3, 5, 7, 11, 21)

    def __post_init__(self):
        validation.integer("n_trials", self.n_trials, low=2)
        targets = vp.check_targets(self.targets)
        object.__setattr__(self, "targets", targets)
        vp.step_of("duration_ms", self.duration_ms)
        validation.integer("n_targets_B", self.n_targets_B, low=3)
        if self.initial_passage_ms is not None:
            vp.passage_steps("initial_passage_ms", self.initial_passage_ms,
                             count=len(targets) - 2, duration_ms=self.duration_ms)
        object.__setattr__(self, "step_sizes", _sizes("step_sizes", self.step_sizes, low=1))
        if not self.step_sizes:
            raise ValueError("step_sizes must hold at least one step size, got none")
        validation.instance("polish", self.polish, bool)
        validation.real("search_tol", self.search_tol, low=0, low_open=True)
        validation.integer("n_tracking_points", self.n_tracking_points, low=3)
        validation.integer("tracking_iterations", self.tracking_iterations, low=0)
        validation.instance("tracking_stop", self.tracking_stop, bool)
        validation.integer("profile_points", self.profile_points, low=11)
        validation.choice("encoding", self.encoding, tasks.ENCODINGS)
        vp.step_of("duration_B_ms", self.duration_B_ms)
        sweep = _sizes("sweep_targets", self.sweep_targets, low=3)
        if not sweep or any(b <= a for a, b in itertools.pairwise(sweep)):
            raise ValueError(
                f"sweep_targets must be increasing numbers of targets, got {list(sweep)}"
            )
        if len(sweep) > 8:
            raise ValueError(f"sweep_targets must hold at most 8 conditions, got {len(sweep)}")
        object.__setattr__(self, "sweep_targets", sweep)

    @classmethod
    def quick(cls) -> Config:
        """Small sizes: fewer trials, a coarse search (8 steps = 80 ms), one adjustment,
        a sweep of two conditions (3 targets and B's 21)."""
        return cls(n_trials=200, step_sizes=(8,), polish=False, search_tol=1e-3,
                   tracking_iterations=1, sweep_targets=(3, 21))


def _sizes(name: str, values, *, low: int) -> tuple[int, ...]:
    validation.array(name, values, ndim=1)
    return tuple(validation.integer(f"{name}[{i}]", h, low=low) for i, h in enumerate(values))


def _pos(tp: tasks.TaskProblem) -> np.ndarray:
    return np.asarray(tp.plant.position_index)


# --------------------------------------------------------------------------- metrics
def _condition_metrics(variance, mean_path, grid, coarse) -> tuple[dict, np.ndarray]:
    profile = vp.profile_along_path(variance, mean_path, grid)
    mid = (grid >= vp.MIDDLE[0]) & (grid <= vp.MIDDLE[1])
    return {
        "modulation_index": vp.modulation_index(profile, grid),
        "mean_variance_middle_m2": float(profile[mid].mean()),
        "variance_profile_s": coarse.tolist(),
        "variance_profile_m2": vp.profile_along_path(variance, mean_path, coarse).tolist(),
        "path_length_m": float(vp.arc_length(mean_path)[-1]),
    }, profile


def _controller_metrics(name: str, run: vp.Positions, d: Design, grid, coarse):
    """One controller's metrics in one engine, and its profile on ``grid``."""
    met, profile = _condition_metrics(run.variance, run.mean_path, grid, coarse)
    if name in d.steps:
        steps = d.steps[name]
        met["passage_times_ms"] = (10 * steps[:-1]).tolist()
        met["n_targets"] = int(steps.size + 1)
    else:
        fit = d.fits[name]
        met["n_targets"] = int(fit.steps.size + 1)
        met["adjustment_mismatch_m"] = fit.mismatch.tolist()
        tp, sol = d.controllers[name]
        met["path_rms_to_condition_m"] = float(np.sqrt(np.mean(np.sum(
            (sol.x_mean[:, _pos(tp)] - d.paths[TRACKED[name]]) ** 2, axis=1))))
    met["duration_ms"] = 10 * d.T[name]
    return met, profile


def _pair(profiles: dict, a: str, b: str, grid) -> dict:
    """Section 4's comparison of controllers ``a`` and ``b``: their ratio profile."""
    modulation, mean = vp.ratio_modulation(profiles[a], profiles[b], grid)
    return {"ratio_modulation": modulation, "ratio_mean": mean}


def _comparisons(m: dict, d: Design, profiles: dict, variances: dict, grid, coarse) -> None:
    """Add the search, the trackers' difference, section 4 and the dips to one engine."""
    search = d.search
    m["passage_times_ms"] = {
        "found": (10 * d.steps["A"][:-1]).tolist(),
        "paper_model": list(PAPER_MODEL_MS),
        "paper_experiment": list(PAPER_EXPERIMENT_MS),
        "search_solves": int(search.n_evaluations),
        "search_initial": [10 * t for t in search.initial],
    }
    off = (np.array(m["track_A"]["variance_profile_m2"])
           - np.array(m["track_B"]["variance_profile_m2"]))
    mid = (coarse >= vp.MIDDLE[0]) & (coarse <= vp.MIDDLE[1])
    m["tracking_difference"] = {
        "mean_offset_m2": float(off[mid].mean()),
        "offset_range_m2": float(off[mid].max() - off[mid].min()),
        "modulation_index_difference": m["track_A"]["modulation_index"]
        - m["track_B"]["modulation_index"],
    }
    m["section4"] = {
        "duration_ms": {"A": 10 * d.T["A"], "B": 10 * d.T["B_exp"]},
        "optimal": _pair(profiles, "A", "B_exp", grid),
        "tracking": _pair(profiles, "track_A", "track_B_exp", grid),
        "same_timing": {"optimal": _pair(profiles, "A", "B", grid),
                        "tracking": _pair(profiles, "track_A", "track_B", grid)},
    }
    via = d.steps["A"][:-1]
    m["variance_at_targets"] = {
        "target_steps": via.tolist(),
        "A": vp.target_dip(variances["A"], via),
        "track_A": vp.target_dip(variances["track_A"], via),
    }


def _design_data(d: Design, start: np.ndarray, goals: np.ndarray, grid) -> dict:
    data: dict[str, np.ndarray] = {
        "grid_s": grid,
        "targets_A": goals,
        "start": start,
        "steps_A": d.steps["A"],
        "targets_B": d.targets_B,
        "design__A__mean_path": d.paths["A"],
        "design__B__mean_path": d.paths["B"],
        "design__B_exp__mean_path": d.paths["B_exp"],
        "steps_B": d.steps["B"],
        "steps_B_exp": d.steps["B_exp"],
        "search_path_steps": d.search.path,
        "search_path_cost": d.search.path_cost,
        "search_evaluated_steps": d.search.evaluated,
        "search_evaluated_cost": d.search.evaluated_cost,
        "paper_model_ms": np.array(PAPER_MODEL_MS),
        "paper_experiment_ms": np.array(PAPER_EXPERIMENT_MS),
    }
    for name, fit in d.fits.items():
        data[f"{name}__targets"] = fit.targets
        data[f"{name}__extracted"] = fit.desired
    return data


def _pm(mean_se: tuple[float, float], sign: str = "+-") -> str:
    """``"2.10 +- 0.11"`` from ``(mean, standard error)``."""
    return f"{mean_se[0]:.2f} {sign} {mean_se[1]:.2f}"


# --------------------------------------------------------------------------- the sweep
def _sweep(config: Config, d: Design, start, grid, ctx: Context) -> dict:
    """``{n_targets: sweep_condition result}``; B's own controllers stand for its count."""
    pieces = [
        Piece(f"sweep {k} targets", sweep_condition, (config, k, d.paths["A"], start),
              {"seed": ctx.seed, "engine": ctx.engine, "grid": grid})
        for k in config.sweep_targets if k != config.n_targets_B
    ]
    done = iter(ctx.run_pieces(pieces).values())
    return {k: None if k == config.n_targets_B else next(done) for k in config.sweep_targets}


def _sweep_metrics(config: Config, sweep: dict, d: Design, m: dict, e: str, data: dict) -> dict:
    """One engine's sweep metrics; its profiles and paths into ``data``."""
    mi, track_mi, mean_var, mismatch = [], [], [], []
    mid = (data["grid_s"] >= vp.MIDDLE[0]) & (data["grid_s"] <= vp.MIDDLE[1])
    for k, res in sweep.items():
        if res is None:  # B itself
            runs = {c: {"profile": data[f"{e}__{n}__profile"],
                        "mean_path": data[f"{e}__{n}__mean_path"],
                        "modulation_index": m[n]["modulation_index"]}
                    for c, n in (("optimal", "B"), ("tracking", "track_B"))}
            mis = d.fits["track_B"].mismatch
        else:
            runs = {c: res["runs"][c][e] for c in ("optimal", "tracking")}
            mis = res["mismatch"]
        mi.append(float(runs["optimal"]["modulation_index"]))
        track_mi.append(float(runs["tracking"]["modulation_index"]))
        mean_var.append(float(np.mean(runs["optimal"]["profile"][mid])))
        mismatch.append(float(mis[-1]))
        for c, tag in (("optimal", ""), ("tracking", "_track")):
            data[f"{e}__sweep{k}{tag}__profile"] = runs[c]["profile"]
            data[f"{e}__sweep{k}{tag}__mean_path"] = runs[c]["mean_path"]
    ks = list(config.sweep_targets)
    rho, p = vp.falling_trend(ks, mi)
    trho, tp = vp.falling_trend(ks, track_mi)
    return {"n_targets": ks, "modulation_index": mi, "tracking_modulation_index": track_mi,
            "mean_variance_middle_m2": mean_var, "tracking_mismatch_m": mismatch,
            "spearman": rho, "p_value": p, "tracking_spearman": trho, "tracking_p_value": tp}


# --------------------------------------------------------------------------- science
def science(config: Config, ctx: Context) -> Outcome:
    """Sim 3 (module docstring): design the controllers, run them, variance profiles."""
    g = np.asarray(config.targets, dtype=float)
    start, goals = g[0], g[1:]
    d = design(config, start, goals, ctx)
    grid = np.linspace(0.0, 1.0, config.profile_points)
    coarse = np.linspace(0.0, 1.0, METRIC_PROFILE_POINTS)
    data = _design_data(d, start, goals, grid)
    metrics: dict[str, dict] = {e: {} for e in ctx.engines}
    profiles: dict[str, dict] = {e: {} for e in ctx.engines}
    variances: dict[str, dict] = {e: {} for e in ctx.engines}
    for name in CONTROLLERS:
        tp, sol = d.controllers[name]
        runs = vp.run_positions(tp, sol, n_trials=config.n_trials, seed=ctx.seed,
                                engine=ctx.engine, label=name)
        for e, run in runs.items():
            metrics[e][name], profile = _controller_metrics(name, run, d, grid, coarse)
            profiles[e][name], variances[e][name] = profile, run.variance
            data[f"{e}__{name}__mean_path"] = run.mean_path
            data[f"{e}__{name}__speed"] = np.linalg.norm(run.velocities, axis=2).mean(axis=0)
            data[f"{e}__{name}__variance"] = run.variance
            data[f"{e}__{name}__profile"] = profile
        del runs
    sweep = _sweep(config, d, start, grid, ctx)
    for k, res in sweep.items():
        src = (d.targets_B, d.steps["B"]) if res is None else (res["targets"], res["steps"])
        data[f"sweep{k}__targets"], data[f"sweep{k}__steps"] = src
    data["sweep_n_targets"] = np.array(config.sweep_targets)
    for e in ctx.engines:
        _comparisons(metrics[e], d, profiles[e], variances[e], grid, coarse)
        metrics[e]["sweep"] = _sweep_metrics(config, sweep, d, metrics[e], e, data)
    expected_cost = {name: float(d.controllers[name][1].cost) for name in CONTROLLERS}
    return Outcome(expected_cost=expected_cost, metrics=metrics, data=data,
                   notes=_notes(config, d, g, metrics[ctx.engines[0]], ctx.engines[0]))


def _notes(config: Config, d: Design, g: np.ndarray, m: dict, e0: str) -> str:
    mi = {n: m[n]["modulation_index"] for n in CONTROLLERS}
    found = (10 * d.steps["A"][:-1]).tolist()
    s4, sw, dip = m["section4"], m["sweep"], m["variance_at_targets"]
    sweep = ", ".join(f"{k}: {a:.2f} ({b:.2f})" for k, a, b in zip(
        sw["n_targets"], sw["modulation_index"], sw["tracking_modulation_index"], strict=True))
    return (
        f"Readings: T = {d.T['A']} (x_t at 10 t ms); targets {g.tolist()} m (reading R13); "
        f"P = {g.shape[0] - 1} for A, {d.steps['B'].size} for B (start = initial state); B's "
        f"targets equally spaced in arc length on A's solver mean path, timed where A passes "
        f"nearest; B_exp: B's targets in {config.duration_B_ms} ms (passage times stretched, "
        f"reading R17); variance = trace of the positional covariance per step, along the "
        f"normalised arc length of the mean path; modulation index over s in [0.2, 0.8]; "
        f"trackers with {config.n_tracking_points} points equally spaced in time (start "
        f"included), stop enforced={config.tracking_stop}, {config.tracking_iterations} "
        f"adjustments. Passage times found {found} ms ({d.search.n_evaluations} solves, "
        f"step sizes {list(config.step_sizes)}) vs notes' model {list(PAPER_MODEL_MS)} and "
        f"experiment {list(PAPER_EXPERIMENT_MS)} ms. Modulation index ({e0}): A {mi['A']:.2f}, "
        f"B {mi['B']:.2f}, tracking A {mi['track_A']:.2f}, tracking B {mi['track_B']:.2f}; "
        f"sweep (targets: optimal (tracking)) {sweep}. Section 4 (A {s4['duration_ms']['A']} "
        f"ms vs B {s4['duration_ms']['B']} ms): ratio of the variance profiles varies by "
        f"{s4['optimal']['ratio_modulation']:.2f} of its mean for the optimal controllers, "
        f"{s4['tracking']['ratio_modulation']:.2f} for the trackers (mean ratio "
        f"{s4['tracking']['ratio_mean']:.2f}). Variance at A's targets / between them: "
        f"{dip['A']:.2f} (tracking {dip['track_A']:.2f}). Section 5's experiment: targets "
        f"{_pm(PAPER_MODULATION['targets'])}, curves {_pm(PAPER_MODULATION['curves'])}."
    )


# --------------------------------------------------------------------------- the spec
def _ms(times) -> str:
    return ", ".join(str(t) for t in times)


#: Our metric holding A's passage times (a regular expression over dotted metric names).
_PASSAGE_KEY = r"(^|\.)A\.passage_times_ms$|(^|\.)passage_times_ms$"
#: The notes' numbers beside ours in the report.
PAPER = (
    PaperRow("intermediate passage times, model (ms)", _ms(PAPER_MODEL_MS),
             _PASSAGE_KEY, "notes, Sim 3"),
    PaperRow("intermediate passage times, experiment (ms)", _ms(PAPER_EXPERIMENT_MS),
             _PASSAGE_KEY, "notes, Sim 3"),
    PaperRow("modulation index, multiple targets (ours: 5 targets, A)",
             _pm(PAPER_MODULATION["targets"], "\u00b1"),
             r"(^|\.)A\.modulation_index$", "notes, section 5 (Experiment 2)"),
    PaperRow("modulation index, curve tracing (ours: 21 targets, B)",
             _pm(PAPER_MODULATION["curves"], "\u00b1"),
             r"(^|\.)B\.modulation_index$", "notes, section 5 (Experiment 2)"),
    PaperRow("trackers of A and B (1520 / 1660 ms): variance ratio along the path "
             "(ours: its (max - min) / mean)", "a uniform offset",
             r"(^|\.)section4\.tracking\.ratio_modulation$", "notes, section 4"),
)


def scene(config, *, seed, n_trials: int) -> Scene:
    """Condition A (5 targets) at the notes' optimal passage times (460, 750, 1050 ms)."""
    n_trials = check_trials(n_trials)
    T = tasks.step_at(config.duration_ms)
    g = np.asarray(config.targets, dtype=float)
    start, goals = g[0], g[1:]
    passage = config.initial_passage_ms or PAPER_MODEL_MS
    steps = [tasks.step_at(ms) for ms in passage] + [T]
    tp = vp.build(goals, steps, horizon=T, start=start, encoding=config.encoding)
    qpos = mujoco_qpos(tp, n_trials=n_trials, seed=seed)
    labels = [f"{10 * s} ms" for s in steps]
    markers = via_markers(start, goals, [0.008] * len(goals), labels)
    return Scene(plant=tp.plant, qpos=qpos, markers=markers,
                 title=f"Sim 3: via points (condition A, passage times {', '.join(labels[:-1])})"
                       f", {n_trials} trials")


SPEC = SimSpec(
    name="sim3",
    weight=6,
    title="Via points: 5 targets versus 21 on the same path",
    description=(
        "Via points: 5 targets (optimal passage times) vs 21 on the same path, a sweep over "
        "the number of targets; variance modulation against tracking controllers (Sim 3, "
        "sections 4-5)"
    ),
    config=Config,
    science=science,
    claims=claims,
    plot=plot,
    scene=scene,
    paper=PAPER,
)
run = SPEC.run
