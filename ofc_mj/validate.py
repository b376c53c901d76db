r"""Linear model vs MuJoCo physics, for every plant: ``ofc-mj validate``.

For each plant a representative task of the notes is built with
:mod:`ofc_mj.tasks` (the plant's linear model from ``mjd_transitionFD``),
solved, and run in both engines with common random numbers
(:func:`ofc_mj.physics.compare`).  The plants are linear, so the per-trial
state trajectories must agree to :data:`REL_TOL` relative (relative to the
largest magnitude of each state component over the run); the report gives
the largest deviation and where it occurs, and a figure per plant overlays
the two engines' mean paths and variance profiles.

For ``point_mass_2d`` with a first-order filter the linearised ``A``, ``B``
are also checked against the notes' hand-written matrices (section 2).  The
state of the notes is ``[p, v, f]``; MuJoCo's is ``[p, v, act]`` with
``f = act / (1 - a)`` (``filterexact`` with gain ``1/(1-a)``, reading R6), so the
MuJoCo matrices are compared in the notes' units.  MuJoCo integrates with
semi-implicit Euler (``v' = v + dt f/m`` then ``p' = p + dt v'``), the notes with
explicit Euler (``p' = p + dt v``): the two differ exactly by ``dt^2/m`` in the
position-force entries of ``A``; the check compares with the semi-implicit form
and reports that difference.

Nonlinear bodies (:data:`NONLINEAR_CASES`: the packaged ``two_link_arm`` and
``pendulum``).  Their MuJoCo step is not linear, so the engines cannot agree exactly:
each reach is solved by :func:`ofc_mj.ilqg`, executed in MuJoCo and in its local linear
model on the same noise draws, and the gap is measured (:mod:`ofc_mj.gap`): the local
model's exact prediction against MuJoCo, and the same for the single-linearisation
pipeline.  The gap is *explained* when it is what a local linear model must miss: terms
of second and higher order in the trials' deviations from the mean path, which shrink
faster than the deviations.  So each body is run again with half the movement amplitude
and half the noise, and the case passes when the iteration converged and the paired
endpoint gap (MuJoCo vs the linear engine, mean over trials) fell below
:data:`GAP_RATIO_TOL` of its value at full size (a linear gap would halve; second order
quarters or better).  The table and ``validation.json`` give the gap figures of both
pipelines with their standard errors.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ofc_mj import validation
from ofc_mj.sims.common import ARM, POINT_MASS, Setting, load_linear_plant
from ofc_mj.validate_nonlinear import NONLINEAR_CASES, NonlinearCase, run_nonlinear_case

__all__ = [
    "CASES", "GAP_RATIO_TOL", "NONLINEAR_CASES", "REL_TOL", "Case", "NonlinearCase",
    "format_table", "notes_point_mass", "plot", "run", "run_nonlinear_case", "write",
]

#: Largest relative state deviation between the engines that passes.
REL_TOL = 1e-6
#: Tolerance of the A/B check against the notes' matrices (finite differences: ~1e-12).
AB_TOL = 1e-9
#: A nonlinear body passes when its paired endpoint gap at half amplitude and half noise
#: is below this fraction of the gap at full size (second-order terms: about 1/4 or less).
GAP_RATIO_TOL = 0.6


@dataclasses.dataclass(frozen=True)
class Case:
    """A plant and the task it is validated on."""

    label: str
    plant: str
    params: tuple
    setting: Setting
    task: Callable  # (plant) -> (tasks.Task, build kwargs)


def _reach(plant):
    from ofc_mj import tasks

    T = 60
    x0 = np.asarray(plant.x0)[plant.position_index]
    cons = [
        tasks.point(plant, 30, x0 + 0.1),
        tasks.point(plant, T, x0 + np.array([0.2, -0.05])[: x0.size]),
    ]
    return tasks.Task(T, cons, r=POINT_MASS.r), {}


def _two_masses(plant):
    from ofc_mj import tasks

    return tasks.Task(50, [tasks.difference(plant, 50, 0, 1)], r=POINT_MASS.r), {
        "x1": _with_positions(plant, [-0.1, 0.1])
    }


def _throw(plant):
    from ofc_mj import tasks

    release, T = 40, 55
    cons = [tasks.point(plant, release, [0.7, 0.0])]
    x1 = _with_positions(plant, [1.0, 0.3])
    S1 = np.zeros((plant.nx, plant.nx))
    S1[plant.position_index, plant.position_index] = 0.04**2
    return tasks.Task(T, cons, r=POINT_MASS.r), {"x1": x1, "S1": S1, "release": release}


def _arm(plant):
    from ofc_mj import tasks

    M = plant.params["M"]
    P = 0.3 * M
    steps, heights = (25, 50, 75, 100), (P + 0.3, P + 0.3, P - 0.3, P)
    cons = [tasks.endpoint(plant, s, [h]) for s, h in zip(steps, heights, strict=True)]
    return tasks.Task(100, cons, r=ARM.r, stop=None), {}


def _with_positions(plant, positions):
    x = np.array(plant.x0, dtype=float)
    x[np.asarray(plant.position_index)[: len(positions)]] = positions
    return x


#: The plants validated by default (label, plant, params, setting, task).
CASES: tuple[Case, ...] = (
    Case("point_mass_2d(filter_order=1)", "point_mass_2d", (("filter_order", 1),),
         dataclasses.replace(POINT_MASS, filter_order=1, delay=0), _reach),
    Case("point_mass_2d(filter_order=2)", "point_mass_2d", (("filter_order", 2),), POINT_MASS,
         _reach),
    Case("two_masses_1d", "two_masses_1d", (), POINT_MASS, _two_masses),
    Case("throwing_2d", "throwing_2d", (), POINT_MASS, _throw),
    *(
        Case(f"telescopic_arm(M={M})", "telescopic_arm", (("M", M),), ARM, _arm)
        for M in (1, 2, 4, 10)
    ),
)


def notes_point_mass(*, dt: float = 0.01, tau: float = 0.04, mass: float = 1.0):
    """The notes' A (6x6 plant block) and B (6x2) of the first-order point mass."""
    a = math.exp(-dt / tau)
    A = np.eye(6)
    A[0, 2] = A[1, 3] = dt
    A[2, 4] = A[3, 5] = dt / mass
    A[4, 4] = A[5, 5] = a
    B = np.zeros((6, 2))
    B[4, 0] = B[5, 1] = 1.0
    return A, B


def _ab_check() -> dict:
    plant, model = load_linear_plant("point_mass_2d", filter_order=1)
    gain = np.asarray(plant.force_gain, dtype=float)
    S = np.ones(plant.nx)
    S[np.asarray(plant.force_index)] = gain  # notes' state = S * MuJoCo state
    A_mj = (S[:, None] * np.asarray(model.A)) / S[None, :]
    B_mj = S[:, None] * np.asarray(model.B)
    A_notes, B_notes = notes_point_mass(dt=plant.dt)
    # MuJoCo's semi-implicit Euler: p' = p + dt v', so the p-f entries gain dt^2/m.
    A_semi = A_notes.copy()
    A_semi[0, 4] = A_semi[1, 5] = plant.dt**2 / 1.0
    dev_A = float(np.abs(A_mj - A_semi).max())
    dev_B = float(np.abs(B_mj - B_notes).max())
    return {
        "max_abs_A_deviation": dev_A,
        "max_abs_B_deviation": dev_B,
        "integrator_difference_dt2_over_m": float(np.abs(A_mj - A_notes).max()),
        "passed": bool(dev_A < AB_TOL and dev_B < AB_TOL),
        "note": "MuJoCo's A in the notes' units [p, v, f] vs the notes' A with MuJoCo's "
        "semi-implicit Euler (p-f entries dt^2/m); B must reproduce f(t+dt) = a f(t) + u(t)",
    }


def _profiles(tp, plant, cmp) -> dict:
    """Mean and variance over trials, per step, of the plant's positions in both engines."""
    names = [tp.state_names[i] for i in plant.position_index]
    rows = np.asarray(plant.position_index)
    out = {"t_s": (np.arange(cmp.horizon) * plant.dt).tolist(), "names": names,
           "labels": [physical_label(n, "m") for n in names]}
    for engine, traj in (("linear", cmp.linear), ("mujoco", cmp.physics)):
        x = tp.plant_states(traj.x)
        pos = x[:, :, rows]
        if plant.endpoint is not None:  # the arm: its end-effector height too
            pos = np.concatenate([pos, (x @ np.asarray(plant.endpoint))[:, :, None]], axis=2)
        out[f"mean_{engine}"] = pos.mean(axis=0).T.tolist()
        out[f"var_{engine}"] = pos.var(axis=0, ddof=1).T.tolist()
    if plant.endpoint is not None:
        out["names"] = [*names, "end-effector"]
        out["labels"] = [*out["labels"], "end-effector height (m)"]
    return out


def physical_label(state_name: str, unit: str) -> str:
    """A person's name for a state entry: ``"qpos:X1"`` -> ``"X1 (m)"``, with its unit."""
    name = state_name.split(":", 1)[-1]
    return f"{name} ({unit})"


def _colours(k: int):
    """``k`` distinct colours (tab10 up to 10 lines, a sequential map beyond)."""
    import matplotlib

    cmap = matplotlib.colormaps["tab10" if k <= 10 else "viridis"]
    return [cmap(i if k <= 10 else i / max(k - 1, 1)) for i in range(k)]


def plot(report: dict) -> dict:
    """``{slug: Figure}``: per plant, mean positions and their variance over time, both engines."""
    from ofc_mj.plotting import engine_note, new_figure

    figs = {}
    for e in report["plants"]:
        prof = e.get("profiles")
        if not prof:
            continue
        t = np.asarray(prof["t_s"])
        fig, (ax_m, ax_v) = new_figure(1, 2, figsize=(10.5, 3.6))
        labels = prof.get("labels") or prof["names"]
        colours = _colours(len(labels))
        for k, name in enumerate(labels):
            # linear: wide coloured lines; MuJoCo: thin dashed black on top (they coincide)
            for engine, style in (("linear", dict(ls="-", lw=2.6, color=colours[k])),
                                  ("mujoco", dict(ls="--", lw=0.9, color="k"))):
                label = f"{name}, linear model" if engine == "linear" else (
                    "MuJoCo (each)" if k == 0 else None)
                ax_m.plot(t, prof[f"mean_{engine}"][k], label=label, **style)
                ax_v.plot(t, 1e4 * np.asarray(prof[f"var_{engine}"][k]), **style)
        angles = e.get("kind") == "nonlinear"  # joint angles (rad) beside positions (m)
        ax_m.set(xlabel="time (s)", ylabel="mean (m, rad)" if angles else "mean position (m)",
                 title=f"{e['plant']}: mean paths")
        ax_v.set(xlabel="time (s)",
                 ylabel="variance (cm$^2$, 10$^{-4}$ rad$^2$)" if angles else "variance (cm$^2$)",
                 title=f"variance over {e['n_trials']} trials")
        ax_v.legend(*ax_m.get_legend_handles_labels(), fontsize=8, loc="upper left",
                    bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, frameon=False,
                    ncol=1 if len(labels) <= 6 else 2)
        if e.get("kind") == "nonlinear":
            gp = e["gap"]["paired"]
            extra = (f"nonlinear body: the engines differ (paired endpoint gap "
                     f"{1e3 * gp['endpoint_mean_diff_m']:.2g} mm, at half size "
                     f"x{e['gap_ratio_half']:.2f})")
        else:
            extra = f"max rel state deviation {e['max_rel_state_deviation']:.1e}"
        engine_note(fig, "linear model (colour) vs MuJoCo (dashed black), same noise draws",
                    extra=extra)
        slug = "".join(ch if ch.isalnum() else "_" for ch in e["plant"]).strip("_")
        # numbered in the order of the cases (the report sorts by name: M=10 after M=4)
        figs[f"validation_{len(figs) + 1:02d}_{slug}"] = fig
    return figs


def run_case(case: Case, *, n_trials: int = 100, seed: int = 0) -> dict:
    """Validate one plant; returns its ``validation.json`` entry."""
    from ofc_mj import physics, solve, tasks

    plant, model = load_linear_plant(case.plant, **dict(case.params))
    task, kwargs = case.task(plant)
    s = case.setting
    noise = tasks.NoiseModel(s.sigma_u, s.sigma_s)
    tp = tasks.build(model, plant, task, noise, delay=s.delay, **kwargs)
    sol = solve(tp.problem)
    cmp = physics.compare(tp, sol, n_trials=n_trials, rng=seed)
    entry = {
        "plant": case.label,
        "max_abs_state_deviation": cmp.max_abs_state_deviation,
        "max_rel_state_deviation": cmp.max_rel_state_deviation,
        "where_max_rel": {"trial": cmp.where[0], "step": cmp.where[1], "state": cmp.where[2]},
        "max_rel_control_deviation": cmp.max_rel_control_deviation,
        "n_trials": cmp.n_trials,
        "horizon": cmp.horizon,
        "delay": s.delay,
        "expected_cost": sol.cost,
        "mean_cost_linear": float(np.mean(cmp.linear.cost)),
        "mean_cost_mujoco": float(np.mean(cmp.physics.cost)),
        "rel_tol": REL_TOL,
        "passed": bool(cmp.max_rel_state_deviation < REL_TOL),
    }
    entry["profiles"] = _profiles(tp, plant, cmp)
    if case.plant == "point_mass_2d" and dict(case.params).get("filter_order") == 1:
        entry["ab_check"] = _ab_check()
        entry["passed"] = entry["passed"] and entry["ab_check"]["passed"]
    return entry


def run(*, n_trials: int = 100, seed: int = 0, cases=CASES, nonlinear=NONLINEAR_CASES,
        progress: bool = False) -> dict:
    """Validate every plant of ``cases`` and every body of ``nonlinear``; returns the
    ``validation.json`` content."""
    n_trials = validation.integer("n_trials", n_trials, low=1)
    entries = []
    it = [*cases, *nonlinear]
    if progress:
        from tqdm import tqdm

        it = tqdm(it, unit="plant", desc="validate")
    for case in it:
        if isinstance(case, NonlinearCase):
            entries.append(run_nonlinear_case(case, n_trials=n_trials, seed=seed,
                                              gap_ratio_tol=GAP_RATIO_TOL))
        else:
            entries.append(run_case(case, n_trials=n_trials, seed=seed))
    return {
        "rel_tol": REL_TOL,
        "n_trials": n_trials,
        "seed": seed,
        "passed": all(e["passed"] for e in entries),
        "plants": entries,
    }


#: Resolution of the validation figures' PNGs.
FIGURE_DPI = 110


def render(report: dict, *, quick: bool = False) -> dict[str, bytes]:
    """The validation figures of ``report``, rendered (``{file name: content}``) as a run
    of that size renders its figures (:func:`ofc_mj.sims.store.rendering`; full size at
    :data:`FIGURE_DPI`)."""
    from ofc_mj.plotting import style
    from ofc_mj.sims.store import render_figures, rendering

    with style():
        return render_figures(plot(report), **rendering(quick, dpi=FIGURE_DPI))


def run_and_render(*, n_trials: int = 100, seed: int = 0,
                   quick: bool = False) -> tuple[dict, dict[str, bytes]]:
    """:func:`run` on every plant and body, and its figures (:func:`render`): an
    executor piece, so that a run of every simulation validates in a worker."""
    report = run(n_trials=n_trials, seed=seed)
    return report, render(report, quick=quick)


def write(report: dict, out: Path, *, figures: bool | dict[str, bytes] = True) -> Path:
    """Write ``out/validation.json`` and the figures into ``out/validation/``.

    ``figures``: True to draw them, False for none, or the rendered figures
    (:func:`render`).  The folder is put in place atomically
    (:func:`ofc_mj.sims.store.write_atomically`), the JSON by a rename; returns
    the JSON's path.
    """
    from ofc_mj.sims.store import write_atomically, write_files

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if figures is not False:
        files = render(report) if figures is True else figures
        write_atomically(out, "validation", lambda folder: write_files(files, folder))
    path = out / "validation.json"
    tmp = out / ".validation.json.partial"
    tmp.write_text(json.dumps(report, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    tmp.replace(path)
    return path


def format_table(report: dict) -> str:
    """A plain-text table of a validation report."""
    rows = [f"{'plant':32s} {'trials':>6s} {'T':>4s} {'max abs dev':>12s} {'max rel dev':>12s}  ok"]
    for e in report["plants"]:
        rows.append(
            f"{e['plant']:32s} {e['n_trials']:6d} {e['horizon']:4d} "
            f"{e['max_abs_state_deviation']:12.3g} {e['max_rel_state_deviation']:12.3g}  "
            f"{'yes' if e['passed'] else 'NO'}"
        )
        if e.get("kind") == "nonlinear":
            rows.extend(_gap_rows(e))
        if "ab_check" in e:
            ab = e["ab_check"]
            rows.append(
                f"{'  A/B vs notes (semi-implicit)':32s} {'':6s} {'':4s} "
                f"{max(ab['max_abs_A_deviation'], ab['max_abs_B_deviation']):12.3g} {'':12s}  "
                f"{'yes' if ab['passed'] else 'NO'}"
            )
    rows.append(f"all passed: {report['passed']} (relative tolerance {report['rel_tol']:g} for "
                "the linear plants; nonlinear bodies: the gap shrinks below "
                f"{GAP_RATIO_TOL:g} of itself at half amplitude and noise)")
    return "\n".join(rows)


def _gap_rows(e: dict) -> list[str]:
    """The gap lines of a nonlinear body: both pipelines in MuJoCo, with standard errors."""
    rows = []
    for name, key in (("iLQG", "gap"), ("single linearisation", "gap_single_linearisation")):
        err = e[key]["errors"]
        rows.append(
            f"  {name + ' vs MuJoCo':30s} endpoint mean {1e3 * err['endpoint_mean_error_m']:.3g}"
            f" +- {1e3 * err['endpoint_mean_error_m_se']:.2g} mm, cov "
            f"{100 * err['endpoint_cov_rel_error']:.3g} +- "
            f"{100 * err['endpoint_cov_rel_error_se']:.2g} %, cost "
            f"{100 * err['cost_rel_error']:+.3g} +- {100 * err['cost_rel_error_se']:.2g} %")
    pr = e["gap"]["paired"]
    rows.append(
        f"  {'paired with the linear engine':30s} endpoint mean "
        f"{1e3 * pr['endpoint_mean_diff_m']:.3g} +- {1e3 * pr['endpoint_mean_diff_m_se']:.2g} mm"
        f"; at half amplitude and noise x{e['gap_ratio_half']:.3f}; saturated "
        f"{100 * e['gap']['saturated_fraction']:.2g} %")
    rows.append(f"  why: {e['explanation']}")
    return rows
