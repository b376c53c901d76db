r"""Sim 1: redundant reaching to a line (supplementary notes, section 3, Sim 1).

A 1 kg 2D point mass, driven by two second-order force actuators, starts at rest
at :math:`p(1) = (0.2, 0.2)` m and must end its movement on the line through the
origin at :math:`\theta = -20^\circ`, stopping as in section 2.  With the unit vectors

.. math::  d = (\cos\theta, \sin\theta) \ \text{(along the line)}, \qquad
           n = (-\sin\theta, \cos\theta) \ \text{(across it)},

the task error is :math:`(\tan\theta\, p_x(T) - p_y(T))^2 = (n \cdot p(T))^2/\cos^2\theta`:
it penalises the across-line component of the endpoint only, so the along-line
direction is redundant (task-irrelevant).  The optimal feedback controller
corrects deviations only where they matter (minimal intervention), so the
endpoint scatter is elongated along the line:

.. math::  \frac{\mathrm{std}(d \cdot p(T))}{\mathrm{std}(n \cdot p(T))} > 2
           \quad\text{(prediction ``along_exceeds_across``)}.

The competitor (:func:`ofc_mj.sims.competitors.fit_tracking`) is the notes' rival
in its strongest form (section 4): an optimal trajectory-tracking controller of
the optimal controller's own mean path, on the same body, noise, delay, effort
weight, stopping term and initial state, with position targets at
``Config.tracking_points`` steps equally spaced in time (the last at ``T``) and
``Config.tracking_iterations`` rounds of target adjustment.  It goes where the
optimal controller goes, on average, and differs only in *how it corrects*: it
corrects every deviation from the planned path, along the line as well as
across it.  Both controllers run on the Sim 1 task with the same noise draws
(common random numbers), and the same ratio is computed for both.  The
prediction is evidence for optimal feedback control only if the tracker's ratio
stays below the threshold.

The threshold 2 (reading R14).  The notes show the endpoint cloud elongated
along the line and give no number.  A controller that corrects both directions
alike leaves a ratio near 1: the tracker's is 0.93 (seed 0, 1000 trials; 1.01
at the quick size), a little below 1 because it drives its endpoint in the
direction of the movement, which here runs across the line.  Sampling error is
small next to the gap between 1 and 2: a sample SD has relative standard error
:math:`1/\sqrt{2(N-1)}` (2.2 % at N = 1000, 5 % at 200) and the ratio of two
about :math:`\sqrt 2` times that (3 %, 7 %), so 2 is more than 10 standard
errors above 1 at either size.  Asking for a factor of 2 in SD (4 in variance)
rather than any ratio above 1 keeps the prediction about the structure of the
correction, not about a few percent of anisotropy that the movement's
direction gives any controller.  The threshold predates the competitor
(reading R14) and is not tuned to it.

Cost (notes, section 2; built by :func:`ofc_mj.tasks.build`)::

    Q_T = 1/(P+2) [ (tan(theta) p_x - p_y)^2 + (w_v v)^2 + (w_f f)^2 ],  P = 1,
    R   = r / T I,

Readings taken (every one is a :class:`Config` field or stated here):

* **Horizon (reading R5).**  "A movement that ends in 50 time steps" is read as
  ``T = 50`` states :math:`x_1..x_{50}` (49 controls), the task error on
  :math:`p(50)` as printed in the notes, and ``R = r/50 I``.  ``Config.horizon = 51``
  gives the other reading (counting from t = 0).
* **Task error scale (reading R9).**  P = 1 (the line is one positional
  constraint), so ``w = 1/3`` on the line row and on the stopping rows.
* **Stopping** at ``T`` with the notes' ``w_v = 0.1``, ``w_f = 0.01`` on the
  velocities and the forces ``f`` (not ``g``: reading R7).
* **Plant.**  ``plants.load("point_mass_2d", filter_order=2)``: second-order
  filters ``g' = a g + u``, ``f' = a f + g``, ``tau1 = tau2 = 40`` ms (readings R6-R7),
  MuJoCo's semi-implicit Euler (the linear model is its finite-difference
  linearisation, so the controller is optimal for the plant that MuJoCo runs).
* **Noise** (``common.POINT_MASS``, notes section 2): circular motor noise
  ``sigma_u = 0.4`` (readings R2, R4), sensory noise ``sigma_s = 0.4`` times
  (0.01 m, 0.1 m/s, 1 N), feedback of position, velocity and force, 4 steps of
  extra delay (reading R8: the buffer starts with the sensors of :math:`x_1`),
  ``r = 0.002``; constant, known initial state (``S1 = 0``).
* **Target encoding.**  The constant-1 encoding (tasks' default); the line passes
  through the origin, so its row has no constant term and the cost is invariant
  to sliding the endpoint along the line.
* **Trials.**  The notes give no trial count: ``n_trials = 1000`` by default
  (``Config.quick()``: 200).  Standard deviations are sample values (ddof = 1)
  about the engine's own mean endpoint.
* **Tracker** (the competitor): 10 targets, one per 50 ms (about the density
  of Sim 3's section-4 trackers, 20 targets over 1.5 s; the tracker's ratio is
  0.93-0.96 for 5 to 49 targets), 5 rounds of adjustment (each solve takes a
  tenth of a second here).  Its mean path then follows the optimal one within
  0.5 mm at every step (``metrics[engine]["tracking"]["mean_path_gap_m"]``;
  the largest gap is at the end), a fifteenth of the smallest endpoint SD
  (7.5 mm across the line): the two controllers go to the same place, and the
  statistic (SDs about each controller's own mean) does not see the offset.

The notes report no numbers for this simulation (the main text shows the
endpoint cloud); ``result.notes`` gives ours.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ofc_mj import plotting, tasks, validation
from ofc_mj.scene import START, TARGET, Marker, Scene, check_trials, mujoco_qpos, point3
from ofc_mj.sims import common, competitors
from ofc_mj.sims.base import Claim, SimResult
from ofc_mj.sims.framework import Context, Outcome, SimSpec

__all__ = ["COMPETITOR", "SPEC", "Config", "build_task", "claims", "plot", "run",
           "science"]

#: The claim's threshold on std(along) / std(across) (reading R14, docs/readings.md;
#: argued in the module docstring).
RATIO_THRESHOLD = 2.0
#: The competitor's name in the claims: section 4's tracker of the optimal mean path.
COMPETITOR = "tracking"


@dataclasses.dataclass(frozen=True)
class Config:
    """Sim 1 parameters (paper defaults).

    Attributes:
      n_trials: Monte Carlo trials (the notes give none; >= 2).
      horizon: T, the number of states (reading R5: 50; 51 counts from t = 0).
      start: initial position (m), at rest with zero force.
      angle_deg: orientation of the target line through the origin (deg).
      n_plotted: trials whose paths are kept for the figure.
      tracking_points: targets of the competing tracker, equally spaced in time.
      tracking_iterations: rounds of the tracker's target adjustment.
    """

    n_trials: int = 1000
    horizon: int = 50
    start: tuple[float, float] = (0.2, 0.2)
    angle_deg: float = -20.0
    n_plotted: int = 40
    tracking_points: int = 10
    tracking_iterations: int = 5

    def __post_init__(self):
        validation.integer("n_trials", self.n_trials, low=2)
        validation.integer("horizon", self.horizon, low=2)
        validation.integer("n_plotted", self.n_plotted, low=0)
        validation.integer("tracking_points", self.tracking_points, low=1,
                           high=self.horizon)
        validation.integer("tracking_iterations", self.tracking_iterations, low=0)
        start = validation.vector("start", self.start, 2)
        object.__setattr__(self, "start", tuple(float(v) for v in start))
        angle = validation.real("angle_deg", self.angle_deg)
        if abs(math.cos(math.radians(angle))) < 1e-9:
            raise ValueError(f"angle_deg must not be vertical (tan undefined), got {angle}")
        object.__setattr__(self, "angle_deg", angle)

    @classmethod
    def quick(cls) -> Config:
        """The ``--quick`` size: 200 trials."""
        return cls(n_trials=200)


def _directions(angle_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors along (d) and across (n) the line."""
    th = math.radians(angle_deg)
    return np.array([math.cos(th), math.sin(th)]), np.array([-math.sin(th), math.cos(th)])


def build_task(config: Config) -> tasks.TaskProblem:
    """The Sim 1 :class:`ofc_mj.tasks.TaskProblem` for ``config``."""
    s = common.POINT_MASS
    plant, model = common.load_linear_plant("point_mass_2d", filter_order=s.filter_order)
    T = config.horizon
    x1 = np.array(plant.x0, dtype=float)
    x1[np.asarray(plant.position_index)] = config.start
    normal = (math.tan(math.radians(config.angle_deg)), -1.0)  # tan(theta) p_x - p_y = 0
    task = tasks.Task(
        T,
        [tasks.line(plant, T, normal, 0.0)],
        r=s.r,
        stop=tasks.Stop(w_v=s.w_v, w_f=s.w_f),
        P=1,
    )
    noise = tasks.NoiseModel(s.sigma_u, s.sigma_s)
    return tasks.build(model, plant, task, noise, delay=s.delay, x1=x1)


def _metrics(endpoints: np.ndarray, d: np.ndarray, n: np.ndarray) -> dict:
    along = endpoints @ d
    across = endpoints @ n
    std_along = float(along.std(ddof=1))
    std_across = float(across.std(ddof=1))
    if not std_across > 0:
        raise FloatingPointError(f"endpoint std across the line is {std_across}: no variability")
    out = {
        "endpoint_std_along_line_m": std_along,
        "endpoint_std_across_line_m": std_across,
        "endpoint_std_ratio_along_across": std_along / std_across,
        "mean_endpoint_m": [float(v) for v in endpoints.mean(axis=0)],
        "mean_distance_to_line_m": float(across.mean()),
    }
    common.finite_or_raise(
        "sim1 metrics",
        [std_along, std_across, out["mean_distance_to_line_m"], *out["mean_endpoint_m"]],
    )
    return out


def _ratios(m: dict) -> dict:
    return {
        "endpoint_std_along_line_m": m["endpoint_std_along_line_m"],
        "endpoint_std_across_line_m": m["endpoint_std_across_line_m"],
        "ratio": m["endpoint_std_ratio_along_across"],
    }


def claims(metrics: dict, *, config: dict, expected_cost: float) -> list[Claim]:
    """The prediction, from the saved metrics (plain data), optimal and tracker side by side.

    The tracker's numbers are ``metrics[engine]["tracking"]``; a result saved
    without them (an older run) leaves the competitor untested.
    """
    values = {e: _ratios(m) for e, m in metrics.items()}
    holds = all(v["ratio"] > RATIO_THRESHOLD for v in values.values())
    if all("tracking" in m for m in metrics.values()):
        rival = {e: _ratios(m["tracking"]) for e, m in metrics.items()}
        rival_holds = all(v["ratio"] > RATIO_THRESHOLD for v in rival.values())
    else:
        rival, rival_holds = {}, None
    return [
        Claim(
            id="along_exceeds_across",
            text=(
                "Endpoint variability along the task-irrelevant direction (the line) exceeds "
                f"the task-relevant one (across it): std ratio along/across > {RATIO_THRESHOLD:g} "
                "in every engine; a tracker of the optimal mean path, which corrects every "
                "deviation, does not elongate its endpoints"
            ),
            holds=bool(holds),
            values={"threshold": RATIO_THRESHOLD, **values},
            kind="prediction",
            competitor=COMPETITOR,
            competitor_values=rival,
            competitor_holds=rival_holds,
        )
    ]


def science(config: Config, ctx: Context) -> Outcome:
    """Sim 1 (see the module docstring): solve, run both engines, endpoint statistics."""
    tp = build_task(config)
    # the optimal controller and its competitor, on the same task with the same noise draws
    both = competitors.optimal_and_tracker(
        tp, n_points=config.tracking_points, iterations=config.tracking_iterations,
        n_trials=config.n_trials, seed=ctx.seed, engine=ctx.engine,
    )
    solution, trajs, fit, rival = both.solution, both.optimal, both.tracking, both.competitor
    fit_metrics = {
        "mean_path_gap_m": both.gap_m,
        "n_targets": int(fit.steps.size),
    }
    pos = np.asarray(tp.plant.position_index)
    d, n = _directions(config.angle_deg)
    metrics, data = {}, {}
    k = min(config.n_plotted, config.n_trials)
    for e in ctx.engines:
        p = common.plant_states(tp, trajs[e])[..., pos]  # (N, T, 2)
        metrics[e] = _metrics(p[:, -1], d, n)
        data[f"endpoints_{e}"] = p[:, -1]
        data[f"paths_{e}"] = p[:k]
        ends = common.plant_states(tp, rival[e])[:, -1][:, pos]
        metrics[e]["tracking"] = {**_metrics(ends, d, n), **fit_metrics}
        data[f"endpoints_tracking_{e}"] = ends
    data["start_m"] = np.array(config.start)
    data["line_direction"] = d
    first = metrics[ctx.engines[0]]
    rival_first = first["tracking"]
    notes = (
        f"Readings: T = {config.horizon} states (reading R5), P = 1 (w = 1/3, reading R9), "
        f"stopping "
        f"at T, second-order filters, 4-step extra delay, sigma_u = sigma_s = 0.4, r = 0.002. "
        f"{config.n_trials} trials ({ctx.engines[0]}): endpoint std along the line "
        f"{1e3 * first['endpoint_std_along_line_m']:.1f} mm, across "
        f"{1e3 * first['endpoint_std_across_line_m']:.1f} mm, ratio "
        f"{first['endpoint_std_ratio_along_across']:.2f} (claim: > {RATIO_THRESHOLD:g}; the "
        f"tracker of the optimal mean path: along "
        f"{1e3 * rival_first['endpoint_std_along_line_m']:.1f} mm, across "
        f"{1e3 * rival_first['endpoint_std_across_line_m']:.1f} mm, ratio "
        f"{rival_first['endpoint_std_ratio_along_across']:.2f}); mean "
        f"endpoint ({first['mean_endpoint_m'][0]:.4f}, {first['mean_endpoint_m'][1]:.4f}) m, "
        f"{1e3 * first['mean_distance_to_line_m']:.1f} mm from the line. The notes give no "
        f"numbers; the main text shows the endpoint cloud elongated along the line."
    )
    return Outcome(expected_cost=float(solution.cost), metrics=metrics, data=data, notes=notes)


def plot(result: SimResult) -> dict:
    """``{"sim1_endpoints": Figure}``: paths and endpoints per engine, drawn from saved data.

    Top row: a subset of paths, all endpoints and the target line; bottom row:
    the endpoint cloud around its mean, same scale along both axes, with the
    competing tracker's endpoints (same noise draws) beside the optimal ones.
    """
    engines = [e for e in ("linear", "mujoco") if f"endpoints_{e}" in result.data]
    if not engines:
        raise ValueError("result.data has no endpoints_<engine> arrays: not a sim1 result")
    d = np.asarray(result.data["line_direction"], dtype=float)
    start = np.asarray(result.data["start_m"], dtype=float)
    angle = math.degrees(math.atan2(d[1], d[0]))
    fig, axes = plotting.new_figure(
        2, len(engines), figsize=(4.2 * len(engines), 8.0), squeeze=False
    )
    for j, e in enumerate(engines):
        ends = np.asarray(result.data[f"endpoints_{e}"])
        paths = np.asarray(result.data[f"paths_{e}"])
        m = result.metrics[e]
        mean = np.asarray(m["mean_endpoint_m"], dtype=float)
        top, bottom = axes[0, j], axes[1, j]

        for path in paths:
            top.plot(path[:, 0], path[:, 1], color="0.6", lw=0.6, alpha=0.7)
        pts = np.vstack([start[None], ends, np.zeros((1, 2)), *paths])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        centre, half = 0.5 * (lo + hi), 0.55 * float((hi - lo).max())
        top.set_xlim(centre[0] - half, centre[0] + half)
        top.set_ylim(centre[1] - half, centre[1] + half)
        top.plot(*start, "ko", ms=5, label="start")
        top.set_title(f"{plotting.ENGINE_LABEL.get(e, e)}: {len(paths)} of {len(ends)} paths")

        half = 4.0 * max(m["endpoint_std_along_line_m"], m["endpoint_std_across_line_m"])
        bottom.set_xlim(mean[0] - half, mean[0] + half)
        bottom.set_ylim(mean[1] - half, mean[1] + half)
        title = (
            f"optimal SD: along {1e3 * m['endpoint_std_along_line_m']:.1f}, "
            f"across {1e3 * m['endpoint_std_across_line_m']:.1f} mm\n"
            f"ratio along/across {m['endpoint_std_ratio_along_across']:.2f}"
        )
        rival = result.data.get(f"endpoints_tracking_{e}")
        if rival is not None and "tracking" in m:
            bottom.scatter(rival[:, 0], rival[:, 1], s=4, color="C2", alpha=0.5, lw=0,
                           label="tracker's endpoints", zorder=1)
            title += f"; tracker {m['tracking']['endpoint_std_ratio_along_across']:.2f}"
        bottom.set_title(title)
        for ax in (top, bottom):
            ax.axline((0.0, 0.0), (d[0], d[1]), color="C1", lw=1.2,
                      label=f"target line ({angle:g} deg)")
            ax.scatter(ends[:, 0], ends[:, 1], s=4, color="C0", alpha=0.5, lw=0,
                       label="optimal controller's endpoints")
            ax.plot(*mean, "x", color="C3", ms=8, mew=2, label="mean endpoint")
            ax.set_aspect("equal", adjustable="box")
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
            ax.legend(loc="upper right")
    label = plotting.engines_label(engines, ("left", "right"))
    plotting.engine_note(fig, label, extra=f"seed {result.seed}")
    return {"sim1_endpoints": fig}


def scene(config, *, seed, n_trials: int) -> Scene:
    """The line (its label: its angle), the start; the endpoints spread along the line."""
    n_trials = check_trials(n_trials)
    tp = build_task(config)
    qpos = mujoco_qpos(tp, n_trials=n_trials, seed=seed)
    th = math.radians(config.angle_deg)
    d = np.array([math.cos(th), math.sin(th), 0.0])
    start = point3(config.start)
    # the line through the origin, long enough to cross the view around the endpoints
    ends = qpos[:, -1, :2]
    along = np.concatenate([ends @ d[:2], [0.0, start[:2] @ d[:2]]])
    lo, hi = along.min() - 0.05, along.max() + 0.05
    markers = (
        Marker("line", [lo * d, hi * d], 0.002, TARGET,
               label=f"target line ({config.angle_deg:g} deg)"),
        Marker("sphere", start, 0.006, START, label="start"),
    )
    return Scene(plant=tp.plant, qpos=qpos, markers=markers,
                 title=f"Sim 1: reach to a line, {n_trials} trials")


SPEC = SimSpec(
    name="sim1",
    title="Redundant reach to a line",
    description="Redundant reach to a line at -20 deg: endpoint variability along vs across it",
    config=Config,
    science=science,
    claims=claims,
    plot=plot,
    scene=scene,
)
run = SPEC.run
