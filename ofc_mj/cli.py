"""The ``ofc-mj`` command line.

    ofc-mj list
    ofc-mj run NAME [NAME ...] | all [--quick] [--trials N] [--seed S]
               [--engine linear|mujoco|both] [--out DIR] [--quiet]
               [--workers N | --dask ADDRESS]
    ofc-mj plot NAME [NAME ...] | all [--out DIR]
    ofc-mj validate [--out DIR]
    ofc-mj render NAME [--trials K] [--seed S] [--out FILE.mp4|FILE.gif] [--width W --height H]
    ofc-mj report [--out DIR]

Results go to ``DIR/NAME/`` (default ``./ofc_results``): ``summary.json``,
``data.npz`` and the figures as PNG and SVG (PNG only at ``--quick`` size;
``plot`` draws both from the saved data).  Each folder is written under a
temporary name and put in place in one atomic step (:mod:`ofc_mj.sims.store`),
so a folder that exists is whole, and a rerun replaces it without a moment
where it is missing.

Exit status: 0 everything written (and, for ``run all``, linear model and
physics agree); 1 a simulation failed (one line on stderr naming the
simulation and, where known, the engine, trial and step; what finished is
kept in ``DIR/.NAME.failed/``) or the physics check failed; 2 bad arguments or
an unreadable result (one line on stderr, before any work); 130 interrupted.
No traceback reaches the terminal: an unexpected error prints one line too
(``OFC_MJ_DEBUG=1`` shows the traceback).

Independent pieces of work run on a local process pool (``--workers``) or a
Dask cluster (``--dask``): one simulation's sweep (sim3's passage times, sim7's
M, sim9's frequencies, sim10's seeds), or each simulation of a multi-name run,
whose figures are then drawn where it ran (this process only writes the
files); ``run all`` checks every plant's linear model against the physics as
one more piece.
Every piece carries its own seed, so results do not depend on where it ran.
A simulation that fails is reported by name (exit status 1) with what
finished kept in ``DIR/.NAME.failed/``; the others are written as usual.
The solver's kernels are compiled once, in this process, before any worker
starts (the first run after installing says so and how long it takes);
workers then load them from numba's cache.
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import shutil
import sys
import tempfile
import threading
import time
from pathlib import Path

from ofc_mj import render_cli  # parsers only: the renderer is imported by `render` itself
from ofc_mj.cli_common import CLIError
from ofc_mj.cli_common import Parser as _Parser
from ofc_mj.cli_common import nonneg_int as _nonneg_int
from ofc_mj.cli_common import positive_int as _positive_int

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    fmt = argparse.ArgumentDefaultsHelpFormatter
    p = _Parser(prog="ofc-mj", description="Optimal feedback control simulations, in MuJoCo",
                formatter_class=fmt)
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    sub.add_parser("list", help="name every simulation with a one-line description",
                   formatter_class=fmt)

    r = sub.add_parser("run", help="run simulations and write their results",
                       formatter_class=fmt)
    r.add_argument("names", nargs="+", metavar="NAME", help="simulation names, or 'all'")
    r.add_argument("--quick", action="store_true",
                   help="the quick sizes (every simulation in about a minute)")
    r.add_argument("--trials", type=_positive_int, default=None,
                   help="Monte Carlo trials per condition (default: the simulation's own, "
                        "paper or quick size)")
    r.add_argument("--seed", type=_nonneg_int, default=0, help="random seed")
    r.add_argument("--engine", choices=("linear", "mujoco", "both"), default="both",
                   help="where to execute the controllers: the linear model, MuJoCo, or both "
                        "with the same noise draws")
    r.add_argument("--out", type=Path, default=Path("ofc_results"), help="output folder")
    r.add_argument("--quiet", action="store_true", help="no progress output")
    r.add_argument("--workers", type=_positive_int, default=None,
                   help="local worker processes (default: one per CPU; 1: this process)")
    r.add_argument("--dask", metavar="ADDRESS", default=None,
                   help="run the pieces on a Dask scheduler, e.g. tcp://host:8786 (needs "
                        "pip install 'ofc_mj[distributed]', or '.[distributed]' from a clone)")

    pl = sub.add_parser("plot", help="redraw figures from saved results", formatter_class=fmt)
    pl.add_argument("names", nargs="+", metavar="NAME", help="simulation names, or 'all'")
    pl.add_argument("--out", type=Path, default=Path("ofc_results"), help="results folder")

    v = sub.add_parser("validate", help="linear model vs MuJoCo physics, for every plant",
                       formatter_class=fmt)
    v.add_argument("--out", type=Path, default=Path("ofc_results"), help="output folder")
    v.add_argument("--trials", type=_positive_int, default=None,
                   help="trials per plant (default 100)")
    v.add_argument("--seed", type=_nonneg_int, default=0, help="random seed")
    v.add_argument("--quiet", action="store_true", help="no progress output")

    render_cli.add_render_parser(sub)
    render_cli.add_report_parser(sub)
    from ofc_mj.reach import add_reach_parser  # ofc-mj reach MODEL.xml (ofc_mj.reach)

    add_reach_parser(sub)
    return p


def _resolve_names(names: list[str]) -> list[str]:
    from ofc_mj import sims

    known = sims.names()
    if names == ["all"]:
        return known
    bad = [n for n in names if n not in known]
    if bad:
        raise CLIError(f"unknown simulation {bad[0]!r}; choose from {', '.join(known)} or 'all'")
    return list(dict.fromkeys(names))


def _writable_dir(path: Path) -> Path:
    path = path.expanduser()
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=path, prefix=".ofc-mj-probe-", delete=True)
        probe.close()
    except OSError as exc:
        raise CLIError(f"cannot write to --out {str(path)!r}: {exc.strerror or exc}") from None
    return path


def _cmd_list(args) -> int:
    from ofc_mj import sims

    specs = sims.specs()
    width = max(map(len, specs))
    for name, spec in specs.items():
        print(f"{name:{width}s}  {spec.description}")
    return 0


def _config(name: str, quick: bool, trials: int | None, engine: str):
    """The config of one simulation, refused here if it would not fit in memory."""
    from ofc_mj import sims

    spec = sims.get(name)
    try:
        config = spec.make_config(quick=quick, trials=trials)
        spec.check_memory(config, engine=engine)
    except (TypeError, ValueError) as exc:
        raise CLIError(f"ofc-mj run: {exc}") from None
    return config


def _failure_record(name: str, exc: BaseException) -> tuple[dict, dict]:
    """``(failures.json content, finished results)`` of a failed simulation."""
    from ofc_mj.sims.framework import SimulationError

    if not isinstance(exc, SimulationError):
        exc = SimulationError.from_exception(name, exc)
    record = {"sim": name, "reason": exc.reason, "engine": exc.engine, "piece": exc.piece,
              "trial": exc.trial, "step": exc.step, "finished": sorted(exc.finished)}
    return record, exc.finished


def _write_failure(out: Path, name: str, exc: BaseException, result=None) -> Path:
    """``out/.NAME.failed/``: what failed, and what had finished.

    ``failures.json`` names the simulation, engine, piece, trial, step and the
    reason; ``finished.pkl`` holds the finished results (engines' trajectories,
    sweep pieces, the failing engine's partial trajectories) for ``pickle.load``;
    a complete result whose figures failed is saved there as usual
    (``summary.json``, ``data.npz``).
    """
    from ofc_mj.sims.base import save_result
    from ofc_mj.sims.store import make_folder

    folder = out / f".{name}.failed"
    shutil.rmtree(folder, ignore_errors=True)
    make_folder(folder)
    record, finished = _failure_record(name, exc)
    if result is not None:
        save_result(result, folder)
        record["finished"] = ["summary.json", "data.npz"]
    (folder / "failures.json").write_text(json.dumps(record, indent=2, default=str) + "\n",
                                          encoding="utf-8")
    if finished:
        try:
            with open(folder / "finished.pkl", "wb") as fh:
                pickle.dump(finished, fh)
        except (pickle.PicklingError, TypeError, AttributeError) as err:
            (folder / "finished.pkl").unlink(missing_ok=True)
            record["finished_not_saved"] = f"{type(err).__name__}: {err}"
            (folder / "failures.json").write_text(json.dumps(record, indent=2, default=str)
                                                  + "\n", encoding="utf-8")
    return folder


def _one_line(name: str, exc: BaseException) -> str:
    record, _ = _failure_record(name, exc)
    where = ", ".join(f"{k} {record[k]}" for k in ("piece", "engine", "trial", "step")
                      if record[k] is not None)
    return f"{name} failed" + (f" ({where})" if where else "") + f": {record['reason']}"


def _compile_first(quiet: bool, executor=None) -> None:
    """Compile (or load) the numba kernels once, before the simulations start.

    The solver's here, before any other worker exists (workers forked later
    inherit them; the others load them from numba's cache); on a local process
    pool, ``refine``'s and the closed loop's at the same time in its first
    worker, so that on two cores a fresh installation's compilations overlap,
    one process per core (and no two processes compile the same kernels).
    """
    import concurrent.futures as cf

    from ofc_mj.sims import framework

    def announce():
        print("ofc-mj: compiling the numba kernels (solver, refine), once per installation "
              "(about 10 s; later runs load them from the cache) ...", file=sys.stderr,
              flush=True)

    timer = None if quiet else threading.Timer(1.5, announce)
    if timer is not None:
        timer.start()
    t0 = time.perf_counter()
    beside = ([executor.submit(framework.compile_beside_solver)]
              if isinstance(executor, cf.ProcessPoolExecutor) else [])
    try:
        seconds = framework.compile_solver()
        if not beside:
            framework.compile_physics()  # here, before any worker imports it
        for future in beside:
            try:
                future.result()
            except Exception:  # noqa: BLE001 - a simulation needing them reports it
                pass
    finally:
        if timer is not None:
            timer.cancel()
    total = time.perf_counter() - t0
    if not quiet and total > 1.5:
        print(f"ofc-mj: kernels compiled in {total:.1f} s (the solver's {seconds:.1f} s"
              + (", refine's and the closed loop's beside it" if beside else "") + ")",
              file=sys.stderr)


def _claims_line(result) -> str:
    states = [c.holds for c in result.claims]
    text = f"{sum(s is True for s in states)}/{len(states)} claims hold"
    if any(s is None for s in states):
        text += f", {sum(s is None for s in states)} untested at this size"
    weak = [c.id for c in result.claims if c.evidence == "no evidence"]
    if weak:
        text += f"; no evidence (competitor satisfies it too): {', '.join(weak)}"
    return text


#: The piece of ``run all`` that checks every plant's linear model against the physics.
_VALIDATION = "validation"


def _cmd_run(args) -> int:
    from ofc_mj import sims
    from ofc_mj.executors import make_executor

    names = _resolve_names(args.names)
    out = _writable_dir(args.out)
    configs = {n: _config(n, args.quick, args.trials, args.engine) for n in names}
    executor_cm = make_executor(workers=args.workers, dask=args.dask)
    try:  # checks the options and the Dask address; a process pool forks on first use
        executor = executor_cm.__enter__()
    except (TypeError, ValueError, ImportError, ConnectionError) as exc:
        raise CLIError(f"ofc-mj run: {exc}") from None
    try:
        _compile_first(args.quiet, executor)  # workers inherit or load the kernels
    except BaseException:
        executor_cm.__exit__(None, None, None)
        raise
    check_plants = args.names == ["all"]  # the report shows the check of every plant too
    progress = None
    if not args.quiet:
        from tqdm import tqdm

        progress = tqdm(total=len(names) + check_plants, unit="piece", file=sys.stderr,
                        desc=("simulations + plant check" if check_plants
                              else "simulations" if len(names) > 1 else names[0]))
    t0 = time.perf_counter()
    run = _Run(out, progress)
    try:
        if len(names) == 1 and not check_plants:
            # one simulation: its own pieces (sweeps) go to the executor
            name = names[0]
            try:
                result = sims.get(name).run(configs[name], seed=args.seed, engine=args.engine,
                                            executor=executor, check_memory=False)
            except (TypeError, ValueError) as exc:
                if not _numerical(exc):
                    raise CLIError(f"ofc-mj run: {name}: {exc}") from None
                run.failed[name] = exc
            except Exception as exc:
                run.failed[name] = exc
            else:
                run.write(name, result)
        else:
            _run_pieces(names, configs, args, executor, run, check_plants)
    finally:
        executor_cm.__exit__(None, None, None)
        if progress is not None:
            progress.close()
    for name, exc in run.failed.items():
        folder = out / f".{name}.failed"
        if name != _VALIDATION and not folder.is_dir():
            folder = _write_failure(out, name, exc)
        kept = "" if name == _VALIDATION else f" (kept: {folder})"
        print(f"ofc-mj run: {_one_line(name, exc)}{kept}", file=sys.stderr)
    written = len(names) - len(set(run.failed) - {_VALIDATION})
    if not args.quiet:
        print(f"{written}/{len(names)} simulations written to {out} "
              f"in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    if check_plants:
        from ofc_mj import report, validate

        path = report.write(out)
        if not args.quiet:
            print(f"report -> {path}", file=sys.stderr)
        if run.checked is not None and not run.checked["passed"]:
            print("ofc-mj run: linear model and physics disagree:\n"
                  + validate.format_table(run.checked), file=sys.stderr)
            return 1
    return 1 if run.failed else 0


class _Run:
    """What a run has written and what failed, written as each piece finishes."""

    def __init__(self, out: Path, progress):
        self.out, self.progress = out, progress
        self.failed: dict[str, BaseException] = {}
        self.checked: dict | None = None  # the plant check's report, once written

    def write(self, name: str, value) -> None:
        """Write a finished piece: a simulation's result (with its figures when they were
        rendered where it ran) or the plant check."""
        from ofc_mj.sims.store import Rendered, write_result

        result = None
        try:
            if name == _VALIDATION:
                from ofc_mj import validate

                report, figures = value
                validate.write(report, self.out, figures=figures)
                self.checked = report
                agree = sum(e["passed"] for e in report["plants"])
                line = (f"plant check: linear model and physics agree for {agree}/"
                        f"{len(report['plants'])} plants -> {self.out / 'validation.json'}")
            else:
                result, figures = ((value.result, value.figures) if isinstance(value, Rendered)
                                   else (value, None))
                folder = write_result(result, self.out, figures=figures)
                line = (f"{name}: {_claims_line(result)}, {result.runtime_s:.1f} s"
                        + (f" (+{result.compile_s:.1f} s compiling)"
                           if result.compile_s > 0.5 else "") + f" -> {folder}")
        except Exception as exc:  # e.g. a figure fails: keep the result itself
            self.failed[name] = exc
            if name != _VALIDATION:
                _write_failure(self.out, name, exc, result=result)
            return
        if self.progress is not None:
            self.progress.update(1)
            self.progress.write(line)


def _run_pieces(names, configs, args, executor, run: _Run, check_plants: bool) -> None:
    """Several simulations (or one with the plant check): each is a piece (results do not
    depend on where it ran), its figures rendered where it ran; with ``check_plants`` the
    plant check is one more."""
    from ofc_mj import sims
    from ofc_mj.executors import Piece, PieceError, run_pieces
    from ofc_mj.sims.store import run_and_render

    # heaviest first (each spec's weight), so that no long piece starts last; the plant
    # check, one of the heaviest, goes first
    order = sorted(names, key=lambda n: -sims.get(n).weight)  # stable: ties keep order
    pieces = [Piece(n, run_and_render, (n, configs[n], args.seed, args.engine, False))
              for n in order]
    if check_plants:
        from ofc_mj import validate

        pieces.insert(0, Piece(_VALIDATION, validate.run_and_render,
                               kwargs={"n_trials": 20 if args.quick else 100, "seed": args.seed,
                                       "quick": args.quick}))
    try:  # each is written as soon as it finishes
        run_pieces(pieces, executor=executor, on_done=run.write)
    except PieceError as exc:
        for n, text in exc.failures.items():
            run.failed[n] = exc.errors.get(n) or RuntimeError(text.strip().splitlines()[-1])


def _numerical(exc: BaseException) -> bool:
    import numpy as np

    return isinstance(exc, np.linalg.LinAlgError)


def _cmd_plot(args) -> int:
    from ofc_mj import plotting, sims
    from ofc_mj.sims.base import ResultError
    from ofc_mj.sims.store import load_result, save_figures

    names = _resolve_names(args.names)
    for name in names:
        folder = args.out / name
        try:
            result = load_result(folder)
        except (FileNotFoundError, ResultError) as exc:
            raise CLIError(f"ofc-mj plot: {exc}") from None
        try:
            with plotting.style():
                figures = sims.get(name).plot(result)
        except KeyError as exc:
            raise CLIError(f"ofc-mj plot: {folder / 'data.npz'}: missing array {exc} "
                           f"(saved by another version of {name}?)") from None
        except (TypeError, ValueError, IndexError) as exc:
            raise CLIError(f"ofc-mj plot: {folder}: the saved result does not fit {name}'s "
                           f"figures ({type(exc).__name__}: {exc})") from None
        written = save_figures(figures, folder)
        print(f"{name}: {len(written)} files -> {folder}")
    return 0


def _cmd_validate(args) -> int:
    from ofc_mj import validate

    out = _writable_dir(args.out)
    kwargs = {"seed": args.seed, "progress": not args.quiet}
    if args.trials is not None:
        kwargs["n_trials"] = args.trials
    report = validate.run(**kwargs)
    path = validate.write(report, out)
    print(validate.format_table(report))
    print(f"-> {path}")
    return 0 if report["passed"] else 1


def main(argv: list[str] | None = None) -> int:
    """Run ``ofc-mj`` with ``argv``; the exit status (see the module docstring)."""
    try:
        args = _parser().parse_args(argv)
        from ofc_mj import mjlog

        mjlog.install()  # MuJoCo's messages into logging and warnings, no MUJOCO_LOG.TXT
        from ofc_mj.reach import cmd_reach

        commands = {"list": _cmd_list, "run": _cmd_run, "plot": _cmd_plot,
                    "validate": _cmd_validate, "render": render_cli.cmd_render,
                    "report": render_cli.cmd_report, "reach": cmd_reach}
        return commands[args.command](args)
    except CLIError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("ofc-mj: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - no traceback reaches a CLI user
        if os.environ.get("OFC_MJ_DEBUG"):
            raise
        last = str(exc).strip().splitlines()
        print(f"ofc-mj: {type(exc).__name__}: {last[-1] if last else ''} "
              "(OFC_MJ_DEBUG=1 shows the traceback)", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
