"""Tests of ofc_mj.controller.solve: golden kalman_lqg.m data, closed forms, the reference port.

Tolerances: golden data to the README's 1e-9 (cost) and 1e-6 (gains, relative to
the largest entry); comparisons with tests/reference_solver.py at equal
iteration counts to 1e-8 (the same arithmetic in another order, so the
difference is rounding amplified by the conditioning of the gain solves);
exact identities (recursions, closed forms) to 1e-10 relative.  No test here is
statistical.
"""

import dataclasses
import pathlib
import warnings

import numpy as np
import pytest
import scipy.linalg
from reference_solver import kalman_lqg

from ofc_mj import _kernels_ops, controller
from ofc_mj.controller import ConvergenceWarning, Solution, SolverError, solve
from ofc_mj.problem import Problem

GOLDEN = sorted(p.stem for p in (pathlib.Path(__file__).parent / "data").glob("*.json"))


def rel_err(a, b):
    """max|a - b| / max|b| (exact zeros when b is all zeros)."""
    a, b = np.asarray(a), np.asarray(b)
    scale = np.abs(b).max() if b.size else 0.0
    diff = np.abs(a - b).max() if b.size else 0.0
    return diff / scale if scale > 0 else diff


def psd(rng, k, scale=1.0):
    X = rng.standard_normal((k, k))
    return scale * (X @ X.T) / k


def random_problem(seed, *, n=4, m=2, p=3, T=12, noise=True, time_varying=True):
    """A random problem with every noise term and time-varying A, B, H, R (and Q)."""
    rng = np.random.default_rng(seed)
    steps = T - 1 if time_varying else 1

    def stack(make):
        out = np.array([make() for _ in range(steps)])
        return out if time_varying else out[0]

    A = stack(lambda: np.eye(n) + 0.3 * rng.standard_normal((n, n)))
    B = stack(lambda: rng.standard_normal((n, m)))
    H = stack(lambda: rng.standard_normal((p, n)))
    R = stack(lambda: psd(rng, m, 0.5) + 0.1 * np.eye(m))
    Q = np.array([psd(rng, n, 0.3) for _ in range(T)])
    extra = {}
    if noise:
        extra = dict(
            C=0.3 * rng.standard_normal((2, m, m)),
            C0=0.2 * rng.standard_normal((n, 2)),
            D=0.2 * rng.standard_normal((2, p, n)),
            D0=0.3 * rng.standard_normal((p, p)),
            E0=0.1 * rng.standard_normal((n, 2)),
            S1=psd(rng, n, 0.1),
        )
    return Problem(A, B, H, Q, R, x1=rng.standard_normal(n), **extra)


def solve_n(problem, k):
    """Exactly k iterations of solve (the reference's niter=k), warning silenced."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        return solve(problem, max_iter=k, tol=1e-300)


# ----------------------------------------------------------------------------- golden data
@pytest.mark.parametrize("name", GOLDEN)
def test_matches_kalman_lqg_golden(golden, name):
    problem, out = golden(name)
    sol = solve(problem)
    assert sol.converged
    assert abs(sol.cost - out["Cost"]) <= 1e-9 * abs(out["Cost"])
    assert rel_err(sol.K, out["K"]) <= 1e-6
    assert rel_err(sol.L, out["L"]) <= 1e-6
    assert rel_err(sol.x_mean, out["Xa"]) <= 1e-6
    assert rel_err(sol.u_mean, out["Ua"]) <= 1e-6
    # same iterates from the same start (K = L = 0, forward pass first)
    k = min(len(out["Cost_per_iter"]), sol.iterations)
    ref_hist = np.array(out["Cost_per_iter"][:k])
    assert np.all(np.abs(sol.cost_history[:k] - ref_hist) <= 1e-9 * np.abs(ref_hist))


def test_golden_without_multiplicative_noise_converges_in_two_iterations(golden):
    # C = 0: K does not depend on L, so the second iteration repeats the first.
    problem, _ = golden("e1_lqg_viapoint_no_mult_noise")
    sol = solve(problem)
    assert sol.iterations == 2 and sol.relative_change == 0.0


# ----------------------------------------------------------------------------- reference port
@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("k", [1, 3])
def test_matches_reference_port_iteration_by_iteration(seed, k):
    problem = random_problem(seed)
    assert not problem.time_invariant
    ref = kalman_lqg(problem, niter=k)
    sol = solve_n(problem, k)
    assert sol.iterations == k
    assert rel_err(sol.K, ref.K) <= 1e-8
    assert rel_err(sol.L, ref.L) <= 1e-8
    assert np.all(np.abs(sol.cost_history - ref.cost_history) <= 1e-10 * ref.cost_history)
    assert rel_err(sol.x_mean, ref.Xa) <= 1e-8
    assert rel_err(sol.u_mean, ref.Ua) <= 1e-8


def sparse_problem(seed, *, n=8, m=2, p=3, T=14):
    """Time-invariant A with few nonzero entries (the sparse path), every noise term."""
    rng = np.random.default_rng(seed)
    A = np.eye(n) + np.diag(0.1 * rng.standard_normal(n - 1), 1)
    A[0, -1] = 0.3
    pr = random_problem(seed, n=n, m=m, p=p, T=T, time_varying=False)
    return dataclasses.replace(pr, A=A)


def sparse_A(problem):
    """Whether solve() applies the problem's A as a sparse matrix."""
    return controller._operators(problem.A)[0].sparse


def test_operators_hold_the_stack_and_its_transposes():
    """An Operator's F holds each slice and its transpose (after the sparse values);
    a time-invariant stack is one slice, a dense operator has no compressed rows."""
    S = sparse_problem(23).A[0]
    dense = np.arange(1.0, 61.0).reshape(3, 4, 5)
    for M, s, sparse in ((S, 1, True), (np.array([S, 2.0 * S]), 2, True), (dense, 3, False)):
        op, opT = controller._operators(M if M.ndim == 3 else M[None].repeat(4, axis=0))
        assert op.sparse == opT.sparse == sparse and op.F.shape[0] == s
        full = M if M.ndim == 3 else M[None]
        assert np.array_equal(op.M, full) and np.array_equal(opT.M, full.transpose(0, 2, 1))
        assert (op.rows, op.cols) == full.shape[1:] and (opT.rows, opT.cols) == full.shape[:0:-1]
        assert op.csr.shape == ((s, op.rows + 1 + op.F.shape[1] - 2 * op.rows * op.cols)
                                if sparse else (1, 1))  # fmt: skip


@pytest.mark.parametrize("seed", [20, 21])
def test_sparse_dynamics_path_matches_reference_port(seed):
    pr = sparse_problem(seed)
    assert sparse_A(pr) and not sparse_A(random_problem(seed))
    for k in (1, 3):
        ref = kalman_lqg(pr, niter=k)
        sol = solve_n(pr, k)
        assert rel_err(sol.K, ref.K) <= 1e-8
        assert rel_err(sol.L, ref.L) <= 1e-8
        assert np.all(np.abs(sol.cost_history - ref.cost_history) <= 1e-10 * ref.cost_history)


def test_sparse_and_dense_paths_agree(monkeypatch):
    pr = sparse_problem(22)
    sparse = solve(pr)
    monkeypatch.setattr(controller, "SPARSE_DENSITY", 0.0)  # read when a solve starts
    assert not sparse_A(pr)
    dense = solve(pr)
    assert dense.iterations == sparse.iterations
    assert rel_err(dense.K, sparse.K) <= 1e-10 and rel_err(dense.L, sparse.L) <= 1e-10
    assert abs(dense.cost - sparse.cost) <= 1e-12 * sparse.cost


def test_matches_reference_port_converged():
    problem = random_problem(3, n=5, m=3, p=2, T=15)
    sol = solve(problem)
    assert sol.converged
    ref = kalman_lqg(problem, niter=sol.iterations)
    assert rel_err(sol.K, ref.K) <= 1e-8
    assert rel_err(sol.L, ref.L) <= 1e-8
    assert abs(sol.cost - ref.cost) <= 1e-10 * ref.cost


@pytest.mark.parametrize("exact_zero_sensor", [False, True])
def test_singular_innovation_covariance_uses_pseudo_inverse(exact_zero_sensor):
    # S1 = 0 and no D0: W_1 = H S1 H' = 0, so pinv gives K_1 = 0.  With a sensor
    # that reads nothing and has no noise, every W_t has an exactly zero row and
    # column, and pinv ignores that sensor (its column of K is 0).
    rng = np.random.default_rng(4)
    n, m, p, T = 3, 1, 2, 8
    H = rng.standard_normal((p, n))
    D0 = None
    if exact_zero_sensor:
        H[1] = 0.0
        D0 = np.array([[0.5], [0.0]])
    pr = Problem(
        np.eye(n) + 0.2 * rng.standard_normal((n, n)), rng.standard_normal((n, m)), H,
        np.stack([psd(rng, n)] * T), np.eye(m), C=0.4 * np.eye(m), C0=0.3 * np.eye(n),
        D0=D0, x1=np.ones(n),
    )  # fmt: skip
    k = 3
    ref = kalman_lqg(pr, niter=k)
    sol = solve_n(pr, k)
    assert np.all(sol.K[0] == 0.0)
    if exact_zero_sensor:
        assert np.all(sol.K[:, :, 1] == 0.0) and np.all(np.abs(sol.K[1:, :, 0]) > 0)
    assert rel_err(sol.K, ref.K) <= 1e-8
    assert rel_err(sol.L, ref.L) <= 1e-8
    assert abs(sol.cost - ref.cost) <= 1e-10 * ref.cost


@pytest.mark.parametrize("k, rank", [(1, 1), (3, 3), (6, 6), (6, 4), (6, 0)])
def test_gain_solve_equals_pseudo_inverse(k, rank):
    # Cholesky path for well-conditioned W, eigen (Jacobi) pseudo-inverse for
    # singular W; both must give pinvh(W) @ B.  Singular W here has exactly zero
    # rows and columns (in a shuffled order), so the cut-off is not a coin toss.
    rng = np.random.default_rng(100 + 10 * k + rank)
    W = np.zeros((k, k))
    W[:rank, :rank] = psd(rng, rank) + 0.5 * np.eye(rank) if rank else 0.0
    perm = rng.permutation(k)
    W = W[np.ix_(perm, perm)]
    Bm = rng.standard_normal((k, 5))
    got = _kernels_ops._gain_solve(W, Bm)
    want = scipy.linalg.pinvh(W) @ Bm
    assert rel_err(got, want) <= 1e-12
    ill = np.diag([1.0, 1e-9, 1e-12])[: min(k, 3), : min(k, 3)]  # pivots below eps^(1/4)
    b = Bm[: ill.shape[0]]
    assert rel_err(_kernels_ops._gain_solve(ill, b), np.linalg.solve(ill, b)) <= 1e-12


def test_no_sensors_p_zero():
    problem = Problem(
        1.1 * np.eye(3), np.ones((3, 1)), np.zeros((0, 3)), np.stack([np.eye(3)] * 6), np.eye(1),
        C=0.2 * np.eye(1), C0=0.1 * np.eye(3), S1=np.eye(3), x1=np.ones(3),
    )  # fmt: skip
    sol = solve(problem)
    ref = kalman_lqg(problem, niter=sol.iterations)
    assert sol.K.shape == (5, 3, 0)
    assert rel_err(sol.L, ref.L) <= 1e-8
    assert abs(sol.cost - ref.cost) <= 1e-10 * ref.cost


# ----------------------------------------------------------------------------- refactoring guard
def singular_sensor_problem():
    """S1 = 0, a sensor that reads nothing and has no noise: the pseudo-inverse path."""
    rng = np.random.default_rng(4)
    n, m, p, T = 3, 1, 2, 8
    H = rng.standard_normal((p, n))
    H[1] = 0.0
    return Problem(
        np.eye(n) + 0.2 * rng.standard_normal((n, n)), rng.standard_normal((n, m)), H,
        np.stack([psd(rng, n)] * T), np.eye(m), C=0.4 * np.eye(m), C0=0.3 * np.eye(n),
        D0=np.array([[0.5], [0.0]]), x1=np.ones(n),
    )  # fmt: skip


#: (name, problem, solve options) of the solver's reference outputs (see the test below).
REFERENCE_CASES = [
    *[(f"tv{seed}", lambda seed=seed: random_problem(seed), {}) for seed in range(3)],
    ("ti_dense", lambda: random_problem(3, time_varying=False), {}),
    ("ti_sparse", lambda: sparse_problem(20), {}),
    ("m1_p1", lambda: random_problem(5, n=5, m=1, p=1, T=10), {}),
    ("no_noise", lambda: random_problem(6, noise=False), {}),
    ("two_iterations", lambda: random_problem(7), dict(max_iter=2)),
    ("long_history", lambda: random_problem(1, T=8), dict(tol=1e-300, max_iter=70)),
    ("pseudo_inverse", singular_sensor_problem, {}),
]
REFERENCE_FIELDS = ("L", "K", "cost_history", "x_mean", "u_mean", "Sx", "Se", "s")


@pytest.mark.parametrize(
    "name, make, options", REFERENCE_CASES, ids=[case[0] for case in REFERENCE_CASES]
)
def test_outputs_equal_those_of_the_solver_before_its_refactoring(name, make, options):
    # tests/data/solver_reference_outputs.npz holds solve()'s outputs for these cases as
    # computed by the solver of commit bf4c699 (before its kernels were restructured for
    # compilation time and speed; the same arithmetic is meant to be kept): every noise
    # term, time-varying and invariant, sparse and dense operators, m = p = 1, a history
    # grown past 64 iterations, the pseudo-inverse gain path.  Equal to 1e-15 of each
    # array's largest entry (on the machine that made them they are bit for bit equal).
    ref = np.load(pathlib.Path(__file__).parent / "data" / "solver_reference_outputs.npz")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        sol = solve(make(), **options)
    assert sol.iterations == ref[f"{name}.cost_history"].size
    for field in REFERENCE_FIELDS:
        want = ref[f"{name}.{field}"]
        assert getattr(sol, field).shape == want.shape, field
        assert rel_err(getattr(sol, field), want) <= 1e-15, field


def test_one_compiled_specialisation_serves_every_kind_of_problem():
    # The driver passes the kernel C-contiguous float64 (and uint64) arrays of fixed
    # writability whatever the problem: time-varying or invariant, sparse or dense, with
    # or without each noise term, from an init, stopped at max_iter, or failing.
    from ofc_mj import _kernels

    problems = [
        random_problem(0),
        random_problem(1, time_varying=False),
        sparse_problem(20),
        random_problem(2, noise=False),
        random_problem(5, n=5, m=1, p=1, T=10),
    ]
    for pr in problems:
        solve(pr, init=solve(pr))
    with pytest.warns(ConvergenceWarning):
        solve(problems[0], max_iter=1)
    base = random_problem(9, noise=False, time_varying=False)
    for A, S1 in ((1e200 * np.eye(4), np.eye(4)), (1e120 * np.eye(4), None)):
        with pytest.raises(SolverError):
            solve(dataclasses.replace(base, A=A, S1=S1, D0=np.eye(3)))
    assert len(_kernels._solve_kernel.signatures) == 1
    for module in (_kernels, _kernels_ops):
        for name in dir(module):
            dispatcher = getattr(module, name)
            if hasattr(dispatcher, "signatures"):
                assert len(dispatcher.signatures) <= 1, (module.__name__, name)


# ----------------------------------------------------------------------------- independent checks
def exact_expected_cost(problem, K, L):
    """E[sum x'Qx + sum u'Ru] for gains (K, L), by propagating E[z z'] of z = [x; xhat]."""
    n = problem.n
    mu = problem.x1
    Z = np.kron(np.ones((2, 2)), np.outer(mu, mu))
    Z[:n, :n] += problem.S1
    J = 0.0
    for t in range(problem.T - 1):
        A, B, H = problem.A[t], problem.B[t], problem.H[t]
        J += np.trace(problem.Q[t] @ Z[:n, :n]) + np.trace(L[t].T @ problem.R[t] @ L[t] @ Z[n:, n:])
        Phi = np.block([[A, -B @ L[t]], [K[t] @ H, A - B @ L[t] - K[t] @ H]])
        Zn = Phi @ Z @ Phi.T
        for Ci in problem.C:  # x gets -B C_i L xhat eps_i
            G = np.zeros((2 * n, 2 * n))
            G[:n, n:] = -B @ Ci @ L[t]
            Zn += G @ Z @ G.T
        for Di in problem.D:  # xhat gets K D_i x eps_i
            G = np.zeros((2 * n, 2 * n))
            G[n:, :n] = K[t] @ Di
            Zn += G @ Z @ G.T
        Zn[:n, :n] += problem.C0 @ problem.C0.T
        Zn[n:, n:] += K[t] @ problem.D0 @ problem.D0.T @ K[t].T + problem.E0 @ problem.E0.T
        Z = Zn
    return J + np.trace(problem.Q[-1] @ Z[:n, :n])


@pytest.mark.parametrize("k", [1, None])
def test_cost_is_the_exact_expected_cost_of_the_gains(k):
    problem = random_problem(5)
    sol = solve(problem) if k is None else solve_n(problem, k)
    assert abs(sol.cost - exact_expected_cost(problem, sol.K, sol.L)) <= 1e-10 * sol.cost


def test_cost_to_go_satisfies_backward_recursion():
    pr = random_problem(6)
    sol = solve(pr)
    K, L, Sx, Se, s = sol.K, sol.L, sol.Sx, sol.Se, sol.s
    T = pr.T
    assert np.array_equal(Sx[-1], pr.Q[-1]) and np.all(Se[-1] == 0) and s[-1] == 0
    CC, EE, DD = pr.C0 @ pr.C0.T, pr.E0 @ pr.E0.T, pr.D0 @ pr.D0.T
    for t in range(T - 1):
        A, B, H, R = pr.A[t], pr.B[t], pr.H[t], pr.R[t]
        Sx1, Se1 = Sx[t + 1], Se[t + 1]
        M = R + B.T @ Sx1 @ B + sum(c.T @ B.T @ (Sx1 + Se1) @ B @ c for c in pr.C)
        assert rel_err(M @ L[t], B.T @ Sx1 @ A) <= 1e-10  # L_t = M^-1 B' Sx A
        F = A - K[t] @ H
        want_Sx = pr.Q[t] + A.T @ Sx1 @ (A - B @ L[t])
        want_Sx = want_Sx + sum(d.T @ K[t].T @ Se1 @ K[t] @ d for d in pr.D)
        want_Se = A.T @ Sx1 @ B @ L[t] + F.T @ Se1 @ F
        want_s = s[t + 1] + np.trace(Sx1 @ CC) + np.trace(Se1 @ (K[t] @ DD @ K[t].T + EE + CC))
        assert rel_err(Sx[t], want_Sx) <= 1e-10
        assert rel_err(Se[t], want_Se) <= 1e-10
        assert abs(s[t] - want_s) <= 1e-10 * abs(want_s)
    cost = pr.x1 @ Sx[0] @ pr.x1 + np.trace((Sx[0] + Se[0]) @ pr.S1) + s[0]
    assert abs(sol.cost - cost) <= 1e-12 * cost


def test_mean_path_follows_closed_loop():
    pr = random_problem(7)
    sol = solve(pr)
    x, xs, us = pr.x1, [pr.x1], []
    for t in range(pr.T - 1):
        us.append(-sol.L[t] @ x)
        x = pr.A[t] @ x + pr.B[t] @ us[-1]
        xs.append(x)
    assert rel_err(sol.x_mean, np.array(xs)) <= 1e-12
    assert rel_err(sol.u_mean, np.array(us)) <= 1e-12


def test_long_horizon_gains_equal_algebraic_riccati_solutions():
    # C = D = E0 = 0: control and filter Riccati recursions decouple; far from the
    # ends the gains are the stationary LQR gain and the predictor-form Kalman gain.
    rng = np.random.default_rng(8)
    n, m, p, T = 4, 2, 2, 300
    A = np.eye(n) + 0.2 * rng.standard_normal((n, n))
    B, H = rng.standard_normal((n, m)), rng.standard_normal((p, n))
    Qc, R = psd(rng, n) + 0.1 * np.eye(n), psd(rng, m) + 0.1 * np.eye(m)
    C0, D0 = 0.3 * rng.standard_normal((n, n)), 0.5 * np.eye(p)
    pr = Problem(A, B, H, np.stack([Qc] * T), R, C0=C0, D0=D0, S1=np.eye(n), x1=np.ones(n))
    sol = solve(pr)
    assert sol.iterations == 2

    P = scipy.linalg.solve_discrete_are(A, B, Qc, R)
    L_are = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    V, W = D0 @ D0.T, C0 @ C0.T  # SiE' = A SiE A' - A SiE H'(H SiE H' + V)^-1 H SiE A' + W
    S = scipy.linalg.solve_discrete_are(A.T, H.T, W, V)
    K_are = A @ S @ H.T @ np.linalg.inv(H @ S @ H.T + V)
    # Riccati iterates approach the fixed point like rho^(2t), rho the closed-loop
    # spectral radius: after T - 1 steps the distance is far below the 1e-10 asserted.
    rho = max(np.abs(np.linalg.eigvals(A - B @ L_are)).max(),
              np.abs(np.linalg.eigvals(A - K_are @ H)).max())  # fmt: skip
    assert rho ** (2 * (T - 1)) < 1e-20
    assert rel_err(sol.L[0], L_are) <= 1e-10
    assert rel_err(sol.K[-1], K_are) <= 1e-10


def test_scalar_two_step_problem_by_hand():
    # T = 2: one control u_1 = -L x1 (xhat_1 = x1 exactly); minimising
    # E[q1 x_1^2 + r u^2 + q2 x_2^2] with x_2 = a x_1 + b u (1 + c eps) + c0 xi gives
    #   L = a b q2 / (r + b^2 q2 (1 + c^2)),
    #   cost = q1 (mu^2 + s1) + q2 (a^2 s1 + c0^2) + mu^2 (r L^2 + q2 (a - b L)^2 + q2 b^2 c^2 L^2).
    a, b, c, c0, h, d, d0 = 1.2, 0.7, 0.5, 0.3, 0.8, 0.4, 0.6
    q1, q2, r, mu, s1 = 0.5, 2.0, 0.3, 1.5, 0.25
    pr = Problem(
        [[a]], [[b]], [[h]], [[[q1]], [[q2]]], [[r]],
        C=[[c]], C0=[[c0]], D=[[d]], D0=[[d0]], x1=[mu], S1=[[s1]],
    )  # fmt: skip
    sol = solve(pr)
    L = a * b * q2 / (r + b**2 * q2 * (1 + c**2))
    cost = (
        q1 * (mu**2 + s1) + q2 * (a**2 * s1 + c0**2)
        + mu**2 * (r * L**2 + q2 * (a - b * L) ** 2 + q2 * b**2 * c**2 * L**2)
    )  # fmt: skip
    # K_1 = a S1 h / (h^2 S1 + d0^2 + d^2 E[x_1^2]),  E[x_1^2] = S1 + mu^2
    K = a * s1 * h / (h**2 * s1 + d0**2 + d**2 * (s1 + mu**2))
    assert sol.L[0, 0, 0] == pytest.approx(L, rel=1e-12)
    assert sol.K[0, 0, 0] == pytest.approx(K, rel=1e-12)
    assert sol.cost == pytest.approx(cost, rel=1e-12)
    assert sol.Sx[0, 0, 0] == pytest.approx(q1 + a * q2 * (a - b * L), rel=1e-12)
    assert sol.Se[0, 0, 0] == pytest.approx(a * q2 * b * L, rel=1e-12)
    assert sol.s[0] == pytest.approx(q2 * c0**2, rel=1e-12)
    assert np.allclose(sol.x_mean[:, 0], [mu, (a - b * L) * mu], rtol=1e-12)


# ----------------------------------------------------------------------------- iteration
def test_cost_history_converges(golden):
    problem, _ = golden("a_viapoint_first_order")
    sol = solve(problem)
    assert sol.converged and sol.relative_change < 1e-10
    assert sol.iterations == len(sol.cost_history) and sol.cost == sol.cost_history[-1]
    steps = np.abs(np.diff(sol.cost_history))
    assert steps[-1] <= 1e-10 * sol.cost
    assert np.all(steps[1:4] < steps[:3])  # geometric decrease of the early changes
    # the default tolerance leaves the gains where further iterations do not move them
    tighter = solve(problem, tol=1e-13)
    assert rel_err(sol.L, tighter.L) <= 1e-9 and rel_err(sol.K, tighter.K) <= 1e-9


def test_init_from_solution_or_gains(golden):
    problem, _ = golden("d1_random_n4_T30")
    sol = solve(problem)
    again = solve(problem, init=sol)
    assert again.converged and again.iterations == 2
    assert rel_err(again.L, sol.L) <= 1e-9 and rel_err(again.K, sol.K) <= 1e-9
    from_array = solve(problem, init=np.asarray(sol.L))
    assert np.array_equal(from_array.L, again.L)


def test_non_convergence_warns(golden):
    problem, _ = golden("a_viapoint_first_order")
    with pytest.warns(ConvergenceWarning, match=r"did not converge in 1 iteration.*relative chan"):
        sol = solve(problem, max_iter=1)
    assert not sol.converged and sol.iterations == 1
    with pytest.warns(ConvergenceWarning, match=r"did not converge in 3 iteration") as rec:
        sol = solve(problem, max_iter=3)
    assert f"relative change {sol.relative_change:.3g}" in str(rec[0].message)


# ----------------------------------------------------------------------------- errors
def test_overflow_in_forward_pass_raises():
    # huge A and an uncertain initial state: A S1 A' overflows at the first step.
    pr = random_problem(9, noise=False, time_varying=False)
    pr = dataclasses.replace(pr, A=1e200 * np.eye(4), S1=np.eye(4), D0=np.eye(3))
    with pytest.raises(SolverError, match=r"forward pass: non-finite .* time step t=1 "):
        solve(pr)


def test_overflow_in_backward_pass_raises():
    # no noise, S1 = 0: the filter is exact (K = 0, finite); the cost-to-go
    # Sx = Q + A' Sx A overflows going back from T.
    pr = random_problem(10, noise=False, time_varying=False)
    pr = dataclasses.replace(pr, A=1e120 * np.eye(4), D0=np.eye(3))
    with pytest.raises(SolverError, match=r"backward pass: non-finite .* time step t=\d+") as exc:
        solve(pr)
    assert isinstance(exc.value, np.linalg.LinAlgError)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(tol=0.0), "tol must be a finite real number > 0, got 0"),
        (dict(tol=-1e-3), "tol must be a finite real number > 0"),
        (dict(tol=float("nan")), "tol must be a finite real number > 0, got nan"),
        (dict(max_iter=0), "max_iter must be an integer >= 1, got 0"),
        (dict(init=np.zeros((3, 2, 4))), r"init must have shape \(11, 2, 4\), got \(3, 2, 4\)"),
        (dict(init=np.full((11, 2, 4), np.nan)), r"init must be finite; entry \(0, 0, 0\) is nan"),
    ],
)  # fmt: skip
def test_bad_argument_values_raise_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        solve(random_problem(0), **kwargs)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(tol="1e-8"), "tol must be a real number, got str '1e-8'"),
        (dict(max_iter=2.5), "max_iter must be an integer, got 2.5"),
        (dict(max_iter=True), "max_iter must be an integer, got bool True"),
        (dict(init="gains"), "init must be a real numeric array, got str 'gains'"),
    ],
)  # fmt: skip
def test_bad_argument_types_raise_type_error(kwargs, match):
    with pytest.raises(TypeError, match=match):
        solve(random_problem(0), **kwargs)


def test_init_from_a_solution_of_another_problem_raises():
    other = solve(random_problem(0, T=6))
    with pytest.raises(ValueError, match=r"init.L must have shape \(11, 2, 4\), got \(5, 2, 4\)"):
        solve(random_problem(0), init=other)


def test_problem_must_be_a_problem():
    with pytest.raises(TypeError, match="problem must be an ofc_mj.Problem, got dict"):
        solve({})


# ----------------------------------------------------------------------------- Solution
def test_solution_is_frozen_with_read_only_arrays():
    pr = random_problem(11, T=6)
    sol = solve(pr)
    assert isinstance(sol, Solution)
    T, n, m, p = pr.T, pr.n, pr.m, pr.p
    shapes = dict(L=(T - 1, m, n), K=(T - 1, n, p), x_mean=(T, n), u_mean=(T - 1, m),
                  Sx=(T, n, n), Se=(T, n, n), s=(T,), cost_history=(sol.iterations,))  # fmt: skip
    for name, shape in shapes.items():
        arr = getattr(sol, name)
        assert arr.shape == shape, name
        with pytest.raises(ValueError, match="read-only"):
            arr[...] = 0.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        sol.cost = 0.0
    assert np.array_equal(sol.Sx, np.swapaxes(sol.Sx, 1, 2))
    assert "converged=True" in repr(sol)
