r"""arm_reach: centre-out reaches of a two-link arm, torque-driven and muscle-driven.

The experiments that made optimal feedback control a theory of motor coordination are
reaches of a real arm: hinge joints whose inertia changes with posture, muscles whose
force depends on length and velocity, activations that cannot go below zero.  Here both
packaged arms (:func:`ofc_mj.mjcf.packaged`) reach from the start posture (shoulder
45 deg, elbow 90 deg) to 8 targets on a circle of 10 cm around the hand:

* ``torque``: ``two_link_arm``, the arm of Li & Todorov (2004) with joint torques through
  40 ms filters;
* ``muscle``: ``two_link_arm_muscles``, the same segments moved by six muscles on spatial
  tendons wrapping around the joints (MuJoCo's force-length-velocity curves and activation
  dynamics, commands in [0, 1]; parameters and sources in its XML).

Each reach is planned with :func:`ofc_mj.ilqg` (iterative local Kalman-LQG along the
MuJoCo mean path) and executed in both engines, MuJoCo and the local linear model, with
the same noise draws (:func:`ofc_mj.gap.measure`); the competitor runs on the same draws.

Readings taken (the issue gives none of these numbers):

* Movement time 0.5 s (measured 10 cm reaches last 0.4-0.6 s), then a hold of 0.1 s:
  the hand at the target and stopped at 0.5 s (the stopping term of
  :mod:`ofc_mj.reaching`, ``W_V`` = 0.3 s), and at the target again at 0.6 s.  The sweep
  keeps the 0.5 s for every distance (faster movements further: more nonlinearity).
* Noise and effort: :mod:`ofc_mj.reaching`'s defaults (``sigma_u`` = ``sigma_s`` = 0.4,
  multiplicative on each command; the sensors are the joint angles and velocities and
  the actuator forces, the muscle arm's six muscle forces), dimensionless effort 0.002
  (``r = W d^2`` with each control scaled by the one that alone makes the reach), no
  extra sensory delay.
* The speed and paths are those of the hand site; the curvature, speed peaks and
  endpoint covariance are read at the movement's end (0.5 s), the hold accuracy at 0.6 s.

The competitor (:func:`ofc_mj.sims.arm_reach_model.tracking_task`): a controller that
tracks the minimum-jerk interpolation *in joint space* from the start posture to the
target posture, solved by the same iLQG on the same body, noise and effort.  It is the
classic rival of hand-space planning (joint-interpolation models predict curved hand
paths, Hollerbach & Atkeson 1987), and it is the right rival here because it shares
everything with the optimal controller except the objective: the paths and the
variability that differ come from what is optimised, not from the body or the noise.

The gap sweep: one direction (``sweep_direction_deg``, 0: to the right), distances 5,
10, 20 and 30 cm, the iterative controller against the single linearisation at the
start posture (:func:`ofc_mj.gap.measure_single`: today's linear pipeline executed in
MuJoCo), each with its own local prediction's gap (endpoint mean and covariance, cost),
with standard errors.

Metrics: ``metrics[engine][arm]["optimal" | "tracking"]`` hold per-direction lists (in
the order of ``directions_deg``) of the statistics of
:func:`ofc_mj.sims.arm_reach_model.path_statistics`; ``metrics["controllers"][arm]``
the iLQG runs (iterations, convergence, expected cost, command range, saturated
fraction); ``metrics["sweep"][arm]`` the sweep.  Every (arm, direction) and every
(arm, distance) is an executor piece with its own seed
``ctx.seed_for(arm, "dir", direction)`` / ``ctx.seed_for(arm, "sweep", distance)``.
The claims are in :mod:`ofc_mj.sims.arm_reach_claims`, the figures in
:mod:`ofc_mj.sims.arm_reach_plot`.

What the paper size (seed 0) finds, and the prediction that fails.  Both arms reach every
target within 2 mm; the mean hand paths are straight (largest curvature 0.020 torque,
0.023 muscle; the joint interpolation's 0.040 and 0.038: it meets the 0.1 bound too, so
``straight_paths`` is no evidence, while ``straighter_than_joint_interpolation`` tells the
two apart, mean curvature 0.010 / 0.014 against 0.027 / 0.024); the speed profiles are
single-peaked with the peak at 0.47-0.53 of the movement for both controllers (no
evidence: minimum-jerk interpolation is bell-shaped by construction).
``variability_follows_mobility`` fails (``SPEC.known_failures``): the endpoint covariance's
major axis is on average 36 deg (torque) and 35 deg (muscle) from the mobility ellipse's,
above the 30 deg bound, and the tracker's is no closer to it (29 and 31 deg).  Per
direction the angle ranges from 0 to 83 deg: the optimal controller's endpoint scatter is
elongated along the movement instead (mean angle to the movement's direction 21 deg
torque, 28 deg muscle, reported as ``cov_vs_movement_deg``; the tracker's 36 and 38 deg),
the pattern of Gordon et al. (1994), so the arm's inertia does not set the shape of its
variability here.  The sweep: one linearisation at the start costs 1.2 to 11 times the
iterative controller's cost in MuJoCo from 5 to 30 cm on the torque arm and 6.8 to 19
times on the muscle arm, while its own prediction of its cost is off by +21 % to +940 %
(torque) and +2100 % to +5200 % (muscle); the re-linearised prediction stays within 10 %.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ofc_mj import reaching, validation
from ofc_mj.executors import Piece
from ofc_mj.scene import START, TARGET_REGION, Marker, Scene, check_trials
from ofc_mj.sims.arm_reach_claims import TARGET_TOLERANCE_M, claims
from ofc_mj.sims.arm_reach_model import ARMS, run_reach, run_sweep
from ofc_mj.sims.arm_reach_plot import plot
from ofc_mj.sims.framework import Context, Outcome, PaperRow, SimSpec

__all__ = ["SPEC", "Config", "run", "science"]

_STATS = ("curvature", "speed_peaks", "peak_speed_m_s", "peak_time_fraction",
          "endpoint_error_m", "hold_endpoint_error_m", "endpoint_sd_m", "endpoint_cov_m2",
          "cov_angle_deg", "cov_elongation", "mobility_angle_deg", "mobility_elongation",
          "cov_vs_mobility_deg", "cov_vs_movement_deg", "reach_cost")
_RUN = ("iterations", "converged", "expected_cost", "u_min", "u_max", "saturated_fraction")


@dataclasses.dataclass(frozen=True)
class Config:
    """arm_reach parameters (paper size).

    Attributes:
      arms: which arms reach (``"torque"``, ``"muscle"``).
      directions_deg: the target directions around the start hand position (deg).
      distance_m: the targets' distance (m).
      movement_s, hold_s: movement time and hold period (s; readings, module docstring).
      sigma_u, sigma_s: motor and sensory noise.
      effort: the dimensionless effort weight (:mod:`ofc_mj.reaching`).
      n_trials: Monte Carlo trials per direction and controller (>= 2).
      keep_trials: trials per direction whose paths are kept for the figures.
      sweep_arms: the arms of the gap sweep (empty: no sweep).
      sweep_direction_deg: its direction (deg); sweep_distances_m: its distances (m).
      sweep_trials: Monte Carlo trials per distance and pipeline.
      tol, max_iter: iLQG's relative cost tolerance and most updates.
    """

    arms: tuple[str, ...] = ("torque", "muscle")
    directions_deg: tuple[float, ...] = (0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0)
    distance_m: float = 0.10
    movement_s: float = 0.5
    hold_s: float = 0.1
    sigma_u: float = reaching.SIGMA_U
    sigma_s: float = reaching.SIGMA_S
    effort: float = reaching.EFFORT
    n_trials: int = 200
    keep_trials: int = 10
    sweep_arms: tuple[str, ...] = ("torque", "muscle")
    sweep_direction_deg: float = 0.0
    sweep_distances_m: tuple[float, ...] = (0.05, 0.10, 0.20, 0.30)
    sweep_trials: int = 200
    tol: float = 1e-4
    max_iter: int = 50

    def __post_init__(self):
        for name in ("arms", "sweep_arms"):
            arms = tuple(getattr(self, name))
            for a in arms:
                validation.choice(f"{name} entry", a, tuple(ARMS))
            object.__setattr__(self, name, arms)
        if not self.arms:
            raise ValueError("arms must name at least one arm, got none")
        dirs = tuple(validation.real("directions_deg entry", d) for d in self.directions_deg)
        if not dirs:
            raise ValueError("directions_deg must hold at least one direction, got none")
        object.__setattr__(self, "directions_deg", dirs)
        dists = tuple(validation.real("sweep_distances_m entry", d, low=0.0, low_open=True,
                                      high=0.35) for d in self.sweep_distances_m)
        object.__setattr__(self, "sweep_distances_m", dists)
        validation.real("distance_m", self.distance_m, low=0.0, low_open=True, high=0.35)
        validation.real("movement_s", self.movement_s, low=0.05)
        validation.real("hold_s", self.hold_s, low=0.0)
        validation.real("sigma_u", self.sigma_u, low=0.0)
        validation.real("sigma_s", self.sigma_s, low=0.0)
        validation.real("effort", self.effort, low=0.0, low_open=True)
        validation.real("sweep_direction_deg", self.sweep_direction_deg)
        validation.integer("n_trials", self.n_trials, low=2)
        validation.integer("keep_trials", self.keep_trials, low=1)
        validation.integer("sweep_trials", self.sweep_trials, low=2)
        validation.real("tol", self.tol, low=0.0, low_open=True)
        validation.integer("max_iter", self.max_iter, low=1)

    @classmethod
    def quick(cls) -> Config:
        """A few seconds: 2 directions, 12 trials, iLQG stopped after 3 updates, the sweep
        at 5 and 30 cm on the torque arm only."""
        return cls(directions_deg=(45.0, 225.0), n_trials=12, keep_trials=4,
                   sweep_arms=("torque",), sweep_distances_m=(0.05, 0.30), sweep_trials=12,
                   max_iter=3)


def _options(config: Config) -> dict[str, Any]:
    return {"movement_s": config.movement_s, "hold_s": config.hold_s,
            "sigma_u": config.sigma_u, "sigma_s": config.sigma_s, "effort": config.effort,
            "tol": config.tol, "max_iter": config.max_iter}


def _reach_piece(config: Config, arm: str, direction: float, seed: int) -> dict[str, Any]:
    return run_reach(arm, direction, distance_m=config.distance_m, n_trials=config.n_trials,
                     seed=seed, keep_trials=config.keep_trials, **_options(config))


def _sweep_piece(config: Config, arm: str, distance: float, seed: int) -> dict[str, Any]:
    return run_sweep(arm, config.sweep_direction_deg, distance, n_trials=config.sweep_trials,
                     seed=seed, **_options(config))


def _pieces(config: Config, ctx: Context) -> list[Piece]:
    pieces = [Piece(f"{arm}:dir={d:g}", _reach_piece,
                    (config, arm, d, ctx.seed_for(arm, "dir", f"{d:g}")))
              for arm in config.arms for d in config.directions_deg]
    if "mujoco" in ctx.engines:
        pieces += [Piece(f"{arm}:sweep={d:g}", _sweep_piece,
                         (config, arm, d, ctx.seed_for(arm, "sweep", f"{d:g}")))
                   for arm in config.sweep_arms for d in config.sweep_distances_m]
    return pieces


def _engine_metrics(config: Config, out: dict, engine: str) -> dict[str, Any]:
    metrics: dict[str, Any] = {}
    for arm in config.arms:
        runs = [out[f"{arm}:dir={d:g}"]["metrics"] for d in config.directions_deg]
        metrics[arm] = {
            c: {k: [r[c][engine][k] for r in runs] for k in _STATS}
            for c in ("optimal", "tracking")
        }
        for c in ("optimal", "tracking"):
            m = metrics[arm][c]
            m["mean_curvature"] = float(np.mean(m["curvature"]))
            m["max_curvature"] = float(np.max(m["curvature"]))
            m["mean_cov_vs_mobility_deg"] = float(np.mean(m["cov_vs_mobility_deg"]))
            m["mean_cov_vs_movement_deg"] = float(np.mean(m["cov_vs_movement_deg"]))
    return metrics


def _sweep_metrics(config: Config, out: dict) -> dict[str, Any]:
    sweep: dict[str, Any] = {}
    keys = ("cost_predicted", "cost_mujoco", "cost_mujoco_se", "endpoint_error_m",
            "saturated_fraction")
    errs = ("endpoint_mean_error_m", "endpoint_cov_rel_error", "cost_rel_error")
    for arm in config.sweep_arms:
        runs = [out[f"{arm}:sweep={d:g}"] for d in config.sweep_distances_m]
        sweep[arm] = {"distances_m": list(config.sweep_distances_m)}
        for c in ("ilqg", "single"):
            s = {k: [r[c][k] for r in runs] for k in keys}
            for e in errs:
                s[e] = [r[c]["errors"][e] for r in runs]
                s[f"{e}_se"] = [r[c]["errors"][f"{e}_se"] for r in runs]
            sweep[arm][c] = s
        sweep[arm]["ilqg"]["converged"] = [r["ilqg"]["converged"] for r in runs]
        sweep[arm]["cost_ratio_single_over_ilqg"] = [
            r["single"]["cost_mujoco"] / r["ilqg"]["cost_mujoco"] for r in runs]
    return sweep


def _data(config: Config, out: dict, sweep: dict) -> dict[str, np.ndarray]:
    from ofc_mj.sims.arm_reach_model import plant

    data: dict[str, np.ndarray] = {
        "dt": np.array(plant(config.arms[0]).dt), "movement_s": np.array(config.movement_s),
        "directions_deg": np.array(config.directions_deg)}
    for arm in config.arms:
        runs = [out[f"{arm}:dir={d:g}"]["arrays"] for d in config.directions_deg]
        for key in runs[0]:
            data[f"{arm}_{key}"] = np.stack([r[key] for r in runs])
        data[f"{arm}_start"] = data[f"{arm}_start"][0]
    for arm, s in sweep.items():
        data[f"sweep_{arm}_distances_m"] = np.array(s["distances_m"])
        for c in ("ilqg", "single"):
            for k in ("cost_predicted", "cost_mujoco", "cost_mujoco_se", "cost_rel_error",
                      "cost_rel_error_se", "endpoint_mean_error_m", "endpoint_mean_error_m_se",
                      "endpoint_cov_rel_error", "endpoint_cov_rel_error_se"):
                data[f"sweep_{arm}_{c}_{k}"] = np.array(s[c][k])
    return data


def science(config: Config, ctx: Context) -> Outcome:
    """Both arms, every direction, both controllers and engines; the gap sweep."""
    out = ctx.run_pieces(_pieces(config, ctx))
    metrics: dict[str, Any] = {e: _engine_metrics(config, out, e) for e in ctx.engines}
    metrics["directions_deg"] = list(config.directions_deg)
    metrics["controllers"] = {
        arm: {c: {k: [out[f"{arm}:dir={d:g}"]["metrics"][c][k] for d in config.directions_deg]
                  for k in _RUN} for c in ("optimal", "tracking")}
        for arm in config.arms
    }
    sweep = _sweep_metrics(config, out) if "mujoco" in ctx.engines else {}
    if sweep:
        metrics["sweep"] = sweep
    expected = {f"{arm}:dir={d:g}": float(out[f"{arm}:dir={d:g}"]["metrics"]["optimal"][
        "expected_cost"]) for arm in config.arms for d in config.directions_deg}
    notes = (f"{len(config.directions_deg)} directions at {100 * config.distance_m:g} cm, "
             f"movement {config.movement_s:g} s + hold {config.hold_s:g} s (readings); "
             "competitor: minimum-jerk joint interpolation tracked by iLQG on the same body "
             "and noise draws")
    return Outcome(expected_cost=expected, metrics=metrics, data=_data(config, out, sweep),
                   notes=notes)


def scene(config: Config, *, seed: Any, n_trials: int) -> Scene:
    """The muscle arm (else the first arm) reaching to every target, trials overlaid.

    The scene shows the muscle arm whenever ``config.arms`` has it (the point of
    the scene: its six muscles, the spatial tendons, are drawn in every trial and
    coloured frame by frame by their activation in that MuJoCo run, pale for 0,
    red for the largest (``Scene.tendon_activation``; the colour scale ends at
    :func:`ofc_mj.scene.activation_ceiling` of the activations, about 0.05 at the
    paper's effort, and the legend says so); the torque arm, shown only when the
    config has no muscle arm, has no tendons to colour.
    """
    from ofc_mj import physics
    from ofc_mj.scene import activation_ceiling, tendon_activation
    from ofc_mj.sims.arm_reach_model import (
        _solve,
        plant,
        reach_task,
        start_hand,
        target_point,
    )
    from ofc_mj.tasks import NoiseModel

    n_trials = check_trials(n_trials)
    arm = "muscle" if "muscle" in config.arms else config.arms[0]
    p = plant(arm)
    nd = len(config.directions_deg)
    counts = [n_trials // nd + (i < n_trials % nd) for i in range(nd)]
    rng = np.random.default_rng(seed)
    qpos, act, markers = [], [], []
    for d, k in zip(config.directions_deg, counts, strict=True):
        target = target_point(p, d, config.distance_m)
        markers.append(Marker("sphere", [*target, 0.0], TARGET_TOLERANCE_M, TARGET_REGION,
                              label="targets" if not markers else ""))
        if k == 0:
            continue
        task, weights, _ = reach_task(p, target, movement_s=config.movement_s,
                                      hold_s=config.hold_s, effort=config.effort)
        res = _solve(p, task, NoiseModel(config.sigma_u, config.sigma_s), weights,
                     tol=config.tol, max_iter=config.max_iter)
        traj = physics.run(res, n_trials=k, rng=rng)
        xp = res.task_problem.plant_states(traj.x)
        qpos.append(xp[..., : p.model.nq])
        act.append(tendon_activation(p.model, xp[..., 2 * p.model.nv :]))
    markers.append(Marker("sphere", [*start_hand(p), 0.0], 0.006, START, label="start"))
    act = np.concatenate(act) if arm == "muscle" else None
    return Scene(plant=p, qpos=np.concatenate(qpos), markers=tuple(markers),
                 tendon_activation=act,
                 tendon_activation_max=1.0 if act is None else activation_ceiling(act),
                 title=f"arm_reach: {arm} arm, {nd} targets at "
                       f"{100 * config.distance_m:g} cm, {n_trials} trials",
                 trail_bodies=("forearm",))


_PAPER = (
    ("hand path curvature (largest deviation / reach length), torque arm", "nearly straight",
     r"^torque\.optimal\.max_curvature$", "Morasso 1981; Flash & Hogan 1985"),
    ("hand path curvature (largest deviation / reach length), muscle arm", "nearly straight",
     r"^muscle\.optimal\.max_curvature$", "Li & Todorov 2004 (iLQG reproduces it)"),
)

SPEC = SimSpec(
    name="arm_reach",
    weight=6.5,
    title="Centre-out reaches of a two-link arm, torque- and muscle-driven",
    description="8 targets at 10 cm, iLQG in MuJoCo vs minimum-jerk joint tracking; the gap "
                "of one linearisation over 5-30 cm",
    config=Config,
    science=science,
    claims=claims,
    plot=plot,
    scene=scene,
    paper=tuple(PaperRow(quantity=q, paper=v, key=k, source=s) for q, v, k, s in _PAPER),
    exact_linear=False,
    known_failures=("variability_follows_mobility",),
)
run = SPEC.run
