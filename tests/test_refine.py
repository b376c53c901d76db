"""ofc_mj.refine: the exact gradient of the expected cost, and the gains that minimise it.

Tolerances, argued once:

* Two recursions of the same moments (refine's non-centred ``E[z z']``, evaluate's mean
  and covariance) differ by rounding only: on these O(1) problems about 1e-15 of the
  cost, so 1e-12 relative.
* Central differences with step ``h`` err by ``h^2/6 |d^3 J|`` (truncation) plus
  ``eps |J| / h`` (rounding): with ``h = 1e-5`` on O(1) gains and costs, about 1e-10 of
  the cost; the adjoint must match to 1e-6 of the gradient's largest entry, a margin
  of 1e4 over that, while a missing or wrong term would show at O(1).
* Monte Carlo: within 4 standard errors of the exact cost (a false alarm once in
  about 16 000 runs for a normal mean).
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from ofc_mj import Problem, refine, simulate, solve
from ofc_mj.controller import ConvergenceWarning, Solution
from ofc_mj.evaluate import evaluate
from ofc_mj.refine import gradient, joint_moments

MC_SE = 4.0


def _psd(rng, k, scale=1.0):
    X = rng.standard_normal((k, k))
    return scale * X @ X.T / k


def random_problem(seed: int, *, E0: bool = True, T: int = 5, n: int = 3, m: int = 2,
                   p: int = 2) -> Problem:
    """A small problem with every noise term (C, C0, D, D0, E0, S1) and a non-zero x1."""
    rng = np.random.default_rng(seed)
    Q = np.stack([_psd(rng, n, 0.3) for _ in range(T)])
    return Problem(
        np.eye(n) + 0.1 * rng.standard_normal((n, n)),
        rng.standard_normal((n, m)),
        rng.standard_normal((p, n)),
        Q,
        0.1 * np.eye(m) + _psd(rng, m, 0.05),
        C=0.3 * rng.standard_normal((2, m, m)),
        C0=0.2 * rng.standard_normal((n, 2)),
        D=0.2 * rng.standard_normal((2, p, n)),
        D0=0.3 * rng.standard_normal((p, p)),
        E0=0.3 * rng.standard_normal((n, n)) if E0 else None,
        x1=rng.standard_normal(n),
        S1=_psd(rng, n, 0.5),
    )


def perturbed(problem: Problem, seed: int, size: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Gains near solve's (a generic point, not a stationary one)."""
    rng = np.random.default_rng(seed)
    sol = solve(problem)
    return (sol.L + size * rng.standard_normal(sol.L.shape),
            sol.K + size * rng.standard_normal(sol.K.shape))


def central_differences(problem: Problem, L: np.ndarray, K: np.ndarray, h: float = 1e-5):
    """dJ/dL, dJ/dK by central differences of evaluate's cost (an independent recursion)."""
    out = []
    for which, G in (("L", L), ("K", K)):
        d = np.zeros_like(G)
        for idx in np.ndindex(G.shape):
            costs = []
            for sign in (1.0, -1.0):
                Gs = G.copy()
                Gs[idx] += sign * h
                args = (Gs, K) if which == "L" else (L, Gs)
                costs.append(evaluate(problem, *args).cost)
            d[idx] = (costs[0] - costs[1]) / (2 * h)
        out.append(d)
    return out


# ------------------------------------------------------------------------------ gradient
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_forward_cost_equals_evaluate(seed):
    pr = random_problem(seed)
    L, K = perturbed(pr, seed)
    ev = evaluate(pr, L, K)
    g = gradient(pr, L, K)
    assert g.cost == pytest.approx(ev.cost, rel=1e-12)
    Z = joint_moments(pr, L, K)
    n = pr.n
    second = ev.x_cov + np.einsum("ti,tj->tij", ev.x_mean, ev.x_mean)
    np.testing.assert_allclose(Z[:, :n, :n], second, rtol=1e-12, atol=1e-12 * np.abs(second).max())


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_gradient_matches_central_differences(seed):
    pr = random_problem(seed)
    L, K = perturbed(pr, seed)
    g = gradient(pr, L, K)
    dL, dK = central_differences(pr, L, K)
    for name, exact, approx in (("L", g.L, dL), ("K", g.K, dK)):
        scale = np.abs(approx).max()
        assert scale > 1e-3, name  # a generic point: the test can fail
        assert np.abs(exact - approx).max() <= 1e-6 * scale, name
    # xhat_T drives no control: the last filter gain has no effect at all
    assert np.all(g.K[-1] == 0.0)


@pytest.mark.parametrize("seed", [3, 4])
def test_gradient_vanishes_at_solve_fixed_point_without_internal_noise(seed):
    pr = random_problem(seed, E0=False)
    sol = solve(pr, tol=1e-13, max_iter=5000)

    def relative(problem, s):  # |dJ/dG| |G| / J: dimensionless
        g = gradient(problem, s.L, s.K)
        return max(np.abs(g.L).max() * np.abs(s.L).max(),
                   np.abs(g.K).max() * np.abs(s.K).max()) / g.cost

    assert relative(pr, sol) < 1e-10
    # with internal noise, the same measure at solve's fixed point is far from zero
    noisy = dataclasses.replace(pr, E0=0.3 * np.eye(pr.n))
    assert relative(noisy, solve(noisy, tol=1e-13, max_iter=5000)) > 1e-4


# ------------------------------------------------------------------------------ refine
def test_refine_changes_nothing_without_internal_noise():
    pr = random_problem(5, E0=False)
    sol = solve(pr)
    r = refine(pr, sol)
    assert r.cost == pytest.approx(sol.cost, rel=1e-12)
    assert r.relative_change == 0.0
    np.testing.assert_array_equal(r.L, sol.L)
    np.testing.assert_array_equal(r.K, sol.K)
    assert r.converged


@pytest.mark.parametrize("seed", [0, 6])
def test_refine_lowers_the_cost_with_internal_noise(seed):
    pr = random_problem(seed)
    sol = solve(pr)
    r = refine(pr)  # starts from solve(pr)
    assert isinstance(r, Solution)
    assert [f.name for f in dataclasses.fields(r)] == [f.name for f in dataclasses.fields(sol)]
    assert r.cost < sol.cost * (1 - 1e-6)
    assert r.relative_change == pytest.approx((sol.cost - r.cost) / sol.cost, rel=1e-9)
    ev = evaluate(pr, r.L, r.K)
    assert r.cost == pytest.approx(ev.cost, rel=1e-12)
    np.testing.assert_allclose(r.x_mean, ev.x_mean, atol=1e-12)
    np.testing.assert_allclose(r.u_mean, -np.einsum("tij,tj->ti", r.L, r.x_mean[:-1]))
    h = r.cost_history
    assert r.iterations == h.size and np.all(np.diff(h) <= 0) and h[0] < sol.cost
    assert r.converged
    assert np.isnan(r.Sx).all() and np.isnan(r.Se).all() and np.isnan(r.s).all()
    assert r.Sx.shape == sol.Sx.shape and r.s.shape == sol.s.shape


def test_refine_from_given_gains_never_raises_the_cost():
    pr = random_problem(7)
    L, K = perturbed(pr, 7, size=0.3)
    start = evaluate(pr, L, K).cost
    with warnings.catch_warnings():
        warnings.simplefilter("error", ConvergenceWarning)
        r = refine(pr, Solution(L=L, K=K, cost=start, cost_history=[start], iterations=1,
                                converged=True, relative_change=0.0, x_mean=np.zeros((5, 3)),
                                u_mean=np.zeros((4, 2)), Sx=np.zeros((5, 3, 3)),
                                Se=np.zeros((5, 3, 3)), s=np.zeros(5)))
    assert r.cost < start
    # one iteration only: not converged, warned, still no higher than the start
    with pytest.warns(ConvergenceWarning, match="did not converge in 1 iteration"):
        one = refine(pr, r, max_iter=1)
    assert one.cost <= r.cost and one.iterations == 1 and not one.converged


def test_refine_is_deterministic():
    pr = random_problem(8)
    a, b = refine(pr), refine(pr)
    for f in ("L", "K", "cost_history", "x_mean"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    assert a.cost == b.cost and a.iterations == b.iterations


def test_monte_carlo_of_refined_gains_agrees_with_their_cost_linear():
    pr = random_problem(9)
    r = refine(pr)
    traj = simulate(pr, r, n_trials=4000, rng=11)
    assert abs(traj.cost_mean - r.cost) < MC_SE * traj.cost_sem


def _viapoint_with_internal_noise(level: float):
    """The README's via-point task (first-order filter, T = 60, state encoding: n = 10),
    with internal noise ``level`` times the notes' sensory scales on every entry."""
    from ofc_mj.sims import internal_noise

    config = internal_noise.Config.quick()
    return internal_noise.build_task(config, level)


def test_monte_carlo_of_refined_gains_agrees_with_their_cost_mujoco():
    from ofc_mj import physics

    tp = _viapoint_with_internal_noise(0.5)
    r = refine(tp.problem)
    assert r.relative_change > 0.05
    mj = physics.run(tp, r, n_trials=1000, rng=12)
    assert abs(mj.cost_mean - r.cost) < MC_SE * mj.cost_sem


def test_one_compiled_specialisation_serves_every_call():
    """The kernel and its leaves are compiled once: every noise term or none, read-only
    gains, each pass (moments, adjoint with and without the gradient, both sweeps)."""
    from ofc_mj import _refine_kernels, _refine_ops

    full = random_problem(10)
    bare = dataclasses.replace(full, C=None, C0=None, D=None, D0=None, E0=None, S1=None)
    for pr in (full, bare):
        sol = solve(pr)
        L, K = sol.L.copy(), sol.K.copy()
        L.flags.writeable = K.flags.writeable = False
        gradient(pr, L, K)
        joint_moments(pr, L, K)
        refine(pr, sol)
    assert len(_refine_kernels._refine_kernel.signatures) == 1
    for module in (_refine_kernels, _refine_ops):
        for name, dispatcher in vars(module).items():
            if hasattr(dispatcher, "signatures"):  # (a leaf loaded with the kernel has none)
                assert len(dispatcher.signatures) <= 1, (module.__name__, name)


# ------------------------------------------------------------------------------ errors
def test_errors():
    pr = random_problem(0)
    sol = solve(pr)
    with pytest.raises(TypeError, match="problem must be an ofc_mj.Problem, got str"):
        refine("problem")
    with pytest.raises(TypeError, match="solution must have gains L and K"):
        refine(pr, object())
    with pytest.raises(ValueError, match=r"solution.L must have shape \(4, 2, 3\)"):
        refine(pr, dataclasses.replace(sol, L=np.zeros((4, 3, 3))))
    with pytest.raises(TypeError, match="tol must be a real number, got str"):
        refine(pr, sol, tol="1e-6")
    with pytest.raises(ValueError, match="tol must be a finite real number > 0, got 0"):
        refine(pr, sol, tol=0.0)
    with pytest.raises(TypeError, match="max_iter must be an integer, got 10.0"):
        refine(pr, sol, max_iter=10.0)
    with pytest.raises(ValueError, match="max_iter must be an integer >= 1, got 0"):
        refine(pr, sol, max_iter=0)
    with pytest.raises(TypeError, match="problem must be an ofc_mj.Problem"):
        gradient(None, sol.L, sol.K)
    with pytest.raises(ValueError, match=r"K must have shape \(4, 3, 2\)"):
        gradient(pr, sol.L, sol.K[:, :2])
    with pytest.raises(ValueError, match="L must be finite"):
        joint_moments(pr, np.full_like(sol.L, np.nan), sol.K)
    with pytest.raises(TypeError, match="K must be a real numeric array"):
        joint_moments(pr, sol.L, "gains")
    with pytest.raises(FloatingPointError, match="overflow"):
        gradient(pr, 1e200 * np.ones_like(sol.L), sol.K)
