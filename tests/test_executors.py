"""Pieces on executors: in-process, process pool, Dask LocalCluster; failures by name."""

import concurrent.futures as cf
import json
import math
import os
import socket
import time

import pytest

from ofc_mj import cli, executors
from ofc_mj.executors import Piece, PieceError, make_executor, piece_seed, run_pieces


def _square(x):
    return x * x


def _die(_):
    os._exit(3)  # the worker process dies without raising


def test_in_process_and_pool_give_the_same_ordered_results():
    pieces = [Piece(f"p{i}", _square, (i,)) for i in range(6)]
    here = run_pieces(pieces)
    with make_executor(workers=2) as pool:
        there = run_pieces(pieces, executor=pool)
    assert list(here) == list(there) == [f"p{i}" for i in range(6)]
    assert here == there == {f"p{i}": i * i for i in range(6)}


def test_a_raising_piece_is_named_and_the_rest_are_kept():
    pieces = [Piece("ok", _square, (3,)), Piece("bad", math.sqrt, (-1,))]
    with make_executor(workers=2) as pool:
        with pytest.raises(PieceError, match="1 of 2 pieces failed: bad") as info:
            run_pieces(pieces, executor=pool)
    assert info.value.results == {"ok": 9}
    assert "math domain error" in info.value.failures["bad"]


def test_a_dying_worker_is_reported_by_name():
    pieces = [Piece("dies", _die, (0,))]
    with make_executor(workers=2) as pool:
        with pytest.raises(PieceError, match="dies") as info:
            run_pieces(pieces, executor=pool)
    assert "BrokenProcessPool" in info.value.failures["dies"]


def test_piece_seeds_depend_only_on_seed_and_key():
    assert piece_seed(0, "M", 3) == piece_seed(0, "M", 3)
    assert len({piece_seed(0, "M", k) for k in range(50)}) == 50
    assert piece_seed(1, "M", 3) != piece_seed(0, "M", 3)


@pytest.mark.parametrize("workers", [0, -2, 1.5, True])
def test_bad_worker_counts_are_rejected(workers):
    with pytest.raises(ValueError, match="workers must be a positive integer"):
        with make_executor(workers=workers):
            pass


def test_cli_rejects_zero_workers(capsys, tmp_path):
    assert cli.main(["run", "sim1", "--workers", "0", "--out", str(tmp_path)]) == 2
    assert "expected a positive integer, got 0" in capsys.readouterr().err


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_unreachable_dask_scheduler_fails_fast_with_its_address():
    pytest.importorskip("distributed")
    address = f"tcp://127.0.0.1:{_free_port()}"  # nothing listens there
    t0 = time.monotonic()
    with pytest.raises(ConnectionError, match=address):
        with make_executor(dask=address, timeout=3):
            pass
    assert time.monotonic() - t0 < 30


def test_cli_names_an_unreachable_dask_address(capsys, tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr(executors, "DASK_TIMEOUT_S", 3)
    address = f"tcp://127.0.0.1:{_free_port()}"
    assert cli.main(["run", "sim2", "--quick", "--dask", address, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert address in err and len(err.strip().splitlines()) == 1


def _summary(folder):
    s = json.loads((folder / "summary.json").read_text())
    s.pop("runtime_s")
    return s


def test_dask_local_cluster_gives_the_same_summaries_as_one_process(tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        args = ["run", "sim7", "--quick", "--quiet", "--out"]
        assert cli.main([*args, str(tmp_path / "dask"), "--dask", cluster.scheduler_address]) == 0
    assert cli.main([*args, str(tmp_path / "here"), "--workers", "1"]) == 0
    assert _summary(tmp_path / "dask" / "sim7") == _summary(tmp_path / "here" / "sim7")


def test_process_pool_cli_run_of_several_sims_matches_one_process(tmp_path):
    args = ["run", "sim1", "sim2", "--quick", "--quiet", "--out"]
    assert cli.main([*args, str(tmp_path / "pool"), "--workers", "2"]) == 0
    assert cli.main([*args, str(tmp_path / "here"), "--workers", "1"]) == 0
    for name in ("sim1", "sim2"):
        assert _summary(tmp_path / "pool" / name) == _summary(tmp_path / "here" / name)


def test_executor_type_is_a_real_pool():
    with make_executor(workers=2) as pool:
        assert isinstance(pool, cf.ProcessPoolExecutor)
    with make_executor(workers=1) as none:
        assert none is None


def test_on_done_sees_each_success_once():
    seen = []
    pieces = [Piece("a", _square, (2,)), Piece("bad", math.sqrt, (-1,)), Piece("c", _square, (3,))]
    with make_executor(workers=2) as pool:
        with pytest.raises(PieceError):
            run_pieces(pieces, executor=pool, on_done=lambda n, r: seen.append((n, r)))
    assert sorted(seen) == [("a", 4), ("c", 9)]
