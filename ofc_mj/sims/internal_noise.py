r"""Internal noise: Todorov's fixed point against the best linear gains (:func:`ofc_mj.refine`).

The task is the README's via-point reach: the notes' 2D point mass, first-order force
filter (``tau = 40`` ms), ``T = 60`` states, through ``(0.1, 0.1)`` m at ``T/2`` to
``(0.2, 0)`` m at ``T``, stopping, ``r = 0.002``, ``sigma_u = sigma_s = 0.4``, no extra
delay, the targets carried in the state (``encoding="state"``, ``n = 10``).  Internal
estimation noise is added to every entry of the estimate::

    xhat_{t+1} = A xhat + B u + K (y - H xhat) + E0 eta,
    E0 = level * sigma_s * diag(s_i),

with ``s_i`` the notes' sensory scales of the entry's kind (0.01 m for positions and
targets, 0.1 m/s for velocities, 1 N for forces: ``1 N / force_gain`` for the filter's
activation): ``level = 1`` is internal noise per step as large as the sensory noise.

For each level of :attr:`Config.levels`, :func:`ofc_mj.solve` gives Todorov's fixed
point ``(L, K)`` and :func:`ofc_mj.refine` the gains that minimise the exact expected
cost from there.  Measured: both controllers' exact expected costs; their Monte Carlo
costs in each engine under the same noise draws (common random numbers, so the paired
difference has a small standard error); the estimate's bias, as the slope of
``E[x | xhat]`` in ``xhat`` for the x position at the via point,

.. math:: \beta = \mathrm{Cov}(p_x, \hat p_x) / \mathrm{Var}(\hat p_x)

(1 when ``E[x | xhat] = xhat``; exact from :func:`ofc_mj.refine.joint_moments`, and
from the trials); and how the gains differ (relative Frobenius distance of ``L`` and
of ``K``, the largest filter gain).

Claims (thresholds argued, never tuned):

* ``refined_cost_lower`` (prediction; competitor ``solve``): at every level above 0
  refine's exact cost is below solve's by more than rounding (:data:`ZERO_RTOL`), the
  relative improvement grows with the level (strictly, in exact costs), and at the
  largest level the paired Monte Carlo difference exceeds :data:`Z_THRESHOLD` standard
  errors in every engine (a one-sided false alarm once in 30 000).  ``solve`` is the
  competitor: its gains are the claim's reference, and its own improvement over
  itself is zero at every level.
* ``no_improvement_without_internal_noise`` (check): at level 0 the relative
  improvement is at most :data:`ZERO_RTOL` (the fixed point is then stationary:
  refine returns solve's gains unchanged); the two moment recursions agree to about
  1e-14 of the cost, so 1e-12 is rounding.
* ``expected_costs_match_monte_carlo`` (check): both controllers' Monte Carlo costs lie
  within :data:`Z_THRESHOLD` standard errors of their exact costs at every level and
  in every engine (about 12 independent two-sided tests: a false alarm once in 1300).

``Config.quick()`` runs 200 trials (paper: 1000) at the same levels.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ofc_mj import plotting, tasks, validation
from ofc_mj.controller import solve
from ofc_mj.evaluate import evaluate
from ofc_mj.executors import Piece
from ofc_mj.refine import ROUNDING, joint_moments, refine
from ofc_mj.sims import common
from ofc_mj.sims.base import Claim, SimResult
from ofc_mj.sims.framework import Context, Outcome, SimSpec

__all__ = ["SPEC", "Config", "build_task", "claims", "internal_noise_matrix", "plot", "run",
           "science"]

#: The notes' sensory scales (section 2) per kind of state entry: m, m/s, N.
SCALES = {"position": 0.01, "velocity": 0.1, "force": 1.0}
#: Monte Carlo thresholds of the claims, in standard errors.
Z_THRESHOLD = 4.0
#: Relative improvements up to this are rounding (refine's own threshold).
ZERO_RTOL = ROUNDING
#: The effort weight, sensory and motor noise of the README's via-point task.
R_EFFORT, SIGMA = 0.002, 0.4


@dataclasses.dataclass(frozen=True)
class Config:
    """Parameters (paper defaults).

    Attributes:
      n_trials: Monte Carlo trials per level and controller (>= 2).
      levels: internal noise levels, in units of the sensory noise (increasing, >= 0).
      horizon: T, the number of states (the via point at T // 2).
      via, end: the via point and the end point (m).
      tol: refine's tolerance (relative decrease per iteration).
    """

    n_trials: int = 1000
    levels: tuple[float, ...] = (0.0, 0.1, 0.25, 0.5, 1.0, 2.0)
    horizon: int = 60
    via: tuple[float, float] = (0.1, 0.1)
    end: tuple[float, float] = (0.2, 0.0)
    tol: float = 1e-6

    def __post_init__(self):
        validation.integer("n_trials", self.n_trials, low=2)
        validation.integer("horizon", self.horizon, low=4)
        levels = validation.array("levels", self.levels, ndim=1)
        if levels.size < 1 or np.any(levels < 0) or np.any(np.diff(levels) <= 0):
            raise ValueError(f"levels must be increasing and >= 0, got {tuple(levels)}")
        object.__setattr__(self, "levels", tuple(float(v) for v in levels))
        for name in ("via", "end"):
            object.__setattr__(self, name,
                               tuple(float(v) for v in validation.vector(name, getattr(self,
                                                                                        name), 2)))
        object.__setattr__(self, "tol", validation.real("tol", self.tol, low=0.0,
                                                        low_open=True))

    @classmethod
    def quick(cls) -> Config:
        """The ``--quick`` size: 200 trials."""
        return cls(n_trials=200)


def internal_noise_matrix(tp: tasks.TaskProblem, level: float) -> np.ndarray:
    """``E0 = level sigma_s diag(s_i)`` (n, n) for the task's state (module docstring)."""
    plant = tp.plant
    s = np.full(tp.problem.n, SCALES["position"])  # targets: positions
    s[np.asarray(plant.velocity_index)] = SCALES["velocity"]
    force = np.asarray(plant.force_index)
    s[force] = SCALES["force"] / np.asarray(plant.force_gain, dtype=float)
    return np.diag(level * SIGMA * s)


def build_task(config: Config, level: float) -> tasks.TaskProblem:
    """The via-point task with internal noise ``level`` (module docstring)."""
    plant, model = common.load_linear_plant("point_mass_2d", filter_order=1)
    T = config.horizon
    task = tasks.Task(T, [tasks.point(plant, T // 2, config.via), tasks.point(plant, T,
                                                                               config.end)],
                      r=R_EFFORT)
    tp = tasks.build(model, plant, task, tasks.NoiseModel(SIGMA, SIGMA), delay=0,
                     encoding="state")
    problem = dataclasses.replace(tp.problem, E0=internal_noise_matrix(tp, level))
    return dataclasses.replace(tp, problem=problem, base=problem)


# ------------------------------------------------------------------------------ science
def _slope(x: np.ndarray, xhat: np.ndarray) -> float:
    """The regression slope of x on xhat over trials."""
    c = np.cov(x, xhat)
    return float(c[0, 1] / c[1, 1])


def _exact_slope(problem, gains, step: int) -> float:
    Z = joint_moments(problem, gains.L, gains.K)[step]
    mu = gains.x_mean[step, 0]
    n = problem.n
    return float((Z[0, n] - mu * mu) / (Z[n, n] - mu * mu))


def _paired(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float]:
    """Mean and standard error of ``a - b`` over trials, and their ratio (0 for 0/0)."""
    d = np.asarray(a) - np.asarray(b)
    mean, sem = float(d.mean()), float(d.std(ddof=1) / np.sqrt(d.size))
    return mean, sem, (mean / sem if sem > 0 else 0.0)


def level_piece(config: Config, level: float, seed: int, engine: str) -> dict:
    """One level (an executor piece): both controllers, exact and in the engines."""
    tp = build_task(config, level)
    pr = tp.problem
    sol = solve(pr)
    ref = refine(pr, sol, tol=config.tol)
    step = config.horizon // 2 - 1  # the via point, x_{T/2}
    exact = {
        "cost_solve": float(evaluate(pr, sol.L, sol.K).cost),
        "cost_refine": ref.cost,
        "relative_improvement": ref.relative_change,
        "refine_iterations": ref.iterations,
        "refine_converged": ref.converged,
        "bias_slope_solve": _exact_slope(pr, sol, step),
        "bias_slope_refine": _exact_slope(pr, ref, step),
        "gain_change_L": float(np.linalg.norm(ref.L - sol.L) / np.linalg.norm(sol.L)),
        "gain_change_K": float(np.linalg.norm(ref.K - sol.K) / np.linalg.norm(sol.K)),
        "max_abs_K_solve": float(np.abs(sol.K).max()),
        "max_abs_K_refine": float(np.abs(ref.K).max()),
    }
    runs = {who: common.run_engines(tp, g, n_trials=config.n_trials, seed=seed, engine=engine)
            for who, g in (("solve", sol), ("refine", ref))}
    engines = {}
    for e in runs["solve"]:
        s, r = runs["solve"][e], runs["refine"][e]
        diff, diff_sem, z = _paired(s.cost, r.cost)
        engines[e] = {
            "cost_solve_mc": s.cost_mean, "cost_solve_sem": s.cost_sem,
            "cost_refine_mc": r.cost_mean, "cost_refine_sem": r.cost_sem,
            "paired_difference": diff, "paired_difference_sem": diff_sem, "paired_z": z,
            "bias_slope_solve": _slope(s.x[:, step, 0], s.xhat[:, step, 0]),
            "bias_slope_refine": _slope(r.x[:, step, 0], r.xhat[:, step, 0]),
        }
    gains = {"L_solve": sol.L, "K_solve": sol.K, "L_refine": ref.L, "K_refine": ref.K}
    return {"exact": exact, "engines": engines, "gains": gains}


def _columns(rows: list[dict]) -> dict:
    """A list of dicts to a dict of lists (one entry per level)."""
    return {k: [row[k] for row in rows] for k in rows[0]}


def science(config: Config, ctx: Context) -> Outcome:
    """Every level (module docstring), each an executor piece with its own seed."""
    pieces = [Piece(f"level={level:g}", level_piece,
                    (config, level, ctx.seed_for("level", i), ctx.engine))
              for i, level in enumerate(config.levels)]
    out = list(ctx.run_pieces(pieces).values())
    levels = list(config.levels)
    exact = {"levels": levels} | _columns([o["exact"] for o in out])
    metrics = {e: {"levels": levels} | _columns([o["engines"][e] for o in out])
               for e in ctx.engines}
    metrics["exact"] = exact
    data = {"levels": np.array(levels)}
    for k in ("cost_solve", "cost_refine", "relative_improvement", "bias_slope_solve",
              "bias_slope_refine"):
        data[k] = np.array(exact[k])
    for e in ctx.engines:
        for k, v in metrics[e].items():
            if k != "levels":
                data[f"{k}_{e}"] = np.array(v)
    for k, v in out[-1]["gains"].items():
        data[k] = v
    return Outcome(expected_cost={"solve": exact["cost_solve"], "refine": exact["cost_refine"]},
                   metrics=metrics, data=data, notes=_notes(config, exact))


def _notes(config: Config, exact: dict) -> str:
    rows = ", ".join(f"{lv:g}: {100 * imp:.2f} %" for lv, imp in
                     zip(config.levels, exact["relative_improvement"], strict=True))
    return (f"README via-point task, first-order filter, T = {config.horizon}, internal noise "
            "on every entry of the estimate in units of the sensory noise. Refined cost "
            f"below solve's by (level: relative improvement) {rows}. Bias slope of "
            f"E[x | xhat] at the via point, largest level: solve "
            f"{exact['bias_slope_solve'][-1]:.3f}, refine {exact['bias_slope_refine'][-1]:.3f}.")


# ------------------------------------------------------------------------------ claims
def claims(metrics: dict, *, config: dict, expected_cost) -> list[Claim]:
    """The claims (module docstring), from the saved metrics (plain data)."""
    ex = metrics["exact"]
    levels, imp = ex["levels"], ex["relative_improvement"]
    engines = [e for e in ("linear", "mujoco") if e in metrics]
    positive = [i for i, lv in enumerate(levels) if lv > 0]
    z_top = {e: metrics[e]["paired_z"][-1] for e in engines}
    lower = all(imp[i] > ZERO_RTOL for i in positive)
    growing = all(b > a for a, b in zip(imp, imp[1:], strict=False))
    testable = len(positive) >= 2 and bool(engines)
    zero = [i for i, lv in enumerate(levels) if lv == 0]
    mc = {e: _mc_agreement(metrics[e], ex) for e in engines}
    return [
        Claim(
            id="refined_cost_lower",
            text=("refine's gains cost less than solve's at every internal noise level above 0 "
                  f"(by more than {ZERO_RTOL:g} relative), increasingly with the level (exact "
                  "costs), and at the largest level the paired Monte Carlo difference exceeds "
                  f"{Z_THRESHOLD:g} standard errors in every engine"),
            holds=(lower and growing and all(z > Z_THRESHOLD for z in z_top.values()))
            if testable else None,
            reason="" if testable else "needs two levels above 0 and an engine",
            values={"levels": levels, "relative_improvement": imp, "lower": lower,
                    "growing": growing, "paired_z_largest_level": z_top,
                    "threshold_z": Z_THRESHOLD},
            kind="prediction",
            competitor="solve",
            competitor_values={"levels": levels, "relative_improvement": [0.0] * len(levels),
                               "expected_cost": ex["cost_solve"]},
            competitor_holds=all(0.0 > ZERO_RTOL for _ in positive) if testable else None,
        ),
        Claim(
            id="no_improvement_without_internal_noise",
            text=("without internal noise solve's gains are stationary for the exact cost: "
                  f"refine improves them by at most {ZERO_RTOL:g} relative (rounding)"),
            holds=(imp[zero[0]] <= ZERO_RTOL) if zero else None,
            reason="" if zero else "level 0 is not among the levels",
            values={"relative_improvement": imp[zero[0]] if zero else None,
                    "threshold": ZERO_RTOL},
        ),
        Claim(
            id="expected_costs_match_monte_carlo",
            text=("both controllers' Monte Carlo costs lie within "
                  f"{Z_THRESHOLD:g} standard errors of their exact costs at every level, in "
                  "every engine"),
            holds=all(v["holds"] for v in mc.values()) if engines else None,
            reason="" if engines else "no engine ran",
            values={"threshold_z": Z_THRESHOLD, **mc},
        ),
    ]


def _mc_agreement(m: dict, ex: dict) -> dict:
    z = {who: [(mc - x) / se for mc, se, x in zip(m[f"cost_{who}_mc"], m[f"cost_{who}_sem"],
                                                  ex[f"cost_{who}"], strict=True)]
         for who in ("solve", "refine")}
    worst = max(abs(v) for zs in z.values() for v in zs)
    return {"z_solve": z["solve"], "z_refine": z["refine"], "largest_abs_z": worst,
            "holds": worst < Z_THRESHOLD}


# ------------------------------------------------------------------------------ figures
def plot(result: SimResult) -> dict:
    """Costs, bias and gains (drawn from ``result.data``)."""
    d = result.data
    if "levels" not in d:
        raise ValueError("result.data has no 'levels': not an internal_noise result")
    engines = [e for e in ("linear", "mujoco") if f"cost_solve_mc_{e}" in d]
    lv = np.asarray(d["levels"])
    figs = {}
    fig, (ax, ax2) = plotting.new_figure(1, 2, figsize=(10, 4))
    for who, colour in (("solve", "C0"), ("refine", "C3")):
        ax.plot(lv, d[f"cost_{who}"], "-", color=colour, label=f"{who}: exact")
        for e, marker in zip(engines, "os", strict=False):
            ax.errorbar(lv, d[f"cost_{who}_mc_{e}"], yerr=d[f"cost_{who}_sem_{e}"],
                        fmt=marker, color=colour, mfc="none", ms=5,
                        label=f"{who}: {plotting.ENGINE_LABEL.get(e, e)}")
    ax.set_xlabel("internal noise (x sensory noise)")
    ax.set_ylabel("expected cost")
    ax.legend(fontsize=8)
    ax2.plot(lv, 100 * np.asarray(d["relative_improvement"]), "o-", color="C3")
    ax2.set_xlabel("internal noise (x sensory noise)")
    ax2.set_ylabel("cost lowered by refine (%)")
    figs["internal_noise_costs"] = fig

    fig, ax = plotting.new_figure(1, 1, figsize=(5.5, 4))
    for who, colour in (("solve", "C0"), ("refine", "C3")):
        ax.plot(lv, d[f"bias_slope_{who}"], "-", color=colour, label=f"{who}: exact")
        for e, marker in zip(engines, "os", strict=False):
            ax.plot(lv, d[f"bias_slope_{who}_{e}"], marker, color=colour, mfc="none",
                    label=f"{who}: {plotting.ENGINE_LABEL.get(e, e)}")
    ax.axhline(1.0, color="0.5", lw=0.8, ls=":")
    ax.set_xlabel("internal noise (x sensory noise)")
    ax.set_ylabel("slope of E[x | x\u0302] at the via point (x position)")
    ax.legend(fontsize=8)
    figs["internal_noise_bias"] = fig

    fig, (axL, axK) = plotting.new_figure(1, 2, figsize=(10, 4))
    time_s = 0.01 * np.arange(1, np.asarray(d["L_solve"]).shape[0] + 1)
    for who, colour in (("solve", "C0"), ("refine", "C3")):
        axL.plot(time_s, np.asarray(d[f"L_{who}"])[:, 0, 0], color=colour, label=who)
        axK.plot(time_s, np.asarray(d[f"K_{who}"])[:, 0, 0], color=colour, label=who)
    axL.set_xlabel("time (s)")
    axL.set_ylabel("control gain L: x force per x position estimate (N/m)")
    axK.set_xlabel("time (s)")
    axK.set_ylabel("filter gain K: x position estimate per x position reading")
    for a in (axL, axK):
        a.set_title(f"internal noise {lv[-1]:g} x sensory noise")
        a.legend(fontsize=8)
    plotting.engine_note(fig, "none (the controllers' gains)")
    figs["internal_noise_gains"] = fig
    for name in ("internal_noise_costs", "internal_noise_bias"):
        plotting.engine_note(figs[name], plotting.engines_label(engines, ("circles", "squares")),
                             extra=f"seed {result.seed}")
    return figs


SPEC = SimSpec(
    name="internal_noise",
    weight=2,
    title="Internal noise: Todorov's fixed point against the best linear gains",
    description=("Via-point reach with internal estimation noise swept: solve's fixed point "
                 "against refine's exactly optimal linear gains (cost, bias, gains)"),
    config=Config,
    science=science,
    claims=claims,
    plot=plot,
)
run = SPEC.run
