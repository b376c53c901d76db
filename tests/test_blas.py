"""ofc_mj.blas: one BLAS thread inside the context, the previous count restored after."""

from __future__ import annotations

import numpy as np  # noqa: F401 - loads numpy's BLAS
from threadpoolctl import threadpool_info

from ofc_mj import blas


def _counts():
    return [(i["filepath"], i["num_threads"]) for i in threadpool_info() if i["user_api"] == "blas"]


def test_one_thread_inside_and_restored_after():
    before = _counts()
    assert before, "no BLAS library found"
    with blas.one_thread():
        assert all(n == 1 for _, n in _counts())
        with blas.one_thread():  # nested (a closed loop inside a simulation's loop)
            assert all(n == 1 for _, n in _counts())
        assert all(n == 1 for _, n in _counts())
    assert _counts() == before
