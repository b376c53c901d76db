"""ofc_mj._jit: the LLVM options of the small-matrix kernels, set only while they compile."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from numba.core import config

from ofc_mj import _jit


def _products(A, B, out):  # (a loop the vectorizer would take: rows of B scaled and added)
    for i in range(A.shape[0]):
        for k in range(B.shape[1]):
            out[i, k] = 0.0
        for j in range(A.shape[1]):
            a = A[i, j]
            for k in range(B.shape[1]):
                out[i, k] += a * B[j, k]
    return out.sum()


def test_options_are_set_inside_and_restored_after():
    before = (config.OPT, config.LOOP_VECTORIZE)
    with _jit.llvm_options():
        assert (int(config.OPT), config.LOOP_VECTORIZE) == (
            _jit.LLVM_OPTIONS["OPT"], _jit.LLVM_OPTIONS["LOOP_VECTORIZE"])
        assert type(config.OPT) is type(before[0])  # numba's own int type
    assert (config.OPT, config.LOOP_VECTORIZE) == before


def test_options_are_restored_when_compilation_fails():
    before = (config.OPT, config.LOOP_VECTORIZE)

    @numba.njit
    def bad(x):
        return x.no_such_attribute

    with pytest.raises(numba.core.errors.TypingError, match="no_such_attribute"):
        _jit.call(bad, np.ones(2))
    assert (config.OPT, config.LOOP_VECTORIZE) == before


def test_call_compiles_once_the_specialisation_a_call_makes():
    kernel = numba.njit(_products)
    rng = np.random.default_rng(0)
    A, B = rng.standard_normal((9, 7)), rng.standard_normal((7, 5))
    _jit.call(kernel, A, B, np.empty((9, 5)))
    _jit.call(kernel, A, B, np.empty((9, 5)))
    kernel(A, B, np.empty((9, 5)))  # a plain call finds it too
    assert len(kernel.signatures) == 1


def test_a_plain_function_is_called():
    """Under NUMBA_DISABLE_JIT=1 the kernels are plain functions: called as they are."""
    assert _jit.call(_products, np.eye(2), np.ones((2, 3)), np.empty((2, 3))) == 6.0


def test_results_are_bit_identical_to_numbas_defaults():
    """The options change the code's speed, never its floating-point operations."""
    ours, default = numba.njit(_products), numba.njit(_products)
    rng = np.random.default_rng(1)
    for rows, inner, cols in [(9, 7, 5), (33, 33, 2), (4, 70, 70), (1, 3, 17)]:
        A, B = rng.standard_normal((rows, inner)), rng.standard_normal((inner, cols))
        out1, out2 = np.empty((rows, cols)), np.empty((rows, cols))
        s1 = _jit.call(ours, A, B, out1)
        s2 = default(A, B, out2)
        assert np.array_equal(out1, out2) and s1 == s2


def test_the_options_reach_llvm_while_a_kernel_compiles(monkeypatch):
    """numba makes its pass managers from these values at each compilation (if a numba
    stops reading them there, the kernels compile with its defaults: this fails)."""
    from numba.core import codegen

    if not hasattr(codegen, "create_pass_builder"):
        pytest.skip("this numba builds its LLVM passes another way")
    seen = []
    real = codegen.create_pass_builder

    def recording(tm, opt, loop_vectorize, slp_vectorize, **kwargs):
        seen.append((opt, loop_vectorize))
        return real(tm, opt=opt, loop_vectorize=loop_vectorize, slp_vectorize=slp_vectorize,
                    **kwargs)

    monkeypatch.setattr(codegen, "create_pass_builder", recording)
    kernel = numba.njit(_products)
    _jit.call(kernel, np.ones((2, 2)), np.ones((2, 2)), np.empty((2, 2)))
    # the full optimisation passes run at -O2 without the loop vectorizer (numba's cheap
    # pre-pass runs at -O0 in any case)
    assert (2, False) in {(int(o), bool(v)) for o, v in seen}
    assert all(not v for _, v in seen)
    assert 3 not in {int(o) for o, _ in seen}
