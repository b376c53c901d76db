"""Tests of the closed loop's step machinery (ofc_mj.physics_loop, physics_blocks, kernels).

The loop forms every matrix product with numpy and leaves the element loops to
compiled kernels over a time-first block of steps: its trajectories must be the
bits of the plain per-term numpy loop below, for any number of trials and batch
threads, and a fault anywhere in a block must keep the steps before it.
"""

from __future__ import annotations

import dataclasses
import faulthandler
import gc
import multiprocessing
import os

import numpy as np
import pytest
from test_physics import arm_problem, point_mass_problem, throwing_problem

from ofc_mj import controller, mjstep, physics, physics_blocks, physics_kernels
from ofc_mj.noise import Noise, initial_states
from ofc_mj.simulate import draw_noise

FIELDS = ("x", "xhat", "u", "y", "cost")


def reference_run(tp, sol, noise):
    """The closed loop as per-term numpy statements, strided (trials, steps, .) arrays."""
    prob, buf = tp.problem, tp.buffer_layout
    N, T, n = noise.n_trials, prob.T, prob.n
    nv, nx, sidx = tp.plant.model.nv, tp.nx, np.asarray(tp.sensor_index)
    x, xhat = np.empty((N, T, n)), np.empty((N, T, n))
    u, y = np.empty((N, T - 1, prob.m)), np.empty((N, T - 1, prob.p))
    x[:, 0], xhat[:, 0] = initial_states(prob, noise), prob.x1
    with mjstep.open_batch(tp.plant.model, N, 1) as sim, np.errstate(all="ignore"):
        sim.set_state(x[:, 0, :nv], x[:, 0, nv : 2 * nv], x[:, 0, 2 * nv : nx])
        sim.forward()
        if buf.d:
            x[:, 0, buf.slice] = np.tile(sim.sensordata[:, sidx], (1, buf.d))
        for t in range(T - 1):
            ut = -(xhat[:, t] @ sol.L[t].T)
            ct = ut.copy()
            for i in range(prob.C.shape[0]):
                ct += noise.eps[:, t, i, None] * (ut @ prob.C[i].T)
            sim.step(ct)
            if prob.C0.shape[1]:
                dx = noise.xi[:, t] @ prob.C0[:nx].T
                sim.qpos += dx[:, :nv]
                sim.qvel += dx[:, nv : 2 * nv]
                sim.act += dx[:, 2 * nv :]
            s = sim.sensordata[:, sidx]
            yt = x[:, t, buf.oldest].copy() if buf.d else s.copy()
            if prob.D0.shape[1]:
                yt += noise.omega[:, t] @ prob.D0.T
            if prob.D.shape[0]:
                yt += np.einsum("nc,cij,nj->ni", noise.eps_y[:, t], prob.D, x[:, t])
            y[:, t], u[:, t] = yt, ut
            xn = x[:, t + 1]
            xn[:, :nv], xn[:, nv : 2 * nv], xn[:, 2 * nv : nx] = sim.qpos, sim.qvel, sim.act
            xn[:, nx : buf.n] = x[:, t, nx : buf.n]
            if buf.d:
                xn[:, buf.shift_target] = x[:, t, buf.shift_source]
                xn[:, buf.newest] = s
            yt -= xhat[:, t] @ prob.H[t].T
            h = xhat[:, t] @ prob.A[t].T
            h += ut @ prob.B[t].T
            h += yt @ sol.K[t].T
            if prob.E0.shape[1]:
                h += noise.eta[:, t] @ prob.E0.T
            xhat[:, t + 1] = h
        cost = physics_blocks.cost(prob, x, u)
    return dict(x=x, xhat=xhat, u=u, y=y, cost=cost)


def noisy(tp):
    """The task with process, estimation and state-dependent sensory noise added."""
    P = tp.problem
    rng = np.random.default_rng(7)
    C0 = np.zeros((P.n, 2))
    C0[: tp.nx] = 1e-3 * rng.standard_normal((tp.nx, 2))
    E0 = 1e-3 * rng.standard_normal((P.n, 3))
    D = 0.1 * np.stack([P.H[0], 0.5 * P.H[0]]) if tp.delay == 0 else P.D
    return dataclasses.replace(tp, problem=dataclasses.replace(P, C0=C0, E0=E0, D=D))


CASES = {
    "first_order": lambda: point_mass_problem(1, T=40),
    "second_order_delay4": lambda: point_mass_problem(2, T=40, delay=4, S1=True),
    "first_order_all_noise": lambda: noisy(point_mass_problem(1, T=40)),
    "arm_delay2_all_noise": lambda: noisy(arm_problem(3, T=36, delay=2)),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_loop_gives_the_bits_of_the_numpy_loop(case):
    tp = CASES[case]()
    sol = controller.solve(tp.problem)
    for N in (3, 2 * physics.SIMS_PER_THREAD + 5):
        noise = draw_noise(tp.problem, N, 4)
        ref = reference_run(tp, sol, noise)
        for nthread in (1, 2):
            got = physics.run(tp, sol, noise=noise, nthread=nthread)
            for f in FIELDS:
                np.testing.assert_array_equal(getattr(got, f), ref[f], f"{f}, N={N}")


def test_throwing_on_one_thread_equals_two():
    tp = throwing_problem(T=40, release=25)
    sol = controller.solve(tp.problem)
    noise = draw_noise(tp.problem, 2 * physics.SIMS_PER_THREAD, 1)
    a = physics.run(tp, sol, noise=noise, nthread=1)
    b = physics.run(tp, sol, noise=noise, nthread=2)
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), f)


@pytest.mark.filterwarnings("ignore::ofc_mj.mjlog.MuJoCoWarning")
@pytest.mark.parametrize("step", [1, physics_blocks.BLOCK, physics_blocks.BLOCK + 1, 37])
def test_fault_anywhere_in_a_block_keeps_the_steps_before(step):
    tp = point_mass_problem(1, T=40)
    sol = controller.solve(tp.problem)
    noise = draw_noise(tp.problem, 2 * physics.SIMS_PER_THREAD, 0)
    ok = physics.run(tp, sol, noise=noise, nthread=2)
    eps = noise.eps.copy()
    eps[5, step - 1, 0] = 1e300  # trial 5: a huge control at this step (MuJoCo's BADCTRL)
    with pytest.raises(physics.PhysicsError, match=f"trial 5 at step {step} ") as info:
        physics.run(tp, sol, noise=dataclasses.replace(noise, eps=eps), nthread=2)
    part = info.value.partial
    assert part.x.shape[1] == step and part.u.shape[1] == step - 1
    for f in ("x", "xhat", "u", "y"):
        np.testing.assert_array_equal(getattr(part, f), getattr(ok, f)[:, : getattr(part, f)
                                                                       .shape[1]], f)
    np.testing.assert_array_equal(part.cost, physics_blocks.cost(tp.problem, part.x, part.u))


def test_work_buffer_reused_across_sizes():
    small, big = point_mass_problem(1, T=20), point_mass_problem(2, T=40, delay=4)
    sols = {id(tp): controller.solve(tp.problem) for tp in (small, big)}
    first = physics.run(small, sols[id(small)], n_trials=7, rng=3)
    physics.run(big, sols[id(big)], n_trials=300, rng=3)
    again = physics.run(small, sols[id(small)], n_trials=7, rng=3)
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(first, f), getattr(again, f), f)


def test_block_copies_transpose_the_first_two_axes():
    rng = np.random.default_rng(0)
    a = rng.standard_normal((5, 9, 3))[:, 2:7]  # (trials, steps, k), a strided view
    out = np.empty((5, 5, 3))
    physics_kernels.to_time_first(a, out)
    np.testing.assert_array_equal(out, a.transpose(1, 0, 2))
    back = np.zeros((5, 11, 3))
    physics_kernels.to_trials_first(out, back[:, 4:9])
    np.testing.assert_array_equal(back[:, 4:9], a)
    assert not back[:, :4].any() and not back[:, 9:].any()


def test_draws_in_any_layout_give_the_same_bits():
    """Noise arrays of other layouts (Fortran order, strided views, broadcast) are
    staged time-first like C-ordered ones: the same trajectories bit for bit."""
    tp = CASES["first_order_all_noise"]()
    sol = controller.solve(tp.problem)
    noise = draw_noise(tp.problem, 2 * physics.SIMS_PER_THREAD + 3, 5)
    ref = physics.run(tp, sol, noise=noise, nthread=2)

    def relaid(a, how):
        if how == "fortran":
            return np.asfortranarray(a)
        wide = np.zeros((a.shape[0], a.shape[1], 2 * a.shape[2] + 1))  # every other column
        wide[:, :, 1::2] = a
        return wide[:, :, 1::2]

    for how in ("fortran", "strided"):
        odd = dataclasses.replace(noise, **{k: relaid(getattr(noise, k), how)
                                            for k in physics_blocks.DRAWS})
        got = physics.run(tp, sol, noise=odd, nthread=2)
        for f in FIELDS:
            np.testing.assert_array_equal(getattr(got, f), getattr(ref, f), f"{f}, {how}")
    zeros = Noise.zeros(tp.problem, 3)
    broadcast = Noise(**{k: np.broadcast_to(0.0, getattr(zeros, k).shape)
                         for k in ("x1", *physics_blocks.DRAWS)})
    a = physics.run(tp, sol, noise=zeros, nthread=1)
    b = physics.run(tp, sol, noise=broadcast, nthread=1)
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), f"{f}, broadcast zeros")


def test_trajectories_are_fresh_read_only_trials_first_arrays():
    tp = point_mass_problem(1, T=30)
    sol = controller.solve(tp.problem)
    a = physics.run(tp, sol, n_trials=9, rng=2)
    b = physics.run(tp, sol, n_trials=9, rng=3)  # the work buffer of a is reused
    P = tp.problem
    assert a.x.shape == (9, P.T, P.n) and a.u.shape == (9, P.T - 1, P.m)
    assert a.y.shape == (9, P.T - 1, P.p)
    for f in FIELDS:
        assert not getattr(a, f).flags.writeable, f
        assert not np.shares_memory(getattr(a, f), getattr(b, f)), f
    np.testing.assert_array_equal(a.x, physics.run(tp, sol, n_trials=9, rng=2).x)


def test_split_trials_covers_every_trial_once_and_raises_the_helpers_errors():
    seen = np.zeros(11, dtype=int)

    def mark(i0, i1):
        seen[i0:i1] += 1

    for parts in (1, 2):
        seen[:] = 0
        physics_blocks.split_trials(mark, 11, parts)
        np.testing.assert_array_equal(seen, 1)

    def fail_second_half(i0, i1):
        if i0 > 0:
            raise RuntimeError("helper failed")

    with pytest.raises(RuntimeError, match="helper failed"):
        physics_blocks.split_trials(fail_second_half, 11, 2)


def _small_run():
    """A closed-loop run on two batch threads: its costs."""
    tp = point_mass_problem(1, T=20)
    res = physics.run(tp, controller.solve(tp.problem), n_trials=40, rng=1, nthread=2)
    return res.cost.tolist()


def _run_in_child(queue, collect):
    faulthandler.dump_traceback_later(100, exit=True)  # a hang says where
    if collect:
        gc.collect()  # garbage the parent left is freed here
    queue.put(_small_run())


def _child_runs_as_here(*, collect: bool = False, before_fork=None) -> None:
    """A forked child's small run ends and gives this process's numbers.
    ``before_fork()`` runs with the garbage collector off, just before the fork."""
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    gc.disable()
    try:
        if before_fork is not None:
            before_fork()
        child = ctx.Process(target=_run_in_child, args=(queue, collect))
        child.start()
    finally:
        gc.enable()
    child.join(timeout=120)
    alive = child.is_alive()
    if alive:
        child.kill()
    assert not alive and child.exitcode == 0
    assert queue.get(timeout=10) == _small_run()


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_a_forked_child_copies_with_its_own_helper_thread():
    """The copy helper of the parent is started; a forked child (process pools) starts
    its own instead of waiting on the parent's, which does not exist there."""
    physics_blocks.split_trials(lambda i0, i1: None, 4, 2)  # the parent's helper runs
    _child_runs_as_here()


class _Cycle:
    """An object that only the garbage collector frees (it refers to itself)."""

    def __init__(self, sim):
        self.me, self.sim = self, sim


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_a_forked_child_never_destroys_a_batch_of_its_parent():
    """A batch that only the garbage collector would free (left in a reference cycle, as
    a traceback's frames leave one) is inherited by a forked child; MuJoCo's destructor
    joins the batch's threads, which exist only in the parent (the child aborted), so
    the child keeps it."""
    tp = point_mass_problem(1, T=20)
    with mjstep.open_batch(tp.plant.model, 8, 2) as sim:
        sim.step()
    cycle = [_Cycle(sim)]
    del sim
    _child_runs_as_here(collect=True, before_fork=cycle.clear)  # the cycle: garbage
