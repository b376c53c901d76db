"""What the simulations share: plant loading, both engines, finite metrics.

The notes' parameter sets (:data:`POINT_MASS`, :data:`ARM`) are defined in
:mod:`ofc_mj.params` and re-exported here for the simulations.

Every simulation builds its task with :mod:`ofc_mj.tasks` (the one place where
matrices are assembled), solves it with :func:`ofc_mj.solve`, and runs the
controller in the engines asked for with :func:`run_engines`: the linear model
(:func:`ofc_mj.simulate`) and MuJoCo (:func:`ofc_mj.physics.run`) receive the
same noise draws (common random numbers), so their statistics differ only by
what the physics does differently.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable
from typing import TYPE_CHECKING

import numpy as np

from ofc_mj import blas
from ofc_mj.params import ARM, POINT_MASS, Setting
from ofc_mj.sims.base import check_engine
from ofc_mj.simulate import SupportsGains, Trajectories, draw_noise, simulate

if TYPE_CHECKING:
    from ofc_mj.linearize import AffineModel
    from ofc_mj.plants import Plant
    from ofc_mj.tasks import TaskProblem

__all__ = [
    "ARM",
    "POINT_MASS",
    "Setting",
    "finite_or_raise",
    "load_linear_plant",
    "plant_states",
    "run_engines",
]


@functools.lru_cache(maxsize=32)
def _load(name: str, items: tuple) -> tuple[Plant, AffineModel]:
    from ofc_mj import linearize, plants

    plant = plants.load(name, **dict(items))
    nv = plant.nv
    x0 = np.asarray(plant.x0)
    model = linearize.linearize(plant, qpos=x0[:nv], qvel=x0[nv : 2 * nv], act=x0[2 * nv :])
    return plant, model


def load_linear_plant(name: str, **params: object) -> tuple[Plant, AffineModel]:
    """``(plant, affine_model)``: the MJCF plant and its linearisation at ``plant.x0``.

    Cached per (name, params): the plants are linear, so one linearisation
    serves every task on them.
    """
    return _load(name, tuple(sorted(params.items())))


def run_engines(
    task_problem: TaskProblem, solution: SupportsGains, *, n_trials: int, seed: int,
    engine: str = "both",
) -> dict[str, Trajectories]:
    """Run the controller in the engines of ``engine`` with common random numbers.

    Returns ``{"linear": Trajectories, "mujoco": Trajectories}`` (the engines
    that ran), both of the full problem state (delay buffer and constants
    included); use :func:`plant_states` for the plant part.
    """
    from ofc_mj import physics

    engines = check_engine(engine)
    noise = draw_noise(task_problem.problem, n_trials, rng=np.random.default_rng(seed))
    out: dict[str, Trajectories] = {}
    # (N, n) x (n, n) products: BLAS threads only add contention (measured 4x slower).
    with blas.one_thread():
        for e in engines:
            try:
                if e == "linear":
                    out[e] = simulate(task_problem.problem, solution, noise=noise)
                else:
                    out[e] = physics.run(task_problem, solution, noise=noise)
            except Exception as exc:
                # where it failed, and what finished (read by SimulationError)
                exc.engine = e
                exc.finished_engines = dict(out)
                raise
    return out


def plant_states(task_problem: TaskProblem, traj: Trajectories) -> np.ndarray:
    """The plant part ``[qpos, qvel, act]`` of a trajectory's states, (N, T, nx)."""
    return np.asarray(traj.x)[..., task_problem.plant_slice]


def finite_or_raise(name: str, values: Iterable[float]) -> None:
    """Raise if a metric came out non-finite (never write NaN silently)."""
    vals = np.asarray(list(values), dtype=float)
    if not np.all(np.isfinite(vals)):
        raise FloatingPointError(f"metric {name} is not finite: {vals}")


