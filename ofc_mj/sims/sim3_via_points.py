r"""Sim 3: via points, 5 targets (A) versus 21 targets on the same path (B).

Notes, section 3 (Sim 3), section 4 (trajectory-tracking controllers) and
section 5 (modulation index).  The 2D point mass of section 2 with the Sims 1-6
setting (:data:`ofc_mj.sims.common.POINT_MASS`: second-order force filters,
4 steps of extra delay, ``sigma_u = sigma_s = 0.4``, ``r = 0.002``), task
error and stopping as in :mod:`ofc_mj.sims.via_points`.

Condition A.  Five targets: the start (the exact initial state, at rest) and
four positional targets, three intermediate ones at ``t_1 < t_2 < t_3`` and the
end point at ``T`` (so ``P = 4``, ``w = 1/6``).  ``T = 1520 ms / 10 ms = 152``
(ERRATA 5: ``x_t`` is the state at ``10 t`` ms, a time ``ms`` is step
``ms / 10``).  The intermediate passage times minimise the expected total cost
(:attr:`ofc_mj.Solution.cost`): a compass search on integer steps from equally
spaced times, each candidate a full solve (:func:`via_points.search_passage_times`).
The notes' optimum is (460, 750, 1050) ms, the experiment's (400, 720, 1040) ms.

Condition B.  21 targets on "the same path", read as: the path is the mean
path of condition A (the controller's noise-free mean, ``Solution.x_mean``),
and the 21 targets are equally spaced in arc length along it, its two ends
included (the first is the start, the initial state, so ``P = 20``); their
passage times are the steps at which A's mean path passes nearest to each
(notes: "the times when the average trajectory from condition A passed
nearest to each target"), so A and B have identical timing and duration.

Target layout (ERRATA 13: the main text's Fig 3A is not available).  Reading:
a planar zig-zag of four equal 9.2 cm segments, start (0, 0), targets
(0.07, 0.06), (0.14, 0), (0.21, 0.06), (0.28, 0) m, path about 37 cm
(``Config.targets``).

Variance along the path and modulation index: the readings of
:mod:`ofc_mj.sims.via_points` (trace of the 2x2 positional covariance over
trials at each step, placed by the normalised arc length of that condition's
mean path over trials in that engine; ``(max - min) / mean`` over the middle
60% of the arc length).  Section 5's experimental indices, 2.10 +- 0.11 with
targets versus 1.43 +- 0.08 with curves, come from Experiment 2 (other
layouts), so they are recorded for comparison, not matched.

Trajectory-tracking controllers (section 4).  For each condition, 21 points
equally spaced in time on the condition's mean path (solver mean), steps
``round(linspace(1, T, 21))``; the first is the start (the initial state), the
other 20 are targets at their steps (constant-1 encoding, :func:`ofc_mj.tasks.track`
of :func:`ofc_mj.tasks.point`; ``P = 20``).  Reading: stopping at ``T`` is
enforced as in the task (the trackers reproduce the movement's duration and its
stop; ``Config.tracking_stop``).  The targets are then adjusted
``tracking_iterations`` times: ``target += extracted - nearest``, with
``nearest`` the point of the tracker's mean path (a polyline) nearest to the
extracted point (the notes' "vector connecting the data-extracted target with
the nearest point on the average trajectory", oriented so that the iteration
corrects the mismatch).  The mismatch ``max |extracted - nearest|`` is reported
per solve.  Because A and B share their timing here, the trackers' speeds are
nearly equal and the notes' "uniform offset" (A faster than B in the
experiment: 1520 versus 1660 ms) is not expected to appear; the claim tests
the part that matters, that the trackers differ less in modulation than the
task-optimal controllers do.

Engines: the four controllers (A, B, tracking A, tracking B) are designed once
and run in the linear model and in MuJoCo with common random numbers (the same
seed for every controller).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ofc_mj import solve, tasks
from ofc_mj.sims import common
from ofc_mj.sims import via_points as vp
from ofc_mj.sims.base import Claim, SimResult, check_engine, config_dict

NAME = "sim3"
DESCRIPTION = (
    "Via points: 5 targets (optimal passage times) vs 21 on the same path; variance "
    "modulation, tracking controllers (Sim 3, sections 4-5)"
)

#: Reading of the Fig 3A layout (ERRATA 13): start + 3 intermediate targets + end, metres.
DEFAULT_TARGETS = ((0.0, 0.0), (0.07, 0.06), (0.14, 0.0), (0.21, 0.06), (0.28, 0.0))
#: The notes' passage times (ms): the model's optimum and the experiment's.
PAPER_MODEL_MS = (460, 750, 1050)
PAPER_EXPERIMENT_MS = (400, 720, 1040)
#: Section 5 (Experiment 2): modulation index with targets and with curves (mean +- SE).
PAPER_MODULATION = {"targets": (2.10, 0.11), "curves": (1.43, 0.08)}
#: Controllers, in the order they are run.
CONTROLLERS = ("A", "B", "track_A", "track_B")
#: Points of the coarse variance profile written into the metrics.
METRIC_PROFILE_POINTS = 51


@dataclasses.dataclass(frozen=True)
class Config:
    """Sim 3 parameters (notes defaults; readings in the module docstring).

    Attributes:
      n_trials: Monte Carlo trials per controller and engine (the notes give none).
      targets: start and targets of condition A, (5, 2) in m (ERRATA 13 reading).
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

    @classmethod
    def quick(cls) -> Config:
        """Small sizes: fewer trials, a coarse search (8 steps = 80 ms), one adjustment."""
        return cls(n_trials=200, step_sizes=(8,), polish=False, search_tol=1e-3,
                   tracking_iterations=1)


def _validate(config: Config) -> None:
    if not isinstance(config, Config):
        raise ValueError(f"config must be a sim3 Config, got {type(config).__name__}")
    if isinstance(config.n_trials, bool) or not isinstance(config.n_trials, int):
        raise ValueError(f"config.n_trials must be an integer, got {config.n_trials!r}")
    if config.n_trials < 2:
        raise ValueError(f"config.n_trials must be >= 2 (a variance), got {config.n_trials}")
    g = vp.check_targets(config.targets)
    tasks.step_at(config.duration_ms)
    if config.n_targets_B < 3:
        raise ValueError(f"config.n_targets_B must be >= 3, got {config.n_targets_B}")
    if config.n_tracking_points < 3:
        raise ValueError(f"config.n_tracking_points must be >= 3, got {config.n_tracking_points}")
    if config.tracking_iterations < 0:
        raise ValueError(
            f"config.tracking_iterations must be >= 0, got {config.tracking_iterations}"
        )
    if config.profile_points < 11:
        raise ValueError(f"config.profile_points must be >= 11, got {config.profile_points}")
    if config.initial_passage_ms is not None and len(config.initial_passage_ms) != g.shape[0] - 2:
        raise ValueError(
            f"config.initial_passage_ms must have {g.shape[0] - 2} entries (one per "
            f"intermediate target), got {len(config.initial_passage_ms)}"
        )


# --------------------------------------------------------------------------- design
def find_passage_times(
    goals, start, *, horizon: int, initial, step_sizes, polish: bool = True, tol: float,
    encoding: str = "constant",
) -> vp.SearchResult:
    """Intermediate passage times minimising the expected cost (the end point is at T)."""

    def cost(steps: tuple[int, ...]) -> float:
        tp = vp.build(goals, list(steps) + [horizon], horizon=horizon, start=start,
                      encoding=encoding)
        return solve(tp.problem, tol=tol).cost

    return vp.search_passage_times(
        cost, initial, lower=1, upper=horizon, step_sizes=step_sizes, polish=polish
    )


@dataclasses.dataclass(frozen=True, eq=False)
class Tracking:
    """A trajectory-tracking controller fitted to a mean path (section 4).

    Attributes:
      task_problem, solution: the final tracking task and its controller.
      steps: the steps of the targets (P,).
      extracted: the points taken from the mean path (P, 2).
      targets: the adjusted targets of the final task (P, 2).
      mismatch: ``max |extracted - nearest point of the tracker's mean path|``
        after each solve (iterations + 1,), metres.
    """

    task_problem: tasks.TaskProblem
    solution: object
    steps: np.ndarray
    extracted: np.ndarray
    targets: np.ndarray
    mismatch: np.ndarray


def fit_tracking(
    mean_path, *, start, n_points: int, iterations: int, stop: bool = True,
    setting: common.Setting = common.POINT_MASS,
) -> Tracking:
    """Tracking controller for ``mean_path`` (T, 2) with iterative target adjustment."""
    path = np.asarray(mean_path, dtype=float)
    T = path.shape[0]
    steps = np.unique(np.round(np.linspace(1, T, n_points)).astype(int))[1:]
    if steps.size != n_points - 1:
        raise ValueError(f"n_points = {n_points} equally spaced steps do not fit in T = {T}")
    extracted = path[steps - 1]
    targets = extracted.copy()
    mismatch = []
    for it in range(iterations + 1):
        tp = vp.build(targets, steps, horizon=T, start=start, setting=setting, stop=stop)
        sol = solve(tp.problem)
        near = vp.nearest_on_path(sol.x_mean[:, _pos(tp)], extracted)
        mismatch.append(float(np.linalg.norm(extracted - near, axis=1).max()))
        if it < iterations:
            targets = targets + (extracted - near)
    return Tracking(tp, sol, steps, extracted, targets, np.array(mismatch))


def _pos(tp: tasks.TaskProblem) -> np.ndarray:
    return np.asarray(tp.plant.position_index)


def _vel(tp: tasks.TaskProblem) -> np.ndarray:
    return np.asarray(tp.plant.velocity_index)


def _condition_metrics(variance, mean_path, grid, coarse) -> dict:
    profile = vp.profile_along_path(variance, mean_path, grid)
    mid = (grid >= vp.MIDDLE[0]) & (grid <= vp.MIDDLE[1])
    return {
        "modulation_index": vp.modulation_index(profile, grid),
        "mean_variance_middle_m2": float(profile[mid].mean()),
        "variance_profile_s": coarse.tolist(),
        "variance_profile_m2": vp.profile_along_path(variance, mean_path, coarse).tolist(),
        "path_length_m": float(vp.arc_length(mean_path)[-1]),
    }, profile


# --------------------------------------------------------------------------- run
def run(config: Config, *, seed, engine: str = "both") -> SimResult:
    """Run Sim 3 (module docstring); pure, no I/O."""
    engines = check_engine(engine)
    _validate(config)
    with common.Timer() as timer:
        T = tasks.step_at(config.duration_ms)
        g = np.asarray(config.targets, dtype=float)
        start, goals = g[0], g[1:]
        k = goals.shape[0] - 1
        if config.initial_passage_ms is None:
            initial = tuple(int(round(T * (j + 1) / (k + 1))) for j in range(k))
        else:
            initial = tuple(tasks.step_at(ms) for ms in config.initial_passage_ms)

        # condition A: optimal passage times, then the final solve at full tolerance
        search = find_passage_times(
            goals, start, horizon=T, initial=initial, step_sizes=config.step_sizes,
            polish=config.polish, tol=config.search_tol, encoding=config.encoding,
        )
        steps_A = np.array(search.steps + (T,))
        tp_A = vp.build(goals, steps_A, horizon=T, start=start, encoding=config.encoding)
        sol_A = solve(tp_A.problem)
        path_A = sol_A.x_mean[:, _pos(tp_A)]

        # condition B: equal arc-length targets on A's mean path, A's timing
        pts_B, steps_B = vp.equal_arc_points(path_A, config.n_targets_B)
        pts_B, steps_B = pts_B[1:], steps_B[1:]
        if np.any(np.diff(steps_B) <= 0) or steps_B[0] <= 1:
            raise ValueError(
                f"config.n_targets_B = {config.n_targets_B}: the passage times of condition B "
                f"are not strictly increasing ({steps_B.tolist()}); use fewer targets"
            )
        tp_B = vp.build(pts_B, steps_B, horizon=T, start=start, encoding=config.encoding)
        sol_B = solve(tp_B.problem)
        path_B = sol_B.x_mean[:, _pos(tp_B)]

        # section 4: tracking controllers for each condition's mean path
        fits = {
            name: fit_tracking(
                path, start=start, n_points=config.n_tracking_points,
                iterations=config.tracking_iterations, stop=config.tracking_stop,
            )
            for name, path in (("track_A", path_A), ("track_B", path_B))
        }
        designs = {
            "A": (tp_A, sol_A),
            "B": (tp_B, sol_B),
            "track_A": (fits["track_A"].task_problem, fits["track_A"].solution),
            "track_B": (fits["track_B"].task_problem, fits["track_B"].solution),
        }

        grid = np.linspace(0.0, 1.0, config.profile_points)
        coarse = np.linspace(0.0, 1.0, METRIC_PROFILE_POINTS)
        data: dict[str, np.ndarray] = {
            "grid_s": grid,
            "targets_A": goals,
            "start": start,
            "steps_A": steps_A,
            "targets_B": pts_B,
            "design__A__mean_path": path_A,
            "design__B__mean_path": path_B,
            "steps_B": steps_B,
            "search_path_steps": search.path,
            "search_path_cost": search.path_cost,
            "search_evaluated_steps": search.evaluated,
            "search_evaluated_cost": search.evaluated_cost,
            "paper_model_ms": np.array(PAPER_MODEL_MS),
            "paper_experiment_ms": np.array(PAPER_EXPERIMENT_MS),
        }
        for name in ("track_A", "track_B"):
            data[f"{name}__targets"] = fits[name].targets
            data[f"{name}__extracted"] = fits[name].extracted
        metrics: dict[str, dict] = {e: {} for e in engines}
        for name in CONTROLLERS:
            tp, sol = designs[name]
            trajs = common.run_engines(
                tp, sol, n_trials=config.n_trials, seed=seed, engine=engine
            )
            for e, traj in trajs.items():
                xs = common.plant_states(tp, traj)
                pos, vel = xs[..., _pos(tp)], xs[..., _vel(tp)]
                mean_path = pos.mean(axis=0)
                variance = vp.positional_variance(pos)
                speed = np.linalg.norm(vel, axis=2).mean(axis=0)
                met, profile = _condition_metrics(variance, mean_path, grid, coarse)
                if name in ("A", "B"):
                    steps = steps_A if name == "A" else steps_B
                    met["passage_times_ms"] = (10 * steps[:-1]).tolist()
                    met["n_targets"] = int(steps.size + 1)
                else:
                    met["n_targets"] = int(fits[name].steps.size + 1)
                    met["adjustment_mismatch_m"] = fits[name].mismatch.tolist()
                    met["path_rms_to_condition_m"] = float(np.sqrt(np.mean(np.sum(
                        (sol.x_mean[:, _pos(tp)]
                         - (path_A if name == "track_A" else path_B)) ** 2, axis=1))))
                met["duration_ms"] = 10 * T
                common.finite_or_raise(f"{e}/{name}/variance", variance)
                metrics[e][name] = met
                data[f"{e}__{name}__mean_path"] = mean_path
                data[f"{e}__{name}__speed"] = speed
                data[f"{e}__{name}__variance"] = variance
                data[f"{e}__{name}__profile"] = profile
            del trajs
        for e in engines:
            m = metrics[e]
            m["passage_times_ms"] = {
                "found": (10 * steps_A[:-1]).tolist(),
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

    claims = _claims(metrics)
    expected_cost = {name: float(designs[name][1].cost) for name in CONTROLLERS}
    e0 = engines[0]
    mi = {n: metrics[e0][n]["modulation_index"] for n in CONTROLLERS}
    notes = (
        f"Readings: T = {T} (x_t at 10 t ms); targets {g.tolist()} m (ERRATA 13); P = {k + 1} "
        f"for A, {steps_B.size} for B (start = initial state); B's targets equally spaced in arc "
        f"length on A's solver mean path, timed where A passes nearest; variance = trace of the "
        f"positional covariance per step, along the normalised arc length of the mean path; "
        f"modulation index over s in [0.2, 0.8]; trackers with {config.n_tracking_points} points "
        f"equally spaced in time (start included), stop enforced={config.tracking_stop}, "
        f"{config.tracking_iterations} adjustments. "
        f"Passage times found {(10 * steps_A[:-1]).tolist()} ms ({search.n_evaluations} solves, "
        f"step sizes {list(config.step_sizes)}) vs notes' model {list(PAPER_MODEL_MS)} and "
        f"experiment {list(PAPER_EXPERIMENT_MS)} ms. Modulation index ({e0}): A {mi['A']:.2f}, "
        f"B {mi['B']:.2f}, tracking A {mi['track_A']:.2f}, tracking B {mi['track_B']:.2f}; "
        f"section 5's experiment: targets 2.10 +- 0.11, curves 1.43 +- 0.08."
    )
    return SimResult(
        sim=NAME,
        seed=seed,
        quick=False,
        config=config_dict(config),
        expected_cost=expected_cost,
        metrics=metrics,
        claims=claims,
        data=data,
        runtime_s=timer.seconds,
        notes=notes,
    )


def _claims(metrics) -> list[Claim]:
    mod = {
        e: {n: m[n]["modulation_index"] for n in CONTROLLERS} for e, m in metrics.items()
    }
    a_gt_b = {e: v["A"] > v["B"] for e, v in mod.items()}
    offset = {
        e: abs(v["track_A"] - v["track_B"]) < abs(v["A"] - v["B"]) for e, v in mod.items()
    }
    track_lt = {e: v["track_A"] < v["A"] for e, v in mod.items()}
    return [
        Claim(
            id="modulation_A_exceeds_B",
            text="The variance modulation along the path is larger with 5 targets (A) than "
            "with 21 targets on the same path (B) (main text; section 5's experimental index: "
            "2.10 +- 0.11 with targets vs 1.43 +- 0.08 with curves).",
            holds=bool(all(a_gt_b.values())),
            values={
                e: {"modulation_index_A": v["A"], "modulation_index_B": v["B"],
                    "holds": a_gt_b[e]}
                for e, v in mod.items()
            } | {"paper_experiment2": PAPER_MODULATION},
        ),
        Claim(
            id="tracking_difference_is_offset",
            text="The tracking controllers fitted to the mean paths of A and B differ by an "
            "offset rather than in modulation (section 4): their modulation indices differ "
            "less than those of the task-optimal controllers A and B.",
            holds=bool(all(offset.values())),
            values={
                e: {
                    "modulation_index_track_A": v["track_A"],
                    "modulation_index_track_B": v["track_B"],
                    "modulation_index_A": v["A"],
                    "modulation_index_B": v["B"],
                    "mean_offset_m2": metrics[e]["tracking_difference"]["mean_offset_m2"],
                    "holds": offset[e],
                }
                for e, v in mod.items()
            },
        ),
        Claim(
            id="tracking_A_less_modulated",
            text="A trajectory-tracking controller reproducing A's mean path modulates its "
            "variance less than the via-point controller A (section 4: the desired trajectory "
            "hypothesis does not explain the modulation).",
            holds=bool(all(track_lt.values())),
            values={
                e: {"modulation_index_A": v["A"], "modulation_index_track_A": v["track_A"],
                    "holds": track_lt[e]}
                for e, v in mod.items()
            },
        ),
    ]


# --------------------------------------------------------------------------- plot
STYLE = {
    "A": dict(color="k", ls="-", label="A: 5 targets (optimal)"),
    "B": dict(color="tab:blue", ls="-", label="B: 21 targets"),
    "track_A": dict(color="tab:red", ls=":", label="tracking A"),
    "track_B": dict(color="tab:green", ls="--", label="tracking B"),
}


def plot(result: SimResult) -> dict:
    """Figures from ``result.data``: paths, speeds and variance profiles (notes' Figure 2)."""
    from matplotlib.ticker import MaxNLocator

    from ofc_mj import plotting

    d = result.data
    engines = [e for e in ("linear", "mujoco") if f"{e}__A__variance" in d]
    figs = {}
    with plotting.style():
        fig, axes = plotting.new_figure(
            len(engines), 3, figsize=(13, 3.8 * len(engines)), squeeze=False
        )
        for row, e in zip(axes, engines, strict=True):
            ax_p, ax_s, ax_v = row
            for name in CONTROLLERS:
                st = STYLE[name]
                path = d[f"{e}__{name}__mean_path"]
                ax_p.plot(path[:, 0] * 100, path[:, 1] * 100, **st)
                speed = d[f"{e}__{name}__speed"]
                t_ms = 10 * np.arange(1, speed.size + 1)
                ax_s.plot(t_ms, speed * 100, **st)
                ax_v.plot(d["grid_s"], d[f"{e}__{name}__profile"] * 1e4, **st)
            gA, gB, s0 = d["targets_A"], d["targets_B"], d["start"]
            ax_p.plot(gB[:, 0] * 100, gB[:, 1] * 100, "o", ms=4, mfc="none", color="tab:blue",
                      label="targets B")
            ax_p.plot(np.r_[s0[0], gA[:, 0]] * 100, np.r_[s0[1], gA[:, 1]] * 100, "o", ms=12,
                      mfc="none", color="k", label="targets A")
            ax_p.set_aspect("equal", adjustable="datalim")
            ax_p.set_xlabel("x (cm)")
            ax_p.set_ylabel("y (cm)")
            ax_p.set_title(f"mean paths ({plotting.ENGINE_LABEL[e]})")
            for t in d["steps_A"][:-1]:
                ax_s.axvline(10 * t, color="0.8", lw=0.8, zorder=0)
            ax_s.set_xlabel("time (ms)")
            ax_s.set_ylabel("mean speed (cm/s)")
            ax_s.set_title("speed profiles (grey: A's passage times)")
            ax_v.axvspan(*vp.MIDDLE, color="0.93", zorder=0)
            mA = result.metrics[e]["A"]["modulation_index"]
            mB = result.metrics[e]["B"]["modulation_index"]
            ax_v.set_title(f"variance along the path (MI: A {mA:.2f}, B {mB:.2f})")
            ax_v.set_xlabel("normalised arc length of the mean path")
            ax_v.set_ylabel("positional variance (cm$^2$)")
            ax_v.set_ylim(bottom=0)
            ax_p.legend(fontsize=7, loc="best")
        plotting.engine_note(fig, " + ".join(engines), "shaded: middle 60% of the path")
        figs["via_points"] = fig

        fig, ax = plotting.new_figure(figsize=(6, 4))
        ev, ec = d["search_evaluated_steps"], d["search_evaluated_cost"]
        for j in range(ev.shape[1]):
            ax.plot(np.arange(len(d["search_path_steps"])), 10 * d["search_path_steps"][:, j],
                    "o-", label=f"t{j + 1}")
            ax.axhline(d["paper_model_ms"][j], color="k", ls="--", lw=0.8)
            ax.axhline(d["paper_experiment_ms"][j], color="0.5", ls=":", lw=0.8)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel("accepted move")
        ax.set_ylabel("passage time (ms)")
        ax.set_title(f"passage-time search ({ev.shape[0]} solves, best cost {ec.min():.4g}); "
                     "dashed: notes' model, dotted: experiment", fontsize=8)
        ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5))
        plotting.engine_note(fig, "solver (expected cost, no Monte Carlo)")
        figs["passage_search"] = fig
    return figs

