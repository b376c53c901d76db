"""The ofc-mj command line, end to end in temporary folders."""

import json
import os
import subprocess
import sys

import pytest

from ofc_mj import cli, sims


@pytest.fixture
def fake_registry(monkeypatch):
    monkeypatch.syspath_prepend(os.path.dirname(__file__))
    import fake_sim

    sims.register(fake_sim.SPEC)
    yield "fake"
    sims.unregister("fake")


def test_list_names_every_simulation(capsys):
    assert cli.main(["list"]) == 0
    out = capsys.readouterr().out
    for name in sims.names():
        assert name in out


def test_run_writes_summary_data_and_figures(tmp_path, fake_registry):
    assert cli.main(["run", "fake", "--quick", "--out", str(tmp_path), "--quiet"]) == 0
    folder = tmp_path / "fake"
    summary = json.loads((folder / "summary.json").read_text())
    assert {"sim", "seed", "quick", "config", "expected_cost", "metrics", "claims",
            "runtime_s", "versions"} <= summary.keys()
    assert summary["quick"] is True and summary["config"]["n_trials"] == 5
    assert set(summary["metrics"]) == {"linear", "mujoco"}
    assert (folder / "data.npz").is_file()
    # a quick run's figures are PNGs (for looking); `plot` draws every format
    assert (folder / "hist.png").is_file() and not (folder / "hist.svg").exists()
    assert cli.main(["plot", "fake", "--out", str(tmp_path)]) == 0
    assert (folder / "hist.svg").is_file()
    # nothing temporary left behind
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fake"]


def test_trials_seed_and_engine_options(tmp_path, fake_registry):
    args = ["run", "fake", "--trials", "7", "--seed", "3", "--engine", "linear"]
    assert cli.main([*args, "--out", str(tmp_path), "--quiet"]) == 0
    summary = json.loads((tmp_path / "fake" / "summary.json").read_text())
    assert summary["config"]["n_trials"] == 7 and summary["seed"] == 3
    assert list(summary["metrics"]) == ["linear"]


def test_plot_redraws_from_saved_data(tmp_path, fake_registry):
    cli.main(["run", "fake", "--quick", "--out", str(tmp_path), "--quiet"])
    (tmp_path / "fake" / "hist.png").unlink()
    assert cli.main(["plot", "fake", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "fake" / "hist.png").is_file()


def test_failure_leaves_no_complete_looking_folder(tmp_path, fake_registry, monkeypatch):
    import fake_sim

    monkeypatch.setattr(fake_sim.Config, "quick", classmethod(lambda cls: cls(5, True)))
    assert cli.main(["run", "fake", "--quick", "--out", str(tmp_path), "--quiet"]) == 1
    # no complete-looking folder, but the finished result is kept beside it
    assert [p.name for p in tmp_path.iterdir()] == [".fake.failed"]
    kept = tmp_path / ".fake.failed"
    assert json.loads((kept / "summary.json").read_text())["sim"] == "fake"
    record = json.loads((kept / "failures.json").read_text())
    assert "plot failed on purpose" in record["reason"]


def test_rerun_replaces_a_previous_result(tmp_path, fake_registry):
    cli.main(["run", "fake", "--seed", "1", "--quick", "--out", str(tmp_path), "--quiet"])
    cli.main(["run", "fake", "--seed", "2", "--quick", "--out", str(tmp_path), "--quiet"])
    summary = json.loads((tmp_path / "fake" / "summary.json").read_text())
    assert summary["seed"] == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fake"]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["run", "nosuchsim"], "unknown simulation 'nosuchsim'"),
        (["run", "fake", "--trials", "0"], "expected a positive integer, got 0"),
        (["run", "fake", "--trials", "many"], "expected a positive integer, got 'many'"),
        (["run", "fake", "--engine", "gpu"], "invalid choice: 'gpu'"),
        (["plot", "fake"], "no summary.json"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_arguments_give_one_line_and_exit_2(argv, message, capsys, tmp_path, fake_registry):
    if argv[0] in ("run", "plot"):
        argv = [*argv, "--out", str(tmp_path / "out")]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err


def test_unwritable_out_is_reported_before_any_work(tmp_path, fake_registry, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert cli.main(["run", "fake", "--out", str(blocker / "sub"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "cannot write to --out" in err


def test_console_script_entry_point_runs():
    out = subprocess.run([sys.executable, "-m", "ofc_mj.cli", "list"], capture_output=True,
                         text=True, check=True)
    assert out.returncode == 0


def test_a_run_that_is_not_quick_writes_png_and_svg(tmp_path, fake_registry):
    assert cli.main(["run", "fake", "--trials", "7", "--out", str(tmp_path), "--quiet"]) == 0
    assert {p.name for p in (tmp_path / "fake").glob("hist.*")} == {"hist.png", "hist.svg"}
