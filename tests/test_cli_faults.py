"""Faults of the command line: failures keep what finished, damaged results, atomic folders."""

from __future__ import annotations

import json
import os
import pickle
import stat
import subprocess
import sys
import time
import warnings

import numpy as np
import pytest

from ofc_mj import cli, physics, sims
from ofc_mj.sims import store


@pytest.fixture
def fake(monkeypatch):
    monkeypatch.syspath_prepend(os.path.dirname(__file__))
    import fake_sim

    sims.register(fake_sim.SPEC)
    yield "fake"
    sims.unregister("fake")


def test_a_physics_failure_in_one_simulation_is_one_line_and_keeps_what_finished(
        tmp_path, monkeypatch, capsys):
    def fails(task_problem, solution, **kwargs):
        raise physics.PhysicsError("simulated divergence", trials=[3], step=17, partial=None)

    monkeypatch.setattr(physics, "run", fails)
    argv = ["run", "sim1", "--trials", "5", "--workers", "1", "--quiet", "--out", str(tmp_path)]
    assert cli.main(argv) == 1
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    assert "sim1 failed (engine mujoco, trial 3, step 17)" in err
    assert "simulated divergence" in err
    kept = tmp_path / ".sim1.failed"
    record = json.loads((kept / "failures.json").read_text())
    assert record["engine"] == "mujoco" and record["trial"] == 3 and record["step"] == 17
    with open(kept / "finished.pkl", "rb") as fh:
        finished = pickle.load(fh)
    assert set(finished) == {"engine:linear"}
    assert finished["engine:linear"].x.shape[0] == 5
    assert not (tmp_path / "sim1").exists()


def _save_fake(tmp_path, fake):
    assert cli.main(["run", fake, "--quick", "--quiet", "--out", str(tmp_path)]) == 0
    return tmp_path / fake


@pytest.mark.parametrize("damage, message", [
    ("truncate_npz", "data.npz: not a readable .npz archive"),
    ("delete_npz", "data.npz: missing"),
    ("bad_json", "summary.json: invalid JSON at line 1"),
    ("missing_key", "summary.json: missing key 'metrics'"),
    ("missing_array", "data.npz: missing array 'x'"),
])
def test_plot_of_a_damaged_result_is_one_line_naming_the_file(tmp_path, fake, capsys, damage,
                                                               message):
    folder = _save_fake(tmp_path, fake)
    npz, summary = folder / "data.npz", folder / "summary.json"
    if damage == "truncate_npz":
        npz.write_bytes(npz.read_bytes()[:40])
    elif damage == "delete_npz":
        npz.unlink()
    elif damage == "bad_json":
        summary.write_text("{not json")
    elif damage == "missing_key":
        s = json.loads(summary.read_text())
        del s["metrics"]
        summary.write_text(json.dumps(s))
    else:
        np.savez(npz, other=np.zeros(2))
    capsys.readouterr()
    assert cli.main(["plot", fake, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err and "Traceback" not in err


def test_replacing_a_result_is_one_atomic_exchange(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    (a / "which").write_text("a")
    (b / "which").write_text("b")
    if not store._exchange(a, b):
        pytest.skip("renameat2(RENAME_EXCHANGE) is not supported here")
    assert (a / "which").read_text() == "b" and (b / "which").read_text() == "a"


def test_a_rerun_replaces_the_folder_and_cleans_leftovers_of_dead_processes(tmp_path, fake):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = [tmp_path / f".fake.partial-{dead.pid}-abc", tmp_path / f".fake.old-{dead.pid}"]
    live = tmp_path / f".fake.partial-{os.getpid()}-xyz"  # a live process's: kept
    for p in (*stale, live):
        p.mkdir()
    _save_fake(tmp_path, fake)
    first = json.loads((tmp_path / fake / "summary.json").read_text())["seed"]
    assert cli.main(["run", fake, "--quick", "--quiet", "--seed", "5", "--out",
                     str(tmp_path)]) == 0
    assert first == 0
    assert json.loads((tmp_path / fake / "summary.json").read_text())["seed"] == 5
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([fake, live.name])


def test_result_folders_get_the_umask_mode(tmp_path, fake):
    old = os.umask(0o022)
    try:
        folder = _save_fake(tmp_path, fake)
    finally:
        os.umask(old)
    assert stat.S_IMODE(folder.stat().st_mode) == 0o755


def test_two_runs_writing_the_same_out_at_once_both_succeed(tmp_path):
    cmd = [sys.executable, "-m", "ofc_mj.cli", "run", "sim1", "--trials", "20", "--engine",
           "linear", "--workers", "1", "--quiet", "--out", str(tmp_path)]
    procs = [subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    errs = [p.communicate(timeout=300)[1] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], errs
    assert not any("Traceback" in e for e in errs)
    assert json.loads((tmp_path / "sim1" / "summary.json").read_text())["sim"] == "sim1"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sim1"]


def test_help_names_every_option_with_its_default(capsys):
    with pytest.raises(SystemExit):
        cli.main(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "where to execute the controllers" in text
    assert "(default: both)" in text and "(default: ofc_results)" in text
    assert "'.[distributed]'" in text


def test_the_first_compile_is_announced(monkeypatch, capsys):
    from ofc_mj.sims import framework

    monkeypatch.setattr(framework, "compile_solver", lambda: time.sleep(2.0) or 2.0)
    cli._compile_first(quiet=False)
    err = capsys.readouterr().err
    assert "compiling the numba kernels (solver, refine), once per installation" in err
    assert "kernels compiled in 2.0 s (the solver's 2.0 s)" in err


def _slow_compile():
    time.sleep(2.0)
    return 2.0


def test_refine_compiles_in_a_worker_beside_the_solver(monkeypatch, capsys):
    import concurrent.futures as cf

    from ofc_mj.sims import framework

    monkeypatch.setattr(framework, "compile_solver", lambda: time.sleep(2.0) or 2.0)
    monkeypatch.setattr(framework, "compile_beside_solver", _slow_compile)
    t0 = time.perf_counter()
    with cf.ProcessPoolExecutor(2) as pool:
        cli._compile_first(quiet=False, executor=pool)
    assert time.perf_counter() - t0 < 3.9  # side by side, not one after the other
    assert ("(the solver's 2.0 s, refine's and the closed loop's beside it)"
            in capsys.readouterr().err)


def test_the_refine_warm_up_compiles_what_a_real_refine_runs():
    from ofc_mj import _refine_kernels
    from ofc_mj.refine import refine
    from ofc_mj.sims import framework, internal_noise

    def entries():  # the kernels Python calls, and their specialisations
        return {name: len(d.signatures) for name, d in vars(_refine_kernels).items()
                if hasattr(d, "py_func") and not d.targetoptions.get("no_cpython_wrapper")
                and d.targetoptions.get("inline", "never") == "never"}

    framework.compile_refine()
    warmed = entries()
    assert warmed and all(warmed.values()), warmed
    with warnings.catch_warnings():  # five iterations: not converged, and no matter
        warnings.simplefilter("ignore")
        refine(internal_noise.build_task(internal_noise.Config.quick(), 0.5).problem,
               max_iter=5)
    assert entries() == warmed  # nothing new to compile


def test_the_refine_warm_up_leaves_the_solver_to_the_parent():
    # the worker warming refine must not compile the solver too, beside the parent
    code = ("from ofc_mj.sims import framework; framework.compile_refine(); "
            "from ofc_mj import _kernels; assert not _kernels._solve_kernel.signatures")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=300)


def test_an_unexpected_error_is_one_line_without_traceback(monkeypatch, capsys):
    def boom(args):
        raise RuntimeError("something unexpected\nsecond line")

    monkeypatch.setattr(cli, "_cmd_list", boom)
    monkeypatch.delenv("OFC_MJ_DEBUG", raising=False)
    assert cli.main(["list"]) == 1
    err = capsys.readouterr().err.strip()
    assert err == "ofc-mj: RuntimeError: second line (OFC_MJ_DEBUG=1 shows the traceback)"


def test_a_trial_count_that_does_not_fit_in_memory_is_refused_up_front(tmp_path):

    cmd = [sys.executable, "-c",
           "import resource, sys; from ofc_mj import cli; rc = cli.main(sys.argv[1:]); "
           "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss); sys.exit(rc)",
           "run", "sim1", "--trials", "1000000", "--engine", "linear", "--out", str(tmp_path)]
    t0 = time.monotonic()
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert out.returncode == 2, out.stderr
    err = out.stderr.strip()
    assert "\n" not in err and "Traceback" not in err
    assert "sim1 with 1000000 trials needs about" in err
    assert "the largest trial count that fits is about" in err
    assert int(out.stdout.strip()) * 1024 < 2 * 2**30  # peak RSS (kB on Linux)
    assert time.monotonic() - t0 < 120
    assert not (tmp_path / "sim1").exists()


def test_a_trial_count_that_fits_is_not_probed_at_paper_size():
    spec = sims.get("sim1")
    t0 = time.monotonic()
    spec.check_memory(spec.config())  # the paper's size: known to fit, no probe runs
    assert time.monotonic() - t0 < 0.5


@pytest.mark.parametrize("workers", ["1", "2"])
def test_a_figure_failing_in_a_worker_keeps_that_result_and_writes_the_others(
        tmp_path, fake, monkeypatch, capsys, workers):
    import fake_sim

    sims.register(fake_sim.FAILING_SPEC)
    try:
        argv = ["run", fake, "fake_fails", "--quick", "--quiet", "--workers", workers,
                "--out", str(tmp_path)]
        assert cli.main(argv) == 1
    finally:
        sims.unregister("fake_fails")
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "fake_fails failed" in err and "plot failed on purpose" in err
    assert sorted(p.name for p in (tmp_path / fake).iterdir()) == [
        "data.npz", "hist.png", "summary.json"]  # (quick: PNG only)
    kept = tmp_path / ".fake_fails.failed"
    assert json.loads((kept / "summary.json").read_text())["config"]["fail_in_plot"] is True


def _cheap_check(*, n_trials, seed, quick):
    """run all's plant check on one plant (a module-level function: a pool's piece)."""
    from ofc_mj import validate

    report = validate.run(n_trials=2, seed=seed, cases=validate.CASES[:1], nonlinear=())
    return report, validate.render(report, quick=quick)


@pytest.mark.parametrize("workers", ["1", "2"])
def test_run_all_checks_the_plants_as_one_more_piece(tmp_path, fake, monkeypatch, capsys,
                                                     workers):
    from ofc_mj import validate

    monkeypatch.setattr(sims, "names", lambda: [fake])
    monkeypatch.setattr(validate, "run_and_render", _cheap_check)
    assert cli.main(["run", "all", "--quick", "--workers", workers, "--out",
                     str(tmp_path)]) == 0
    printed = capsys.readouterr().out  # a line per finished piece, beside the progress bar
    assert "plant check: linear model and physics agree for 1/1 plants" in printed
    report = json.loads((tmp_path / "validation.json").read_text())
    assert [e["passed"] for e in report["plants"]] == [True]
    assert sorted(p.suffix for p in (tmp_path / "validation").iterdir()) == [".png"]  # quick
    assert (tmp_path / "index.html").is_file() and (tmp_path / fake / "hist.png").is_file()
    from PIL import Image

    from ofc_mj.sims import store

    for png in [*(tmp_path / "validation").iterdir(), tmp_path / fake / "hist.png"]:
        with Image.open(png) as image:  # one quick resolution for every figure of the run
            assert image.info["dpi"] == pytest.approx((store.QUICK_DPI,) * 2, abs=0.01), png


def test_a_multi_simulation_run_starts_the_heaviest_pieces_first(tmp_path, fake, monkeypatch):
    import dataclasses

    import fake_sim

    from ofc_mj import executors

    sims.register(dataclasses.replace(fake_sim.SPEC, name="fake_heavy", weight=9.0))
    submitted = []
    real = executors.run_pieces

    def recording(pieces, **kwargs):
        submitted.extend(p.name for p in pieces)
        return real(pieces, **kwargs)

    monkeypatch.setattr(executors, "run_pieces", recording)
    try:
        assert cli.main(["run", fake, "fake_heavy", "--quick", "--quiet", "--workers", "1",
                         "--out", str(tmp_path)]) == 0
    finally:
        sims.unregister("fake_heavy")
    assert submitted == ["fake_heavy", fake]
