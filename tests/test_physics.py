"""Tests of ofc_mj.physics: the LQG closed loop executed in MuJoCo (mujoco.batch)."""

from __future__ import annotations

import dataclasses
import types

import mujoco
import mujoco.batch
import numpy as np
import pytest

from ofc_mj import controller, linearize, physics, plants, tasks
from ofc_mj.mjlog import MuJoCoWarning
from ofc_mj.simulate import draw_noise

#: Required agreement of the two engines for plants whose step is affine, with the
#: linear model from finite differences (mjd_transitionFD): the brief's 1e-6 relative.
#: (linearize's documented FD error is ~1e-13; measured deviations are 1e-15..1e-11.)
AGREE_RTOL = 1e-6


def linearized(plant):
    nv = plant.nv
    x0 = plant.x0
    return linearize.linearize(plant, qpos=x0[:nv], qvel=x0[nv : 2 * nv], act=x0[2 * nv :])


def point_mass_problem(filter_order=1, *, T=30, delay=0, S1=False):
    pm = plants.load("point_mass_2d", filter_order=filter_order)
    task = tasks.Task(T, [tasks.point(pm, T // 2, [0.1, 0.05]), tasks.point(pm, T, [0.2, 0.0])],
                      r=0.002)
    x1 = pm.x0.copy()
    x1[:2] = [0.02, -0.01]
    cov = np.diag(np.r_[0.04**2, 0.04**2, np.zeros(pm.nx - 2)]) if S1 else None
    return tasks.build(linearized(pm), pm, task, tasks.NoiseModel(0.4, 0.4), delay=delay,
                       x1=x1, S1=cov)


def two_masses_problem(T=30):
    pl = plants.load("two_masses_1d")
    x1 = pl.x0.copy()
    x1[:2] = [-0.1, 0.1]
    task = tasks.Task(T, [tasks.difference(pl, T, 0, 1)], r=0.002)
    return tasks.build(linearized(pl), pl, task, tasks.NoiseModel(0.4, 0.4), x1=x1)


def arm_problem(M=2, T=30, delay=0):
    arm = plants.load("telescopic_arm", M=M)
    P = 0.3 * M
    task = tasks.Task(T, [tasks.endpoint(arm, T // 2, P + 0.1), tasks.endpoint(arm, T, P)],
                      r=2e-5, stop=None)
    return tasks.build(linearized(arm), arm, task, tasks.NoiseModel(0.5, 0.5), delay=delay)


def throwing_problem(T=30, release=20):
    thr = plants.load("throwing_2d")
    idx = np.r_[thr.position_index, thr.velocity_index]
    land = tasks.linear(thr, release, [[1, 0, 0.5, 0], [0, 1, 0, 0.5]], idx, [2.2, 0.0])
    task = tasks.Task(T, [land], r=0.002)
    return tasks.build(linearized(thr), thr, task, tasks.NoiseModel(0.4, 0.4), release=release)


CASES = {
    "point_mass_first_order": lambda: point_mass_problem(1),
    "point_mass_second_order_delay4_S1": lambda: point_mass_problem(2, delay=4, S1=True),
    "two_masses_1d": two_masses_problem,
    "telescopic_arm_M2_gravity": arm_problem,
    "telescopic_arm_M3_delay2": lambda: arm_problem(3, delay=2),
    "throwing_release": throwing_problem,
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_physics_equals_linear_simulator(case):
    tp = CASES[case]()
    sol = controller.solve(tp.problem)
    cmp = physics.compare(tp, sol, n_trials=6, rng=3)
    assert cmp.n_trials == 6 and cmp.horizon == tp.problem.T
    assert cmp.max_rel_state_deviation < AGREE_RTOL, cmp.where
    assert cmp.max_rel_control_deviation < AGREE_RTOL
    # the runs are not trivial: the states move and the noise acts
    assert np.ptp(cmp.physics.x[:, :, 0]) > 0.01
    assert np.std(cmp.physics.x[:, -1, 0]) > 0
    np.testing.assert_allclose(cmp.physics.cost, cmp.linear.cost, rtol=AGREE_RTOL)


def test_throwing_ball_follows_hand_until_release_then_flies():
    tp = throwing_problem(T=30, release=20)
    traj = physics.run(tp, controller.solve(tp.problem), n_trials=3, rng=0)
    pl = tp.plant
    x = tp.plant_states(traj.x)
    ball, hand = pl.ball_position_index, pl.position_index
    bv, hv = pl.ball_velocity_index, pl.velocity_index
    np.testing.assert_array_equal(x[:, :20][..., ball], x[:, :20][..., hand])
    # after release (x_20 = index 19) constant velocity: p_{20+k} = p_20 + k dt v_20 (Euler)
    k = np.arange(11)
    pred = x[:, 19, None][..., ball] + k[None, :, None] * 0.01 * x[:, 19, None][..., bv]
    np.testing.assert_allclose(x[:, 19:][..., ball], pred, rtol=1e-13, atol=1e-15)
    assert np.abs(x[:, -1][..., ball] - x[:, -1][..., hand]).max() > 1e-3
    np.testing.assert_array_equal(x[:, 19:][..., bv], np.repeat(x[:, 19:20][..., bv], 11, 1))
    assert np.abs(x[:, 19][..., hv]).max() > 0


def test_process_estimation_and_state_dependent_noise():
    tp = point_mass_problem(1)
    P = tp.problem
    n, nx = P.n, tp.nx
    C0 = np.zeros((n, 2))
    C0[2, 0] = C0[3, 1] = 0.01  # velocity noise on the plant
    E0 = 0.001 * np.eye(n)[:, :3]
    D = 0.1 * P.H[0][None]  # state-dependent sensory noise
    tpn = dataclasses.replace(tp, problem=dataclasses.replace(P, C0=C0, E0=E0, D=D))
    cmp = physics.compare(tpn, controller.solve(tpn.problem), n_trials=4, rng=5)
    assert cmp.max_rel_state_deviation < AGREE_RTOL
    # C0 on a non-plant entry (the constant) cannot be applied in MuJoCo
    bad = np.zeros((n, 1))
    bad[nx, 0] = 1.0
    tpb = dataclasses.replace(tp, problem=dataclasses.replace(P, C0=bad))
    with pytest.raises(ValueError, match="C0 must act on the plant state only"):
        physics.run(tpb, controller.solve(tp.problem), n_trials=2, rng=0)


def test_compare_horizon_truncates():
    tp = arm_problem()
    cmp = physics.compare(tp, controller.solve(tp.problem), n_trials=2, rng=1, horizon=10)
    assert cmp.horizon == 10 and cmp.physics.T == 10 and cmp.linear.T == 10
    trial, step, name = cmp.where
    assert 0 <= trial < 2 and 1 <= step <= 10 and name in tp.state_names
    assert cmp.scale.shape == (tp.problem.n,)
    with pytest.raises(ValueError, match="horizon must be an integer >= 2 and <= 30, got 31"):
        physics.compare(tp, controller.solve(tp.problem), n_trials=2, rng=1, horizon=31)


def test_determinism_and_thread_count():
    tp = point_mass_problem(2, delay=4, S1=True)
    sol = controller.solve(tp.problem)
    a = physics.run(tp, sol, n_trials=5, rng=11, nthread=1)
    b = physics.run(tp, sol, n_trials=5, rng=11, nthread=2)
    c = physics.run(tp, sol, noise=draw_noise(tp.problem, 5, 11))
    for other in (b, c):
        for f in ("x", "xhat", "u", "y", "cost"):
            np.testing.assert_array_equal(getattr(a, f), getattr(other, f), f)
    d = physics.run(tp, sol, n_trials=5, rng=12)
    assert not np.array_equal(a.x, d.x)
    # the buffer holds the actual sensor readings, initially those of x_1 (reading R8)
    buf = tp.buffer_states(a.x)  # (N, T, d, p)
    s1 = a.x[:, 0, tp.sensor_index[:2]]  # positions of x_1 (first two sensors)
    np.testing.assert_array_equal(buf[:, 0, :, :2], np.repeat(s1[:, None], 4, axis=1))
    # y_t = the oldest slot (reading of x_{t-4}) + D0 omega_t
    omega = draw_noise(tp.problem, 5, 11).omega
    np.testing.assert_allclose(a.y - buf[:, :-1, 0], omega @ tp.problem.D0.T, rtol=1e-12,
                               atol=1e-15)
    # and the slots shift: the newest slot of x_{t+1} is the oldest of x_{t+4}
    np.testing.assert_array_equal(buf[:, 1:-3, 3], buf[:, 4:, 0])
    # MuJoCo's timing: the slot written in the step from x_t holds the sensors of x_t
    np.testing.assert_array_equal(buf[:, 1:, 3, :2], a.x[:, :-1, :2])


def test_second_order_batch_equals_callback_loop():
    """Batch (callback removed) + advance_activations == mj_step with the callback."""
    tp = point_mass_problem(2)
    pl = tp.plant
    assert plants.is_act_dyn_callback_installed()
    noise = draw_noise(tp.problem, 3, 2)
    traj = physics.run(tp, controller.solve(tp.problem), noise=noise)
    assert plants.is_act_dyn_callback_installed()  # restored after the run
    C = tp.problem.C
    data = mujoco.MjData(pl.model)
    for k in range(3):
        pl.set_state(data, tp.plant_states(traj.x[k, 0]))
        for t in range(tp.problem.T - 1):
            u = traj.u[k, t]
            ctrl = u.copy()
            for i in range(C.shape[0]):
                ctrl += noise.eps[k, t, i] * (u @ C[i].T)
            data.ctrl[:] = ctrl
            mujoco.mj_step(pl.model, data)
            np.testing.assert_array_equal(pl.get_state(data), tp.plant_states(traj.x[k, t + 1]))


def test_user_dyntype_without_callback_leaves_act_unchanged():
    pl = plants.load("point_mass_2d", filter_order=2)
    with plants.act_dyn_callback_uninstalled():
        batch = mujoco.batch.Batch(pl.model, 2, 1)
        act = batch.bind("act")
        act[:] = [[1.0, 2.0, 3.0, 4.0], [0.5, -1.0, 2.0, 0.0]]
        before = act.copy()
        batch.bind("ctrl")[:] = 7.0
        batch.step()
        np.testing.assert_array_equal(act, before)
        # while the force used the (last) activation f
        np.testing.assert_allclose(batch.bind("qvel"), 0.01 * before[:, [1, 3]], rtol=1e-15)


@pytest.fixture
def mujoco_log_in_tmp(tmp_path):
    """MuJoCo writes its warnings to ./MUJOCO_LOG.TXT: send them to tmp_path instead."""
    old = mujoco.MjLogConfig.get()
    cfg = mujoco.MjLogConfig.get()
    cfg.logfile = str(tmp_path / "MUJOCO_LOG.TXT")
    cfg.set()
    try:
        yield tmp_path / "MUJOCO_LOG.TXT"
    finally:
        old.set()


def test_fault_in_one_trial_names_trial_and_step(mujoco_log_in_tmp):
    tp = point_mass_problem(1)
    sol = controller.solve(tp.problem)
    noise = draw_noise(tp.problem, 4, 0)
    ok = physics.run(tp, sol, noise=noise)
    eps = noise.eps.copy()
    eps[2, 5, 0] = 1e15  # trial 2, step 6 (index 5): ctrl ~ 1e14 > mjMAXVAL
    assert np.abs(ok.u[2, 5]).max() * 0.4 * 1e15 > 1e11
    bad = dataclasses.replace(noise, eps=eps)
    with (pytest.warns(MuJoCoWarning, match="unstable"),  # MuJoCo's own message, routed
          pytest.raises(physics.PhysicsError, match="trial 2 at step 6") as info):
        physics.run(tp, sol, noise=bad)
    exc = info.value
    assert (exc.trial, exc.step) == (2, 6) and exc.trials.tolist() == [2]
    assert "mjWARN_BADCTRL" in exc.reason
    part = exc.partial
    assert part.x.shape == (4, 6, tp.problem.n) and part.u.shape == (4, 5, 2)
    np.testing.assert_array_equal(part.x, ok.x[:, :6])
    np.testing.assert_array_equal(part.y, ok.y[:, :5])


def test_unstable_gains_raise_with_partial_results(mujoco_log_in_tmp):
    tp = point_mass_problem(2)
    sol = controller.solve(tp.problem)
    # positive feedback through the estimate: xhat_{t+1} = (A + 1e3 B 1') xhat blows up
    L = np.full(sol.L.shape, -1e3)
    gains = types.SimpleNamespace(L=L, K=np.zeros_like(sol.K))
    with (pytest.warns(MuJoCoWarning, match="unstable"),
          pytest.raises(physics.PhysicsError, match="trial 0 ") as info):
        physics.run(tp, gains, n_trials=3, rng=0)
    exc = info.value
    assert exc.trials.tolist() == [0, 1, 2] and 1 < exc.step < tp.problem.T
    assert exc.partial.T == exc.step and np.all(np.isfinite(exc.partial.x))
    assert plants.is_act_dyn_callback_installed()  # restored after the failure too


def test_validation_errors():
    tp = point_mass_problem(1)
    sol = controller.solve(tp.problem)
    with pytest.raises(ValueError, match=r"solution.L must have shape \(29, 2, 7\)"):
        physics.run(tp, types.SimpleNamespace(L=sol.L[1:], K=sol.K), n_trials=2, rng=0)
    with pytest.raises(TypeError, match="solution must have gains L and K"):
        physics.run(tp, object(), n_trials=2, rng=0)
    with pytest.raises(ValueError, match="pass either n_trials"):
        physics.run(tp, sol)
    with pytest.raises(ValueError, match="rng is required"):
        physics.run(tp, sol, n_trials=2)
    with pytest.raises(ValueError, match="n_trials must be an integer >= 1, got 0"):
        physics.run(tp, sol, n_trials=0, rng=0)
    noise = draw_noise(tp.problem, 3, 0)
    with pytest.raises(ValueError, match="n_trials = 2 disagrees with noise"):
        physics.run(tp, sol, noise=noise, n_trials=2)
    with pytest.raises(ValueError, match="not both"):
        physics.run(tp, sol, noise=noise, rng=0)
    other = draw_noise(point_mass_problem(1, T=20).problem, 3, 0)
    with pytest.raises(ValueError, match="Noise.eps must have shape"):
        physics.run(tp, sol, noise=other)
    with pytest.raises(TypeError, match="task_problem must be a TaskProblem, got Problem"):
        physics.run(tp.problem, sol, n_trials=2, rng=0)
    with pytest.raises(ValueError, match="nthread must be an integer >= 1, got -1"):
        physics.run(tp, sol, n_trials=2, rng=0, nthread=-1)
    with pytest.raises(TypeError, match="nthread must be an integer, got 1.5"):
        physics.run(tp, sol, n_trials=2, rng=0, nthread=1.5)
    # the same argument errors as the linear engine (one resolve_noise)
    with pytest.raises(TypeError, match="noise must be a Noise, got dict"):
        physics.run(tp, sol, noise={"x1": 0})
    with pytest.raises(TypeError, match="n_trials must be an integer, got 2.5"):
        physics.run(tp, sol, n_trials=2.5, rng=0)
    same = physics.run(tp, sol, noise=noise, n_trials=3)
    np.testing.assert_array_equal(same.x, physics.run(tp, sol, noise=noise).x)


# ------------------------------------------------------------ compiled activation callback
SECOND_ORDER = [("point_mass_2d", {"filter_order": 2}), ("two_masses_1d", {}),
                ("throwing_2d", {})]


def _batch_trajectory(plant, act0, ctrl, *, nthread, compiled):
    """(N, S, nq+nv+na) states and (N, S, nsensordata) sensors of a batch under ``ctrl``."""
    from ofc_mj import mjstep

    N, S = ctrl.shape[:2]
    states, sensors = [], []
    with mjstep.open_batch(plant.model, N, nthread, compiled=compiled) as sim:
        assert sim.compiled is compiled
        sim.set_state(np.zeros((N, plant.model.nq)), np.zeros((N, plant.nv)), act0)
        for t in range(S):
            sim.step(ctrl[:, t])
            states.append(np.concatenate([sim.qpos, sim.qvel, sim.act], axis=1))
            sensors.append(sim.sensordata.copy())
    return np.stack(states, 1), np.stack(sensors, 1)


@pytest.mark.parametrize(("name", "params"), SECOND_ORDER)
def test_compiled_cascades_equal_python_path_and_mj_step(name, params):
    """In-step compiled callback == Python path == mj_step loop with the Python callback."""
    pl = plants.load(name, **params)
    rng = np.random.default_rng(5)
    N, S = 7, 25
    act0 = rng.standard_normal((N, pl.model.na))
    ctrl = rng.standard_normal((N, S, pl.model.nu))
    ref, ref_s = _batch_trajectory(pl, act0, ctrl, nthread=1, compiled=False)
    for nthread in (1, 3):
        got, got_s = _batch_trajectory(pl, act0, ctrl, nthread=nthread, compiled=True)
        assert np.array_equal(got, ref) and np.array_equal(got_s, ref_s)
    assert plants.is_act_dyn_callback_installed()  # the Python callback is back
    data = mujoco.MjData(pl.model)
    for k in range(N):
        mujoco.mj_resetData(pl.model, data)
        data.act[:] = act0[k]
        for t in range(S):
            data.ctrl[:] = ctrl[k, t]
            mujoco.mj_step(pl.model, data)
            assert np.array_equal(np.concatenate([data.qpos, data.qvel, data.act]), ref[k, t])


@pytest.mark.parametrize("order", [2, 1])
def test_run_compiled_equals_python_path_for_any_thread_count(order, monkeypatch):
    from ofc_mj import actdyn_c

    tp = point_mass_problem(order, delay=2)
    sol = controller.solve(tp.problem)
    noise = draw_noise(tp.problem, 9, 4)
    runs = [physics.run(tp, sol, noise=noise, nthread=k) for k in (1, 2, 4)]
    monkeypatch.setenv(actdyn_c.ENV_SWITCH, "0")
    runs.append(physics.run(tp, sol, noise=noise, nthread=2))
    for r in runs[1:]:
        for field in ("x", "xhat", "u", "y", "cost"):
            assert np.array_equal(getattr(r, field), getattr(runs[0], field))


def test_fly_compiled_equals_python_path(monkeypatch):
    from ofc_mj import actdyn_c
    from ofc_mj.sims import throw

    pl = plants.load("throwing_2d")
    rng = np.random.default_rng(8)
    x = np.tile(pl.x0, (6, 1))
    x[:, : pl.nv] += 0.01 * rng.standard_normal((6, pl.nv))
    x[:, 2 * pl.nv :] = rng.standard_normal((6, pl.model.na))
    compiled = throw.fly(pl, x, 40, nthread=2)
    monkeypatch.setenv(actdyn_c.ENV_SWITCH, "0")
    assert np.array_equal(throw.fly(pl, x, 40, nthread=1), compiled)
    assert np.any(compiled[:, -1, 2 * pl.nv :] != x[:, 2 * pl.nv :])  # the activations moved


def test_compiled_callback_not_used_without_cascades():
    from ofc_mj import actdyn_c, mjstep

    pl = plants.load("point_mass_2d", filter_order=1)
    assert not actdyn_c.needs_compiled_callback(pl)
    with mjstep.open_batch(pl.model, 2, 1) as sim:
        assert not sim.compiled and mujoco.get_mjcb_act_dyn() is None
    assert actdyn_c.needs_compiled_callback(plants.load("two_masses_1d"))


def test_unavailable_compiled_callback_falls_back_with_one_warning(monkeypatch):
    from ofc_mj import actdyn_c

    monkeypatch.setattr(actdyn_c, "_loaded", actdyn_c.CompiledActDynUnavailable("forced"))
    monkeypatch.setattr(actdyn_c, "_warned", set())
    pl = plants.load("two_masses_1d")
    rng = np.random.default_rng(1)
    act0, ctrl = rng.standard_normal((3, pl.model.na)), rng.standard_normal((3, 10, pl.model.nu))
    with pytest.warns(RuntimeWarning, match="advanced in Python.*forced"):
        fallback = _fallback_trajectory(pl, act0, ctrl)
    monkeypatch.setattr(actdyn_c, "_loaded", None)
    compiled, _ = _batch_trajectory(pl, act0, ctrl, nthread=2, compiled=True)
    assert np.array_equal(fallback, compiled)


def _fallback_trajectory(plant, act0, ctrl):
    """As _batch_trajectory with compiled requested, when it must fall back."""
    from ofc_mj import mjstep

    N, S = ctrl.shape[:2]
    out = []
    with mjstep.open_batch(plant.model, N, 2) as sim:
        assert not sim.compiled
        sim.set_state(np.zeros((N, plant.model.nq)), np.zeros((N, plant.nv)), act0)
        for t in range(S):
            sim.step(ctrl[:, t])
            out.append(np.concatenate([sim.qpos, sim.qvel, sim.act], axis=1))
    return np.stack(out, 1)


def test_wrong_compiled_step_is_caught_at_the_first_step(monkeypatch):
    """A callback that passes the install checks but steps wrongly: warned, results exact."""
    import ctypes

    from ofc_mj import actdyn_c, mjstep

    do_nothing = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p,
                                  ctypes.c_int)(lambda m, d, i: 0.0)
    monkeypatch.setattr(actdyn_c, "compiled_callback", lambda: do_nothing)
    monkeypatch.setattr(actdyn_c, "verify_for_model", lambda model, callback=None: None)
    monkeypatch.setattr(actdyn_c, "_verified", set())
    monkeypatch.setattr(actdyn_c, "_warned", set())
    pl = plants.load("point_mass_2d", filter_order=2)
    rng = np.random.default_rng(2)
    act0, ctrl = rng.standard_normal((4, pl.model.na)), rng.standard_normal((4, 12, pl.model.nu))
    ref, _ = _batch_trajectory(pl, act0, ctrl, nthread=1, compiled=False)
    out = []
    with pytest.warns(RuntimeWarning, match="differed from advance_activations"):
        with mjstep.open_batch(pl.model, 4, 2) as sim:
            assert sim.compiled
            sim.set_state(np.zeros((4, 2)), np.zeros((4, 2)), act0)
            for t in range(12):
                sim.step(ctrl[:, t])
                out.append(np.concatenate([sim.qpos, sim.qvel, sim.act], axis=1))
            assert not sim.compiled and mujoco.get_mjcb_act_dyn() is None
    assert np.array_equal(np.stack(out, 1), ref)
    assert plants.is_act_dyn_callback_installed()


def test_compiled_callback_layout_and_direct_call():
    from ofc_mj import actdyn_c

    off = actdyn_c.struct_offsets("mjModel")
    assert off["opt"] > 0 and off["actuator_dynprm"] > off["actuator_dyntype"]
    callback = actdyn_c.compiled_callback()
    for name, params in SECOND_ORDER:
        actdyn_c.verify_for_model(plants.load(name, **params), callback)


def test_install_check_rejects_a_wrong_callback(monkeypatch):
    import ctypes

    from ofc_mj import actdyn_c, mjstep

    do_nothing = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p,
                                  ctypes.c_int)(lambda m, d, i: 0.0)
    monkeypatch.setattr(actdyn_c, "compiled_callback", lambda: do_nothing)
    monkeypatch.setattr(actdyn_c, "_verified", set())
    monkeypatch.setattr(actdyn_c, "_warned", set())
    pl = plants.load("throwing_2d")
    with pytest.warns(RuntimeWarning, match="differs from the Python callback"):
        with mjstep.open_batch(pl.model, 2, 1) as sim:
            assert not sim.compiled and mujoco.get_mjcb_act_dyn() is None


def test_callback_removed_between_steps_is_noticed(monkeypatch):
    from ofc_mj import actdyn_c, mjstep

    monkeypatch.setattr(actdyn_c, "_warned", set())
    pl = plants.load("two_masses_1d")
    rng = np.random.default_rng(3)
    act0, ctrl = rng.standard_normal((3, pl.model.na)), rng.standard_normal((3, 8, pl.model.nu))
    ref, _ = _batch_trajectory(pl, act0, ctrl, nthread=1, compiled=False)
    out = []
    with mjstep.open_batch(pl.model, 3, 2) as sim:
        assert sim.compiled
        sim.set_state(np.zeros((3, pl.model.nq)), np.zeros((3, pl.nv)), act0)
        for t in range(8):
            if t == 4:
                mujoco.set_mjcb_act_dyn(None)  # as another thread closing its batch would
                with pytest.warns(RuntimeWarning, match="changed while the batch was open"):
                    sim.step(ctrl[:, t])
            else:
                sim.step(ctrl[:, t])
            out.append(np.concatenate([sim.qpos, sim.qvel, sim.act], axis=1))
        assert not sim.compiled
    assert np.array_equal(np.stack(out, 1), ref)
