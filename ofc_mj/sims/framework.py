"""The simulation framework: one declaration per simulation, one way to run it.

A simulation module holds only its science and declares it once::

    SPEC = SimSpec(
        name="sim1",
        title="Redundant reach to a line",
        description="one line, for `ofc-mj list`",
        config=Config,        # frozen dataclass: paper defaults; Config.quick() the quick size
        science=science,      # (config, ctx: Context) -> Outcome; pure, no I/O
        claims=claims,        # (metrics, *, config, expected_cost) -> [Claim], from plain data
        plot=plot,            # (SimResult) -> {figure name: Figure}, from result.data only
        scene=scene,          # (config, *, seed, n_trials) -> scenes.Scene, for `ofc-mj render`
        paper=(PaperRow(...), ...),   # the notes' / experiments' numbers for the report
    )

and is registered in :mod:`ofc_mj.sims` (the one registry that the CLI, the
report, the renderer and the test battery read).  Everything that every
simulation shares belongs to :meth:`SimSpec.run`, not to the module:

* checking the config's type and the engines (``"linear" | "mujoco" | "both"``)
  before any work;
* memory: a run with more trials than the paper's size is first measured at
  two small trial counts (numpy's allocations, ``tracemalloc``), and refused
  before any work when the extrapolated peak exceeds :data:`MEMORY_BUDGET`,
  with the estimate and the largest trial count that fits;
* the seed (:class:`Context` hands it to the science, with :meth:`Context.seed_for`
  for independent pieces and :meth:`Context.run_pieces` for executor pieces);
* timing: the one-time compilation of the solver's kernels (``compile_s``, zero
  once a process has compiled or loaded them) is measured apart from the
  simulation's own runtime (``runtime_s``);
* the size label (``"paper"`` for ``Config()``, ``"quick"`` for ``Config.quick()``,
  ``"custom"`` otherwise) and the ``quick`` flag, read from the config itself;
* the claims, computed from the saved plain-data metrics (so a loaded result
  recomputes exactly the claims it was saved with);
* building the :class:`~ofc_mj.sims.base.SimResult`;
* reporting a failure during the work as a :class:`SimulationError` naming the
  simulation and, where known, the engine, trial and step, and carrying what
  had finished (engines' trajectories, sweep pieces), so that nothing that
  finished is lost.  Argument errors (TypeError, ValueError other than
  numerical ``LinAlgError``) pass through unchanged.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import time
import types
import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from ofc_mj import validation
from ofc_mj.errors import FieldsError
from ofc_mj.executors import Piece, PieceError, piece_seed, run_pieces
from ofc_mj.sims.base import Claim, SimResult, check_engine, config_dict, plain

__all__ = [
    "Context",
    "Outcome",
    "PaperRow",
    "SimSpec",
    "SimulationError",
    "compile_beside_solver",
    "compile_physics",
    "compile_refine",
    "compile_solver",
    "run_named",
]


@dataclasses.dataclass(frozen=True)
class PaperRow:
    """A number of the notes (or of an experiment), and where our metrics hold it.

    Attributes:
      quantity: what the number is, in words (with units).
      paper: the number as the source gives it (text: ranges, +- and lists are kept).
      key: a regular expression matched (``re.search``) against the dotted metric
        names of each engine; the first match is shown as ours.
      source: where the number comes from (section of the notes, experiment).
    """

    quantity: str
    paper: str
    key: str
    source: str


@dataclasses.dataclass(frozen=True)
class Context:
    """What the framework hands a simulation's science function.

    Attributes:
      seed: the run's seed (a non-negative integer).
      engine: ``"linear"``, ``"mujoco"`` or ``"both"``, as asked for.
      engines: the engines to run, in order (``("linear", "mujoco")`` for both).
      executor: where independent pieces run (None: in this process).
    """

    seed: int
    engine: str
    engines: tuple[str, ...]
    executor: cf.Executor | None = None

    def seed_for(self, *keys: int | str) -> int:
        """An independent seed for one piece of the run (:func:`ofc_mj.executors.piece_seed`)."""
        return piece_seed(self.seed, *keys)

    def run_pieces(self, pieces: Sequence[Piece]) -> dict[str, Any]:
        """Run independent pieces on this run's executor; ``{name: result}`` in order."""
        return run_pieces(pieces, executor=self.executor)


@dataclasses.dataclass(frozen=True)
class Outcome:
    """What a science function returns (the framework adds the rest of the result).

    Attributes:
      expected_cost: the solver's expected cost (a float, or a mapping of floats
        for simulations with several controllers).
      metrics: ``{engine: {name: value}}`` for the engines that ran (plain data,
        SI units), plus any engine-independent groups the simulation reports.
      data: arrays needed to redraw every figure (saved to ``data.npz``).
      notes: free text for the summary (readings, numbers in words).
    """

    expected_cost: float | Mapping[str, Any]
    metrics: Mapping[str, Mapping[str, Any]]
    data: Mapping[str, np.ndarray]
    notes: str = ""


class SimulationError(FieldsError, RuntimeError):
    """A simulation failed while working.

    Attributes:
      sim: the simulation's name.
      reason: the underlying error, as ``Type: message``.
      engine: the engine that failed (``"linear"``/``"mujoco"``), or None.
      piece: the sweep piece that failed, or None.
      trial: the first trial that failed (0-based), or None.
      step: the step at which it failed (1-based), or None.
      finished: what had finished: ``{"engine:linear": Trajectories, ...}`` for
        engines, ``{"piece:M=2": result, ...}`` for sweep pieces, and
        ``{"partial": Trajectories}`` of the failing engine up to the step.
    """

    def __init__(self, sim: str, reason: str, *, engine: str | None = None,
                 piece: str | None = None, trial: int | None = None, step: int | None = None,
                 finished: Mapping[str, Any] | None = None):
        self.sim = sim
        self.reason = reason
        self.engine = engine
        self.piece = piece
        self.trial = trial
        self.step = step
        self.finished = dict(finished or {})
        where = [f"{k} {v}" for k, v in (("piece", piece), ("engine", engine), ("trial", trial),
                                        ("step", step)) if v is not None]
        super().__init__(f"{sim} failed" + (f" ({', '.join(where)})" if where else "")
                         + f": {reason}")

    @classmethod
    def from_exception(cls, sim: str, exc: BaseException) -> SimulationError:
        """Wrap ``exc``, reading where it happened from its attributes (see run_engines)."""
        piece = None
        finished: dict[str, Any] = {}
        inner = exc
        if isinstance(exc, PieceError):
            finished.update({f"piece:{k}": v for k, v in exc.results.items()})
            piece = next(iter(exc.failures), None)
            inner = exc.errors.get(piece, exc) if piece is not None else exc
            if isinstance(inner, SimulationError):
                finished.update({f"{piece}/{k}": v for k, v in inner.finished.items()})
                return cls(sim, inner.reason, engine=inner.engine, piece=piece,
                           trial=inner.trial, step=inner.step, finished=finished)
        for engine, traj in (getattr(inner, "finished_engines", None) or {}).items():
            finished[f"engine:{engine}"] = traj
        partial = getattr(inner, "partial", None)
        if partial is not None:
            finished["partial"] = partial
        trial = getattr(inner, "trial", None)
        step = getattr(inner, "step", None)
        last = str(inner).strip().splitlines()
        reason = f"{type(inner).__name__}: {last[-1] if last else ''}".rstrip(": ")
        return cls(sim, reason, engine=getattr(inner, "engine", None), piece=piece,
                   trial=None if trial is None else int(trial),
                   step=None if step is None else int(step), finished=finished)


#: Peak memory (bytes) a run may need; larger runs are refused up front.
MEMORY_BUDGET = int(1.5 * 2**30)
#: Trial counts of the two probe runs that measure the memory per trial.
_PROBE_TRIALS = (40, 120)


def _probe_peak(science, probe, ctx) -> int:
    """Peak traced memory (bytes) of the science on the ``probe`` config."""
    import tracemalloc

    tracemalloc.start()
    try:
        science(probe, ctx)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


ScienceFn = Callable[[Any, Context], Outcome]
ClaimsFn = Callable[..., Sequence[Claim]]
PlotFn = Callable[[SimResult], Mapping[str, Any]]


_COMPILED = False


def compile_solver() -> float:
    """Compile (or load from numba's cache) the solver's kernels once per process.

    Returns the seconds it took: the one-time cost, zero on later calls.  The
    kernels are specialised on the array types a solve passes them, which a
    tiny problem of the same kinds (time-invariant and time-varying stacks,
    dense and sparse operators) exercises.
    """
    global _COMPILED
    if _COMPILED:
        return 0.0
    from ofc_mj import controller
    from ofc_mj.problem import Problem

    t0 = time.perf_counter()
    A = np.array([[1.0, 0.01], [0.0, 1.0]])
    B = np.array([[0.0], [0.01]])
    H = np.eye(2)
    Q = np.zeros((3, 2, 2))
    Q[-1] = np.eye(2)
    R = 1e-4 * np.ones((1, 1))
    problem = Problem(A, B, H, Q, R, C=0.1 * np.ones((1, 1, 1)), D0=0.1 * np.eye(2),
                      x1=np.array([1.0, 0.0]))
    controller.solve(problem)
    _COMPILED = True
    return time.perf_counter() - t0


def compile_physics() -> float:
    """Compile (or load from numba's cache) the closed loop's kernels in this process (they
    compile when their modules are imported: the MuJoCo loop's element-wise steps and the
    activation callback); the seconds it took."""
    import importlib

    t0 = time.perf_counter()
    for module in ("ofc_mj.physics", "ofc_mj._actdyn_cfunc"):
        importlib.import_module(module)
    return time.perf_counter() - t0


def compile_beside_solver() -> float:
    """:func:`compile_refine`, then :func:`compile_physics`: what one pool worker compiles
    while the parent compiles the solver (one process per core, so that neither waits
    for the other's core); the seconds it took."""
    return compile_refine() + compile_physics()


def compile_refine() -> float:
    """Compile (or load from numba's cache) :mod:`ofc_mj.refine`'s kernels in this process;
    the seconds it took.  A tiny problem with internal noise (``E0 != 0``) runs every
    kernel refine has (moments, adjoint with its gradient, block sweeps)."""
    from ofc_mj.problem import Problem
    from ofc_mj.refine import refine

    t0 = time.perf_counter()
    A = np.array([[1.0, 0.01], [0.0, 1.0]])
    Q = np.zeros((4, 2, 2))
    Q[-1] = np.eye(2)
    problem = Problem(A, np.array([[0.0], [0.01]]), np.eye(2), Q, 1e-4 * np.ones((1, 1)),
                      C=0.1 * np.ones((1, 1, 1)), D0=0.1 * np.eye(2), E0=0.05 * np.eye(2),
                      x1=np.array([1.0, 0.0]))
    start = types.SimpleNamespace(L=np.zeros((3, 1, 2)), K=np.zeros((3, 2, 2)))  # not solve's:
    with warnings.catch_warnings():  # the solver compiles elsewhere; three iterations
        warnings.simplefilter("ignore")  # compile everything, no result kept
        refine(problem, start, max_iter=3)
    return time.perf_counter() - t0


@dataclasses.dataclass(frozen=True)
class SimSpec:
    """The declaration of one simulation (see the module docstring).

    Attributes:
      name: the registry name (``"sim1"``), also the result folder's name.
      title: a short title for the report and figures.
      description: one line, for ``ofc-mj list``.
      config: the frozen ``Config`` dataclass (paper defaults; ``Config.quick()``).
      science: ``(config, ctx) -> Outcome``, pure.
      claims: ``(metrics, *, config, expected_cost) -> [Claim]`` on plain data:
        ``metrics`` and ``expected_cost`` as saved in ``summary.json`` and
        ``config`` as :func:`~ofc_mj.sims.base.config_dict` gives it.
      plot: ``(SimResult) -> {name: Figure}``, drawing from ``result.data`` only.
      scene: ``(config, *, seed, n_trials) -> Scene`` for ``ofc-mj render``, or None.
      paper: the notes' and experiments' numbers shown beside ours in the report.
      exact_linear: the plants are exactly linear in MuJoCo, so both engines'
        metrics agree to rounding (:data:`ofc_mj.validate.REL_TOL`; the test
        battery checks it); False for nonlinear bodies, where they differ.
      memory: ``"per_trial"`` (memory grows with the trial count: large runs are
        measured and refused above :data:`MEMORY_BUDGET`) or ``"bounded"`` (the
        simulation keeps online moments in chunks: any trial count fits).
      known_failures: the ids of claims that fail at the paper's size (seed 0): honest
        results, reported as failing and explained in the module docstring.  The
        test battery checks that exactly these fail, so that a regression (or a
        claim that starts to hold) is seen.
      weight: the relative work of a quick-size run (about its seconds on a 2-core
        machine, figures included), which orders the pieces of a multi-simulation
        run: heaviest first, so that no long piece starts last while the other
        workers idle.  It changes no result.
      probe: ``(config, n_trials) -> config`` for the memory probe runs (default:
        ``config`` with ``n_trials`` replaced); a simulation whose run is long
        for other reasons (a search, a learning loop) shrinks those dimensions
        here, keeping what the memory per trial depends on.
    """

    name: str
    title: str
    description: str
    config: type
    science: ScienceFn
    claims: ClaimsFn
    plot: PlotFn
    scene: Callable[..., Any] | None = None
    paper: tuple[PaperRow, ...] = ()
    exact_linear: bool = True
    memory: str = "per_trial"
    probe: Callable[[Any, int], Any] | None = None
    known_failures: tuple[str, ...] = ()
    weight: float = 1.0

    def __post_init__(self):
        validation.choice("memory", self.memory, ("per_trial", "bounded"))
        validation.real("weight", self.weight, low=0.0, low_open=True)

    def make_config(self, *, quick: bool = False, trials: int | None = None) -> Any:
        """The paper-size config (``quick``: the quick size), with ``trials`` if given."""
        config = self.config.quick() if quick else self.config()
        if trials is not None:
            config = dataclasses.replace(
                config, n_trials=validation.integer("trials", trials, low=1)
            )
        return config

    def size(self, config: Any) -> str:
        """``"paper"``, ``"quick"`` or ``"custom"``: which size ``config`` is."""
        if config == self.config():
            return "paper"
        if config == self.config.quick():
            return "quick"
        return "custom"

    def check_config(self, config: Any) -> Any:
        """``config`` if it is this simulation's ``Config`` (TypeError otherwise)."""
        return validation.instance("config", config, self.config, f"a {self.name} Config")

    def check_memory(self, config: Any, *, engine: str = "both") -> None:
        """Refuse (ValueError) a trial count whose memory would exceed :data:`MEMORY_BUDGET`.

        Runs at most the paper's trial count need no check (they are known to fit);
        above it, two small probe runs give the bytes per trial by their difference.
        """
        n = getattr(config, "n_trials", None)
        paper = getattr(self.config(), "n_trials", None)
        if (self.memory == "bounded" or n is None or paper is None
                or n <= max(paper, _PROBE_TRIALS[1])):
            return
        ctx = Context(seed=0, engine=engine, engines=check_engine(engine))
        k1, k2 = _PROBE_TRIALS
        shrink = self.probe or (lambda c, k: dataclasses.replace(c, n_trials=k))
        self.science(shrink(config, k1), ctx)  # warm the caches, untraced
        p1, p2 = (_probe_peak(self.science, shrink(config, k), ctx) for k in (k1, k2))
        per_trial = max((p2 - p1) / (k2 - k1), 0.0)
        fixed = max(p1 - per_trial * k1, 0.0)
        need = fixed + per_trial * n
        if need > MEMORY_BUDGET:
            fits = int((MEMORY_BUDGET - fixed) // per_trial) if per_trial > 0 else n
            raise ValueError(
                f"{self.name} with {n} trials needs about {need / 2**30:.1f} GiB "
                f"({per_trial / 1e3:.1f} kB per trial, measured), more than the "
                f"{MEMORY_BUDGET / 2**30:.1f} GiB budget; the largest trial count that fits is "
                f"about {max(fits, 1)}"
            )

    def claims_from(self, summary: Mapping[str, Any]) -> list[Claim]:
        """The claims recomputed from a saved ``summary.json`` (plain data)."""
        return list(
            self.claims(
                summary["metrics"],
                config=summary["config"],
                expected_cost=summary["expected_cost"],
            )
        )

    def run(
        self,
        config: Any = None,
        *,
        seed: int,
        engine: str = "both",
        executor: cf.Executor | None = None,
        check_memory: bool = True,
    ) -> SimResult:
        """Run the simulation: ``config`` (default: paper size) in the engines of ``engine``.

        Args:
          config: this simulation's ``Config`` (None: ``Config()``, the paper's size).
          seed: a non-negative integer; the same seed gives bit-identical results.
          engine: ``"linear"``, ``"mujoco"`` or ``"both"``.
          executor: a ``concurrent.futures`` executor for the simulation's
            independent pieces (None: in this process); results do not depend on it.
          check_memory: measure and refuse runs too large for memory (see
            :meth:`check_memory`); False where the caller has checked already.

        Raises:
          TypeError: ``config`` is not this simulation's Config, ``seed`` not an integer.
          ValueError: ``engine`` unknown, ``seed`` negative.
          SimulationError: the work failed (where, and what had finished).
        """
        config = self.config() if config is None else self.check_config(config)
        engines = check_engine(engine)
        seed = validation.integer("seed", seed, low=0)
        compile_s = compile_solver()
        if check_memory:
            self.check_memory(config, engine=engine)
        ctx = Context(seed=seed, engine=engine, engines=engines, executor=executor)
        t0 = time.perf_counter()
        try:
            outcome = self.science(config, ctx)
        except SimulationError:
            raise
        except (TypeError, ValueError) as exc:
            if not isinstance(exc, np.linalg.LinAlgError):
                raise  # an argument error, by the validation policy
            raise SimulationError.from_exception(self.name, exc) from exc
        except Exception as exc:
            raise SimulationError.from_exception(self.name, exc) from exc
        runtime_s = time.perf_counter() - t0
        if not isinstance(outcome, Outcome):
            raise TypeError(f"{self.name}: science must return an Outcome, "
                            f"got {type(outcome).__name__}")
        # Claims from plain data (as a loaded summary holds them), so that they
        # are recomputable from summary.json alone.
        claims = self.claims_from(plain({"metrics": outcome.metrics,
                                         "config": config_dict(config),
                                         "expected_cost": outcome.expected_cost}))
        size = self.size(config)
        return SimResult(
            sim=self.name,
            seed=seed,
            quick=size == "quick",
            size=size,
            config=config_dict(config),
            expected_cost=outcome.expected_cost,
            metrics=outcome.metrics,
            claims=claims,
            data=dict(outcome.data),
            runtime_s=runtime_s,
            compile_s=compile_s,
            notes=outcome.notes,
        )


def run_named(name: str, config: Any, seed: int, engine: str,
              check_memory: bool = True) -> SimResult:
    """Run registered simulation ``name`` (a module-level function: an executor piece)."""
    from ofc_mj import sims

    return sims.get(name).run(config, seed=seed, engine=engine, check_memory=check_memory)
