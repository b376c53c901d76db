r"""Sim 2: two masses that must meet (supplementary notes, section 3, Sim 2).

Two 1D point masses of 1 kg, each driven by one second-order force actuator,
start at rest at :math:`p_1(1) = -0.1` m and :math:`p_2(1) = 0.1` m.  After 50 time
steps they must have stopped at the same place; where that place is, the task
does not say.  The only positional cost is the relative constraint

.. math::  Q_T = \tfrac{1}{P+2}\left[(p_1(T) - p_2(T))^2 + w_v^2 (v_1^2 + v_2^2)
           + w_f^2 (f_1^2 + f_2^2)\right], \qquad P = 1,

and ``R = r/T I``.  The common position :math:`(p_1 + p_2)/2` has no cost at any
time: the difference row is homogeneous (its target 0 gives the constant-1
entry of the state a zero coefficient), so the whole problem is invariant under
shifting both masses together.  The optimal controller therefore corrects
deviations of the difference and leaves the common mode to the noise (minimal
intervention), which makes the final positions positively correlated and their
difference less variable than either position:

.. math::  \mathrm{std}(p_1 - p_2) < \min(\mathrm{std}\,p_1, \mathrm{std}\,p_2)
           \quad\text{and}\quad \mathrm{corr}(p_1, p_2) > 0.5
           \quad\text{(prediction ``difference_controlled``)}

(for independent positions of equal spread the difference would be :math:`\sqrt 2`
times more variable than each).  The estimator is untouched by this: both
positions are sensed and estimated as usual; only the control law ignores the
common mode.

The competitor (:func:`ofc_mj.sims.competitors.fit_tracking`) is the notes' rival
in its strongest form (section 4): an optimal trajectory-tracking controller
of each mass's mean path under the optimal controller, on the same bodies,
noise, delay, effort weight, stopping term and initial state, with targets for
both positions at ``Config.tracking_points`` steps equally spaced in time (the
last at ``T``, where the two mean paths meet) and ``Config.tracking_iterations``
rounds of target adjustment.  The two masses then meet on average, exactly
where the optimal controller makes them meet; what differs is the correction:
the tracker pulls each mass back to its own planned path, so with independent
motor noise the final positions come out uncorrelated and their difference
:math:`\sqrt 2` times as variable as each position.  Both controllers run on the
Sim 2 task with the same noise draws (common random numbers), and the same
statistics are computed for both: the prediction is evidence only if the
tracker fails it.

The thresholds (reading R15).  The difference's SD below both positions' SDs
is the comparison that tells "the difference is controlled" from "each
position is controlled": the latter gives :math:`\sqrt 2` times each position's
SD.  The correlation bound 0.5 sits between the two hypotheses: a controller
of each position leaves corr near 0 (the tracker: -0.005 at 1000 trials, -0.04
at 200), the standard error of a sample correlation near 0 is
:math:`1/\sqrt N` (0.03 at 1000, 0.07 at 200), so 0.5 is 7 standard errors
above what the rival gives by chance at the quick size; and a correlation of
0.5 means the common mode carries at least three times the variance of the
half-difference (:math:`\mathrm{corr} = (\sigma_c^2 - \sigma_d^2/4) / (\sigma_c^2
+ \sigma_d^2/4)` for common mode :math:`c = (p_1 + p_2)/2` and difference
:math:`d = p_1 - p_2` when the two are uncorrelated and the masses alike).  The
bound predates the competitor (reading R15) and is not tuned to it.

Readings taken (every one is a :class:`Config` field or stated here):

* **Horizon (reading R5).**  "Stop after 50 time steps" is read as ``T = 50``
  states :math:`x_1..x_{50}` (49 controls), the error on :math:`p(50)` as printed,
  ``R = r/50 I``; ``Config.horizon = 51`` gives the other reading.
* **Task error scale (reading R9).**  P = 1 (the difference), ``w = 1/3``.
* **Stopping** at ``T``, ``w_v = 0.1``, ``w_f = 0.01``, on ``v`` and the forces
  ``f`` of both masses (reading R7).
* **Plant.**  ``plants.load("two_masses_1d")``: two independent slide joints,
  second-order filters ``tau1 = tau2 = 40`` ms (readings R6-R7), MuJoCo's
  semi-implicit Euler (the linear model is its finite-difference linearisation).
* **Motor noise.**  "Each driven with one ... actuator": the noise of the two
  actuators is independent, ``C_i = sigma_u e_i e_i'`` (tasks'
  ``motor="independent"``, the default for this plant), ``sigma_u = 0.4``.
* **Sensors** (``common.POINT_MASS``): position, velocity and force of both
  masses, ``sigma_s = 0.4`` times (0.01 m, 0.1 m/s, 1 N), 4 steps of extra delay
  (reading R8), ``r = 0.002``; known initial state (``S1 = 0``).
* **Trials.**  The notes give no trial count: ``n_trials = 1000`` by default
  (``Config.quick()``: 200).  Standard deviations are sample values (ddof = 1),
  the correlation is Pearson's.
* **Tracker** (the competitor): 10 targets per mass, one per 50 ms (about the
  density of Sim 3's section-4 trackers, 20 targets over 1.5 s), 5 rounds of
  adjustment.  Its mean paths then follow the optimal ones within 0.34 mm at
  every step (``metrics[engine]["tracking"]["mean_path_gap_m"]``), under a
  tenth of the smallest final SD (5.3 mm, the difference's).

The notes report no numbers for this simulation; ``result.notes`` gives ours.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ofc_mj import plotting, tasks, validation
from ofc_mj.scene import START, Marker, Scene, check_trials, mujoco_body, mujoco_qpos
from ofc_mj.sims import common, competitors
from ofc_mj.sims.base import Claim, SimResult
from ofc_mj.sims.framework import Context, Outcome, SimSpec

__all__ = ["COMPETITOR", "SPEC", "Config", "build_task", "claims", "plot", "run",
           "science"]

#: The claim's bound on the correlation of the final positions (reading R15, docs/readings.md;
#: argued in the module docstring).
CORR_THRESHOLD = 0.5
#: The competitor's name in the claims: section 4's tracker of each mass's mean path.
COMPETITOR = "tracking"


@dataclasses.dataclass(frozen=True)
class Config:
    """Sim 2 parameters (paper defaults).

    Attributes:
      n_trials: Monte Carlo trials (the notes give none; >= 3 for a correlation).
      horizon: T, the number of states (reading R5: 50; 51 counts from t = 0).
      start: initial positions (p1, p2) in m, at rest with zero force.
      n_plotted: trials whose position traces are kept for the figure.
      tracking_points: targets per mass of the competing tracker, equally spaced in time.
      tracking_iterations: rounds of the tracker's target adjustment.
    """

    n_trials: int = 1000
    horizon: int = 50
    start: tuple[float, float] = (-0.1, 0.1)
    n_plotted: int = 30
    tracking_points: int = 10
    tracking_iterations: int = 5

    def __post_init__(self):
        validation.integer("n_trials", self.n_trials, low=3)
        validation.integer("horizon", self.horizon, low=2)
        validation.integer("n_plotted", self.n_plotted, low=0)
        validation.integer("tracking_points", self.tracking_points, low=1,
                           high=self.horizon)
        validation.integer("tracking_iterations", self.tracking_iterations, low=0)
        start = validation.vector("start", self.start, 2)
        object.__setattr__(self, "start", tuple(float(v) for v in start))

    @classmethod
    def quick(cls) -> Config:
        """The ``--quick`` size: 200 trials."""
        return cls(n_trials=200)


def build_task(config: Config) -> tasks.TaskProblem:
    """The Sim 2 :class:`ofc_mj.tasks.TaskProblem` for ``config``."""
    s = common.POINT_MASS
    plant, model = common.load_linear_plant("two_masses_1d")
    T = config.horizon
    x1 = np.array(plant.x0, dtype=float)
    x1[np.asarray(plant.position_index)] = config.start
    task = tasks.Task(
        T,
        [tasks.difference(plant, T, 0, 1, 0.0)],
        r=s.r,
        stop=tasks.Stop(w_v=s.w_v, w_f=s.w_f),
        P=1,
    )
    noise = tasks.NoiseModel(s.sigma_u, s.sigma_s, motor="independent")
    return tasks.build(model, plant, task, noise, delay=s.delay, x1=x1)


def _metrics(final: np.ndarray) -> dict:
    p1, p2 = final[:, 0], final[:, 1]
    std1, std2 = float(p1.std(ddof=1)), float(p2.std(ddof=1))
    if not (std1 > 0 and std2 > 0):
        raise FloatingPointError(f"final positions do not vary (std {std1}, {std2})")
    out = {
        "final_std_p1_m": std1,
        "final_std_p2_m": std2,
        "final_std_difference_m": float((p1 - p2).std(ddof=1)),
        "final_corr_p1_p2": float(np.corrcoef(p1, p2)[0, 1]),
        "final_mean_p1_m": float(p1.mean()),
        "final_mean_p2_m": float(p2.mean()),
        "final_mean_difference_m": float((p1 - p2).mean()),
    }
    common.finite_or_raise("sim2 metrics", out.values())
    return out


def _verdict(m: dict) -> dict:
    """The claim's numbers and its two parts for one controller in one engine."""
    return {
        "final_std_p1_m": m["final_std_p1_m"],
        "final_std_p2_m": m["final_std_p2_m"],
        "final_std_difference_m": m["final_std_difference_m"],
        "final_corr_p1_p2": m["final_corr_p1_p2"],
        "difference_less_variable": bool(
            m["final_std_difference_m"] < min(m["final_std_p1_m"], m["final_std_p2_m"])
        ),
        "correlated": bool(m["final_corr_p1_p2"] > CORR_THRESHOLD),
    }


def _holds(values: dict) -> bool:
    return all(v["difference_less_variable"] and v["correlated"] for v in values.values())


def claims(metrics: dict, *, config: dict, expected_cost: float) -> list[Claim]:
    """The prediction, from the saved metrics (plain data), optimal and tracker side by side.

    The tracker's numbers are ``metrics[engine]["tracking"]``; a result saved
    without them (an older run) leaves the competitor untested.
    """
    values = {e: _verdict(m) for e, m in metrics.items()}
    if all("tracking" in m for m in metrics.values()):
        rival = {e: _verdict(m["tracking"]) for e, m in metrics.items()}
        rival_holds = _holds(rival)
    else:
        rival, rival_holds = {}, None
    return [
        Claim(
            id="difference_controlled",
            text=(
                "The controller controls the difference of the final positions, not the "
                "positions: std(p1 - p2) < std(p1) and std(p2), and corr(p1, p2) > "
                f"{CORR_THRESHOLD:g}, in every engine; a tracker of each mass's mean path "
                "does neither"
            ),
            holds=_holds(values),
            values={"corr_threshold": CORR_THRESHOLD, **values},
            kind="prediction",
            competitor=COMPETITOR,
            competitor_values=rival,
            competitor_holds=rival_holds,
        )
    ]


def science(config: Config, ctx: Context) -> Outcome:
    """Sim 2 (see the module docstring): solve, run the engines, final-position statistics."""
    tp = build_task(config)
    # the optimal controller and its competitor, on the same task with the same noise draws
    both = competitors.optimal_and_tracker(
        tp, n_points=config.tracking_points, iterations=config.tracking_iterations,
        n_trials=config.n_trials, seed=ctx.seed, engine=ctx.engine,
    )
    solution, trajs, fit, rival = both.solution, both.optimal, both.tracking, both.competitor
    fit_metrics = {
        "mean_path_gap_m": both.gap_m,
        "n_targets_per_mass": int(fit.steps.size),
    }
    pos = np.asarray(tp.plant.position_index)
    k = min(config.n_plotted, config.n_trials)
    metrics, data = {}, {}
    for e in ctx.engines:
        p = common.plant_states(tp, trajs[e])[..., pos]  # (N, T, 2)
        metrics[e] = _metrics(p[:, -1])
        data[f"final_{e}"] = p[:, -1]
        data[f"positions_{e}"] = p[:k]
        final = common.plant_states(tp, rival[e])[:, -1][:, pos]
        metrics[e]["tracking"] = {**_metrics(final), **fit_metrics}
        data[f"final_tracking_{e}"] = final
    data["time_s"] = np.arange(config.horizon) * tp.plant.model.opt.timestep
    data["start_m"] = np.array(config.start)
    first = metrics[ctx.engines[0]]
    rival_first = first["tracking"]
    notes = (
        f"Readings: T = {config.horizon} states (reading R5), P = 1 (w = 1/3, reading R9), "
        f"stopping "
        f"at T, independent motor noise per actuator, second-order filters, 4-step extra delay, "
        f"sigma_u = sigma_s = 0.4, r = 0.002. {config.n_trials} trials ({ctx.engines[0]}): "
        f"final std p1 {1e3 * first['final_std_p1_m']:.2f} mm, p2 "
        f"{1e3 * first['final_std_p2_m']:.2f} mm, "
        f"p1 - p2 {1e3 * first['final_std_difference_m']:.2f} mm, corr "
        f"{first['final_corr_p1_p2']:.2f} (claim: difference std below both, corr > "
        f"{CORR_THRESHOLD:g}); mean final positions {1e3 * first['final_mean_p1_m']:.2f} mm, "
        f"{1e3 * first['final_mean_p2_m']:.2f} mm. The tracker of each mass's mean path: "
        f"std p1 {1e3 * rival_first['final_std_p1_m']:.2f} mm, p2 "
        f"{1e3 * rival_first['final_std_p2_m']:.2f} mm, p1 - p2 "
        f"{1e3 * rival_first['final_std_difference_m']:.2f} mm, corr "
        f"{rival_first['final_corr_p1_p2']:.2f}. The notes give no numbers."
    )
    return Outcome(expected_cost=float(solution.cost), metrics=metrics, data=data, notes=notes)


def plot(result: SimResult) -> dict:
    """``{"sim2_two_masses": Figure}``, drawn from saved data.

    One row per engine: left, position traces of both masses for a subset of
    trials; right, final p1 against final p2 for all trials with the line p1 = p2,
    beside the competing tracker's (same noise draws).
    """
    engines = [e for e in ("linear", "mujoco") if f"final_{e}" in result.data]
    if not engines:
        raise ValueError("result.data has no final_<engine> arrays: not a sim2 result")
    t = np.asarray(result.data["time_s"], dtype=float)
    fig, axes = plotting.new_figure(
        len(engines), 2, figsize=(9.0, 3.9 * len(engines)), squeeze=False,
        gridspec_kw={"width_ratios": (1.5, 1.0)},
    )
    for i, e in enumerate(engines):
        final = np.asarray(result.data[f"final_{e}"])
        traces = np.asarray(result.data[f"positions_{e}"])
        m = result.metrics[e]
        label = plotting.ENGINE_LABEL.get(e, e)
        left, right = axes[i]
        for j, trace in enumerate(traces):
            left.plot(t, trace[:, 0], color="C0", lw=0.6, alpha=0.6,
                      label="mass 1" if j == 0 else None)
            left.plot(t, trace[:, 1], color="C1", lw=0.6, alpha=0.6,
                      label="mass 2" if j == 0 else None)
        left.set_xlabel("time (s)")
        left.set_ylabel("position (m)")
        left.set_title(f"{label}: {len(traces)} of {len(final)} trials")
        left.legend(loc="upper right")

        right.scatter(final[:, 0], final[:, 1], s=4, color="C0", alpha=0.5, lw=0,
                      label="optimal: final (p1, p2)", zorder=2)
        rival = result.data.get(f"final_tracking_{e}")
        title = ""
        if rival is not None and "tracking" in m:
            tm = m["tracking"]
            right.scatter(rival[:, 0], rival[:, 1], s=4, color="C2", alpha=0.5, lw=0,
                          label="tracker's final (p1, p2)", zorder=1)
            title = (f"\ntracker: SD p1 {1e3 * tm['final_std_p1_m']:.1f}, p2 "
                     f"{1e3 * tm['final_std_p2_m']:.1f} mm,\np1 - p2 "
                     f"{1e3 * tm['final_std_difference_m']:.1f} mm; "
                     f"corr {tm['final_corr_p1_p2']:.2f}")
        right.axline((0.0, 0.0), slope=1.0, color="C1", lw=1.2, label="p1 = p2")
        centre = final.mean(axis=0)
        half = 4.0 * max(m["final_std_p1_m"], m["final_std_p2_m"])
        right.set_xlim(centre[0] - half, centre[0] + half)
        right.set_ylim(centre[1] - half, centre[1] + half)
        right.set_aspect("equal", adjustable="box")
        right.set_xlabel("final p1 (m)")
        right.set_ylabel("final p2 (m)")
        right.set_title(
            f"optimal: SD p1 {1e3 * m['final_std_p1_m']:.1f} mm, "
            f"p2 {1e3 * m['final_std_p2_m']:.1f} mm,\n"
            f"p1 - p2 {1e3 * m['final_std_difference_m']:.1f} mm; "
            f"corr {m['final_corr_p1_p2']:.2f}" + title
        )
        right.legend(loc="upper left")
    label = plotting.engines_label(engines, ("top", "bottom"))
    plotting.engine_note(fig, label, extra=f"seed {result.seed}")
    return {"sim2_two_masses": fig}


def scene(config, *, seed, n_trials: int) -> Scene:
    """The two masses of each trial joined by a line: vertical at the end (p1 = p2)."""
    n_trials = check_trials(n_trials)
    tp = build_task(config)
    qpos = mujoco_qpos(tp, n_trials=n_trials, seed=seed)
    model = tp.plant.model
    rows = [model.body_pos[mujoco_body(model, b)] for b in ("mass_1", "mass_2")]
    markers = tuple(
        Marker("sphere", row + [x0, 0.0, 0.0], 0.006, START, label=f"start p{i + 1}")
        for i, (row, x0) in enumerate(zip(rows, config.start, strict=True))
    )
    return Scene(plant=tp.plant, qpos=qpos, markers=markers, links=(("mass_1", "mass_2"),),
                 title=f"Sim 2: two masses must end together (p1 = p2), {n_trials} trials")


SPEC = SimSpec(
    name="sim2",
    title="Two masses that must meet",
    description="Two 1D masses that must end together: the difference is controlled, not positions",
    config=Config,
    science=science,
    claims=claims,
    plot=plot,
    scene=scene,
)
run = SPEC.run
