r"""MuJoCo plants of the supplementary notes (point masses, throwing hand, telescopic arm).

Every plant is an MJCF model with ``dt = 0.01`` s, MuJoCo's semi-implicit
``Euler`` integrator, slide joints only (``nq == nv``), no contacts, and
actuators that pull and push (``ctrllimited="false"``).  The plant state is

.. math::  x = [\mathrm{qpos}\ (n_v);\ \mathrm{qvel}\ (n_v);\ \mathrm{act}\ (n_a)]

in absolute coordinates (joint ``ref`` makes ``qpos`` the physical position or
length).  One MuJoCo step from :math:`x_t` with ``ctrl = u_t`` is, per 1-D mass
with total generalised force :math:`F_t`,

.. math::  v_{t+1} = v_t + \Delta t\, F_t / m, \qquad p_{t+1} = p_t + \Delta t\, v_{t+1}

(semi-implicit: the notes' explicit Euler has :math:`p_{t+1} = p_t + \Delta t\, v_t`;
the two differ by :math:`\Delta t^2 F_t/m` in position).  Forces use the
activations of time *t* (``actearly`` is off).

**Control units (ERRATA 6).**  ``ctrl`` is the notes' *u*.  A first-order filter
obeys :math:`f_{t+1} = a f_t + u_t`, :math:`a = e^{-\Delta t/\tau}`.  It is MuJoCo's
``filterexact`` (:math:`\mathrm{act}_{t+1} = a\,\mathrm{act}_t + (1-a) u_t`) with a
force gain :math:`1/(1-a)`; so the state holds :math:`\mathrm{act} = (1-a) f` and
the force is ``Plant.force_gain * x[Plant.force_index]``.

**Second-order filter (ERRATA 7).**  :math:`g_{t+1} = a_1 g_t + u_t`,
:math:`f_{t+1} = a_2 f_t + g_t`, :math:`\tau_1 = \tau_2 = 40` ms, the force (and the
force sensor) is *f*.  MuJoCo has no such filter; the actuators are declared
``dyntype="user" actdim="2" dynprm="tau1 tau2 2002"`` (``2002`` =
:data:`CASCADE_MARKER`, by which ofc_mj recognises its own actuators), with
``act = [g, f]`` per actuator because MuJoCo's force uses the *last* activation
element of an actuator.  Their activation dynamics come from a Python callback
(``mujoco.set_mjcb_act_dyn``) that sets

.. math::  \dot{\mathrm{act}} = (\mathrm{target} - \mathrm{act})/\Delta t,\quad
           \mathrm{target} = [a_1 g + u;\ a_2 f + g],

so that MuJoCo's Euler update ``act + dt * act_dot`` is the discrete cascade
(exact up to rounding, ~1e-16 relative).  The callback is installed by
:func:`load` for plants that need it and delegates any actuator that is not an
ofc_mj cascade to the callback that was installed before it.  Without any
callback MuJoCo leaves a ``user`` actuator's ``act_dot`` at 0, so the
activations stay frozen: ``mujoco.batch.Batch`` (C threads) refuses Python
callbacks, so a batched executor runs Batch inside
:func:`act_dyn_callback_uninstalled` and writes the next activations itself with
:func:`advance_activations` (the same floating-point operations as the
callback, hence the same numbers).  Conversely, MuJoCo's compiler runs the
actuator dynamics before a Python model exists, so compiling (``MjModel.from_xml_*``,
``MjSpec.compile``) a model with ``user`` actuators fails while any Python
``mjcb_act_dyn`` is installed: :func:`load` compiles with the callback removed,
and other code must do the same inside :func:`act_dyn_callback_uninstalled`.

**Throwing (ERRATA 11).**  The ball of ``throwing_2d`` is its own body with its
own slide joints, free of any force.  Until release the executor calls
:meth:`Plant.attach_ball` (or :meth:`Plant.attach_ball_state` on state arrays)
at the initial state and after every step, which copies the hand's
``qpos``/``qvel`` into the ball's joints; afterwards the ball flies at constant
velocity, so ``k`` steps after release it is at ``p + k dt v`` exactly.  (An
equality constraint would be soft in MuJoCo, hence not exact.)  The linear model
of the ball rows is that free flight.

**Telescopic arm (Figure 1).**  ``M`` nested 1 kg bodies slide along a vertical
pole under gravity 9.8 m/s^2; body *i* is a child of body *i-1* on a slide joint
``X<i>`` with ``ref = 0.3`` so ``qpos[i-1]`` is the length :math:`X_i` and the
end-effector height is :math:`X_1 + \dots + X_M` (``Plant.endpoint @ x``).
``2M-1`` actuators act on fixed tendons: single-joint :math:`X_i` (points
*i-1:i*, rest length 0.3 m) and double-joint :math:`X_{i-1}+X_i` (points
*i-2:i*, rest length 0.6 m), each tendon with stiffness 50 N/m and damping
10 N s/m and an explicit ``springlength`` (a fixed tendon has no usable default),
each actuator a first-order ``filterexact`` filter of 40 ms with gain
:math:`1/(1-a)`.  MuJoCo's ``Euler`` integrates only *joint* damping implicitly;
tendon damping enters explicitly (checked in 4.0.1: ``v' = v + dt qacc`` with the
damping force at *t*), which is stable here (``dt b / m = 0.1``) and is exactly
what :mod:`ofc_mj.linearize` reads off.

Thread safety: the activation callback is process-global (it is MuJoCo's).
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib.resources
import math
from collections.abc import Callable, Iterator, Mapping

import mujoco
import numpy as np

__all__ = [
    "CASCADE_MARKER",
    "Plant",
    "act_dyn_callback_installed",
    "act_dyn_callback_uninstalled",
    "advance_activations",
    "available",
    "cascade_actuators",
    "install_act_dyn_callback",
    "is_act_dyn_callback_installed",
    "load",
    "telescopic_arm_spec",
    "uninstall_act_dyn_callback",
]

#: ``dynprm[2]`` of an ofc_mj second-order (cascade) actuator; ``dynprm[:2]`` = (tau1, tau2).
CASCADE_MARKER = 2002.0
#: Timestep of every plant (seconds).
DT = 0.01
#: Largest arm size accepted by ``telescopic_arm``.
MAX_ARM_SIZE = 10

_USER = int(mujoco.mjtDyn.mjDYN_USER)
_INTEGRATOR = int(mujoco.mjtDyn.mjDYN_INTEGRATOR)
_FILTER = int(mujoco.mjtDyn.mjDYN_FILTER)
_FILTEREXACT = int(mujoco.mjtDyn.mjDYN_FILTEREXACT)
_MINVAL = mujoco.mjMINVAL


# --------------------------------------------------------------------------- activation callback


def cascade_actuators(model: mujoco.MjModel) -> np.ndarray:
    """Boolean mask (nu,) of the actuators that are ofc_mj second-order cascades.

    An actuator is one when its dyntype is ``user``, it has two activations
    and ``dynprm[2] == CASCADE_MARKER``.
    """
    model = _as_model(model)
    return (
        (model.actuator_dyntype == _USER)
        & (model.actuator_actnum == 2)
        & (model.actuator_dynprm[:, 2] == CASCADE_MARKER)
    )


def _cascade_coefficients(h: float, tau1: float, tau2: float) -> tuple[float, float]:
    """(a1, a2) = exp(-h / tau); computed with ``math.exp`` by both update paths."""
    return math.exp(-h / max(_MINVAL, tau1)), math.exp(-h / max(_MINVAL, tau2))


def _clamped_ctrl(model, i: int, u: float) -> float:
    if model.actuator_ctrllimited[i] and not (
        model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL
    ):
        lo, hi = model.actuator_ctrlrange[i]
        return min(max(u, lo), hi)
    return u


_previous_callback: Callable | None = None


def _act_dyn(m, d, i):
    """mjcb_act_dyn: the cascade of ofc_mj actuators, delegation for any other one."""
    prm = m.actuator_dynprm[i]
    if m.actuator_actnum[i] == 2 and prm[2] == CASCADE_MARKER and m.actuator_dyntype[i] == _USER:
        h = m.opt.timestep
        a1, a2 = _cascade_coefficients(h, prm[0], prm[1])
        adr = m.actuator_actadr[i]
        u = _clamped_ctrl(m, i, d.ctrl[m.actuator_ctrladr[i]])
        g = d.act[adr]
        f = d.act[adr + 1]
        d.act_dot[adr] = (a1 * g + u - g) / h
        d.act_dot[adr + 1] = (a2 * f + g - f) / h
        return 0.0
    if _previous_callback is not None:
        return _previous_callback(m, d, i)
    return 0.0


def is_act_dyn_callback_installed() -> bool:
    """True when the ofc_mj activation callback is MuJoCo's current ``mjcb_act_dyn``."""
    return mujoco.get_mjcb_act_dyn() is _act_dyn


def install_act_dyn_callback() -> None:
    """Install the cascade callback (idempotent); a previous Python callback is chained.

    Raises ValueError when the current ``mjcb_act_dyn`` is not a Python callable
    (a C function installed through ctypes cannot be chained).
    """
    global _previous_callback
    current = mujoco.get_mjcb_act_dyn()
    if current is _act_dyn:
        return
    if current is not None and not callable(current):
        raise ValueError(
            f"mjcb_act_dyn holds a non-Python callback ({current!r}); ofc_mj cannot chain it"
        )
    _previous_callback = current
    mujoco.set_mjcb_act_dyn(_act_dyn)


def uninstall_act_dyn_callback() -> None:
    """Remove the cascade callback, restoring the one it replaced (no-op if not installed)."""
    global _previous_callback
    if mujoco.get_mjcb_act_dyn() is _act_dyn:
        mujoco.set_mjcb_act_dyn(_previous_callback)
        _previous_callback = None


@contextlib.contextmanager
def act_dyn_callback_uninstalled() -> Iterator[None]:
    """Context with the cascade callback removed (for ``mujoco.batch.Batch``); restored after.

    Inside, MuJoCo's ``user`` actuators have ``act_dot = 0``: a step leaves their
    activations unchanged (forces still use the activations of time t), and
    :func:`advance_activations` gives the exact next ones.  Executor protocol::

        with act_dyn_callback_uninstalled():
            batch = mujoco.batch.Batch(plant.model, nsim=N)
            act, ctrl = batch.bind("act"), batch.bind("ctrl")
            ...
            act_t = act.copy(); ctrl[:] = u_t
            batch.step()
            act[:] = advance_activations(plant, act_t, u_t)

    which reproduces a loop of ``mj_step`` with the callback bit for bit
    (tests/test_plants.py).  Do not compile models or call :func:`load` /
    :meth:`Plant.make_data` inside: those (re)install the callback.
    """
    was = is_act_dyn_callback_installed()
    uninstall_act_dyn_callback()
    try:
        yield
    finally:
        if was:
            install_act_dyn_callback()


@contextlib.contextmanager
def act_dyn_callback_installed() -> Iterator[None]:
    """Context with the cascade callback installed; the previous state is restored after."""
    was = is_act_dyn_callback_installed()
    install_act_dyn_callback()
    try:
        yield
    finally:
        if not was:
            uninstall_act_dyn_callback()


def advance_activations(model, act, ctrl) -> np.ndarray:
    """Next activations ``act_{t+1}`` that ``mj_step`` computes from ``act_t`` and ``ctrl_t``.

    Vectorised over leading axes: ``act`` (..., na), ``ctrl`` (..., nu) with the
    same leading shape; returns a new (..., na) array.  Uses MuJoCo's own
    floating-point operations (``act + dt * act_dot``; ``filterexact``:
    ``act + act_dot * tau * (1 - exp(-dt/tau))``; ctrl and act clamping), and
    for ofc_mj cascades the same ``act_dot`` as the callback.  Supported
    dyntypes: none, integrator, filter, filterexact and the ofc_mj cascade;
    anything else raises ValueError.  ``model`` may be an MjModel or a Plant.
    """
    model = _as_model(model)
    act = np.asarray(act, dtype=float)
    ctrl = np.asarray(ctrl, dtype=float)
    na, nu = model.na, model.nu
    if act.ndim < 1 or act.shape[-1] != na:
        raise ValueError(f"act must have shape (..., na={na}), got {act.shape}")
    if ctrl.ndim < 1 or ctrl.shape[-1] != nu:
        raise ValueError(f"ctrl must have shape (..., nu={nu}), got {ctrl.shape}")
    if act.shape[:-1] != ctrl.shape[:-1]:
        raise ValueError(
            f"act and ctrl must share leading axes: act {act.shape}, ctrl {ctrl.shape}"
        )
    cascade = cascade_actuators(model)
    for i in range(nu):
        dyn = int(model.actuator_dyntype[i])
        if model.actuator_actnum[i] == 0:
            continue
        if not (dyn in (_INTEGRATOR, _FILTER, _FILTEREXACT) or cascade[i]):
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i)
            raise ValueError(
                f"advance_activations: actuator {i} ({name!r}) has dyntype "
                f"{mujoco.mjtDyn(dyn).name} with actdim {model.actuator_actnum[i]}; supported: "
                "none, integrator, filter, filterexact, ofc_mj cascade (user, actdim 2)"
            )
        if model.actuator_ctrlnum[i] != 1:
            raise ValueError(
                f"advance_activations: actuator {i} has {model.actuator_ctrlnum[i]} controls; "
                "only single-control actuators are supported"
            )
    h = model.opt.timestep
    out = act.copy()
    clamp = not (model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL)
    for i in range(nu):
        num = int(model.actuator_actnum[i])
        if num == 0:
            continue
        adr = int(model.actuator_actadr[i])
        last = adr + num - 1
        u = ctrl[..., int(model.actuator_ctrladr[i])]
        if clamp and model.actuator_ctrllimited[i]:
            u = np.clip(u, *model.actuator_ctrlrange[i])
        dyn = int(model.actuator_dyntype[i])
        prm = model.actuator_dynprm[i]
        if cascade[i]:
            a1, a2 = _cascade_coefficients(h, prm[0], prm[1])
            g = act[..., adr]
            f = act[..., adr + 1]
            out[..., adr] = g + ((a1 * g + u - g) / h) * h
            out[..., adr + 1] = f + ((a2 * f + g - f) / h) * h
        elif dyn == _INTEGRATOR:
            out[..., last] = act[..., last] + u * h
        elif dyn == _FILTER:
            tau = max(_MINVAL, prm[0])
            out[..., last] = act[..., last] + ((u - act[..., last]) / tau) * h
        else:  # filterexact
            tau = max(_MINVAL, prm[0])
            act_dot = (u - act[..., last]) / tau
            out[..., last] = act[..., last] + act_dot * tau * (1 - math.exp(-h / tau))
        if model.actuator_actlimited[i]:
            lo, hi = model.actuator_actrange[i]
            out[..., adr : adr + num] = np.clip(out[..., adr : adr + num], lo, hi)
    return out


# --------------------------------------------------------------------------------------- Plant


def _readonly(a, dtype) -> np.ndarray:
    arr = np.array(a, dtype=dtype)
    arr.setflags(write=False)
    return arr


@dataclasses.dataclass(frozen=True, eq=False)
class Plant:
    """A loaded plant: MuJoCo model plus the layout of its state ``x = [qpos, qvel, act]``.

    Fields (all index arrays are int arrays into the plant state, length nx):

    name, params       registry name and the full resolved parameters (``load(name, **params)``
                       rebuilds it; pickling does exactly that, so edits made to ``model``
                       after loading do not travel to other processes)
    model              mujoco.MjModel (dt = 0.01, Euler)
    nx                 2 nv + na
    state_names        (nx,) "qpos:<joint>", "qvel:<joint>", "act:<actuator>" (first order) or
                       "act:<actuator>:g", "act:<actuator>:f" (second order)
    position_index     positions of the controlled bodies (hand / masses / arm lengths X_i)
    velocity_index     their velocities
    force_index        (nu,) the activation that drives each actuator's force (the last one)
    force_gain         (nu,) actuator force = force_gain * x[force_index]
                       (1/(1-a) for first-order filterexact, 1 for the cascades)
    filter_index       (nu, filter_order) every filter stage of each actuator, [g, f] order;
                       the last column is force_index
    filter_order       1 or 2
    tau, a             per-stage time constants (s) and decay factors exp(-dt/tau)
    actuator_names     (nu,) names, in ctrl order
    sensor_names       (nsensordata,) names (a multi-dimensional sensor gets "name[k]")
    x0                 default initial state (rest; zero force)
    endpoint           (nx,) row with endpoint @ x = end-effector height (telescopic_arm),
                       else None
    ball_position_index, ball_velocity_index
                       the ball's entries (throwing_2d), else empty
    uses_callback      True when the model needs the ofc_mj activation callback
    """

    name: str
    params: dict
    model: mujoco.MjModel
    nx: int
    state_names: tuple[str, ...]
    position_index: np.ndarray
    velocity_index: np.ndarray
    force_index: np.ndarray
    force_gain: np.ndarray
    filter_index: np.ndarray
    filter_order: int
    tau: tuple[float, ...]
    a: tuple[float, ...]
    actuator_names: tuple[str, ...]
    sensor_names: tuple[str, ...]
    x0: np.ndarray
    endpoint: np.ndarray | None
    ball_position_index: np.ndarray
    ball_velocity_index: np.ndarray
    uses_callback: bool

    @property
    def dt(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def nv(self) -> int:
        return int(self.model.nv)

    @property
    def nu(self) -> int:
        return int(self.model.nu)

    @property
    def ny(self) -> int:
        return int(self.model.nsensordata)

    def __reduce__(self):
        return (_rebuild, (self.name, dict(self.params)))

    def _check_x(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.shape != (self.nx,):
            raise ValueError(f"x must have shape (nx={self.nx},), got {x.shape}")
        return x

    def get_state(self, data: mujoco.MjData) -> np.ndarray:
        """The plant state [qpos, qvel, act] (nx,) of ``data`` (a copy)."""
        return np.concatenate([data.qpos, data.qvel, data.act])

    def set_state(self, data: mujoco.MjData, x, *, forward: bool = False) -> None:
        """Write state ``x`` (nx,) into ``data``; ``forward=True`` also runs mj_forward."""
        x = self._check_x(x)
        nv = self.nv
        data.qpos[:] = x[:nv]
        data.qvel[:] = x[nv : 2 * nv]
        data.act[:] = x[2 * nv :]
        if forward:
            if self.uses_callback:
                install_act_dyn_callback()
            mujoco.mj_forward(self.model, data)

    def make_data(self, x=None) -> mujoco.MjData:
        """A fresh MjData at state ``x`` (default ``x0``), forward-computed.

        Installs the activation callback when the plant needs it.
        """
        data = mujoco.MjData(self.model)
        self.set_state(data, self.x0 if x is None else x, forward=True)
        return data

    def _require_ball(self, what: str) -> None:
        if self.ball_position_index.size == 0:
            raise ValueError(f"{what}: plant {self.name!r} has no ball (only throwing_2d has)")

    def attach_ball(self, data: mujoco.MjData) -> None:
        """Before release: copy the hand's qpos/qvel into the ball's joints (in place).

        Call at the initial state and after every step up to and including the
        release step; then stop calling it and the ball flies freely.
        """
        self._require_ball("attach_ball")
        nv = self.nv
        data.qpos[self.ball_position_index] = data.qpos[self.position_index]
        data.qvel[self.ball_velocity_index - nv] = data.qvel[self.velocity_index - nv]

    def attach_ball_state(self, x) -> np.ndarray:
        """:meth:`attach_ball` on state arrays: ``x`` (..., nx) -> copy with ball = hand."""
        self._require_ball("attach_ball_state")
        x = np.array(x, dtype=float)
        if x.ndim < 1 or x.shape[-1] != self.nx:
            raise ValueError(f"x must have shape (..., nx={self.nx}), got {x.shape}")
        x[..., self.ball_position_index] = x[..., self.position_index]
        x[..., self.ball_velocity_index] = x[..., self.velocity_index]
        return x


def _as_model(model) -> mujoco.MjModel:
    if isinstance(model, Plant):
        return model.model
    if not isinstance(model, mujoco.MjModel):
        raise ValueError(f"model must be a mujoco.MjModel or a Plant, got {type(model).__name__}")
    return model


def _rebuild(name: str, params: dict) -> Plant:
    return load(name, **params)


def _names(model, objtype, n: int) -> list[str]:
    return [mujoco.mj_id2name(model, objtype, i) or f"{objtype.name}{i}" for i in range(n)]


def _make_plant(
    name: str,
    params: dict,
    model: mujoco.MjModel,
    *,
    body_joints: list[str],
    ball_joints: list[str],
    tau: tuple[float, ...],
    x0: np.ndarray,
    endpoint: np.ndarray | None,
) -> Plant:
    nv, na, nu = model.nv, model.na, model.nu
    if model.nq != nv:
        raise ValueError(f"plant {name!r}: nq ({model.nq}) != nv ({nv}); slide joints only")
    joints = _names(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt)
    actuators = _names(model, mujoco.mjtObj.mjOBJ_ACTUATOR, nu)
    order = len(tau)
    if np.any(model.actuator_actnum != order):
        raise ValueError(f"plant {name!r}: every actuator needs {order} activations")
    stage = ["g", "f"] if order == 2 else [""]
    act_names = [""] * na
    for i, an in enumerate(actuators):
        for k in range(order):
            act_names[model.actuator_actadr[i] + k] = (
                f"act:{an}:{stage[k]}" if order == 2 else f"act:{an}"
            )
    state_names = (
        [f"qpos:{j}" for j in joints] + [f"qvel:{j}" for j in joints] + act_names
    )
    jid = {j: i for i, j in enumerate(joints)}
    pos = [int(model.jnt_qposadr[jid[j]]) for j in body_joints]
    vel = [nv + int(model.jnt_dofadr[jid[j]]) for j in body_joints]
    ball_pos = [int(model.jnt_qposadr[jid[j]]) for j in ball_joints]
    ball_vel = [nv + int(model.jnt_dofadr[jid[j]]) for j in ball_joints]
    filt = 2 * nv + model.actuator_actadr[:, None] + np.arange(order)[None, :]
    sensor_names = []
    for s, sn in enumerate(_names(model, mujoco.mjtObj.mjOBJ_SENSOR, model.nsensor)):
        dim = int(model.sensor_dim[s])
        sensor_names += [sn] if dim == 1 else [f"{sn}[{k}]" for k in range(dim)]
    h = float(model.opt.timestep)
    return Plant(
        name=name,
        params=dict(params),
        model=model,
        nx=2 * nv + na,
        state_names=tuple(state_names),
        position_index=_readonly(pos, int),
        velocity_index=_readonly(vel, int),
        force_index=_readonly(filt[:, -1], int),
        force_gain=_readonly(model.actuator_gainprm[:, 0], float),
        filter_index=_readonly(filt, int),
        filter_order=order,
        tau=tuple(float(t) for t in tau),
        a=tuple(math.exp(-h / t) for t in tau),
        actuator_names=tuple(actuators),
        sensor_names=tuple(sensor_names),
        x0=_readonly(x0, float),
        endpoint=None if endpoint is None else _readonly(endpoint, float),
        ball_position_index=_readonly(ball_pos, int),
        ball_velocity_index=_readonly(ball_vel, int),
        uses_callback=bool(cascade_actuators(model).any()),
    )


# ------------------------------------------------------------------------------------ builders


def _positive(plant: str, key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValueError(f"{plant}: {key} must be a positive number, got {value!r}")
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{plant}: {key} must be a positive finite number, got {value!r}")
    return value


def _taus(plant: str, tau, order: int) -> tuple[float, ...]:
    if np.ndim(tau) == 0:
        tau = (tau,) * order
    try:
        tau = tuple(tau)
    except TypeError:
        raise ValueError(f"{plant}: tau must be a number or {order} numbers, got {tau!r}") from None
    if len(tau) != order:
        raise ValueError(
            f"{plant}: tau must be a number or {order} numbers (one per filter stage), got {tau!r}"
        )
    return tuple(_positive(plant, "tau", t) for t in tau)


def _tau_param(taus: tuple[float, ...]) -> float | tuple[float, ...]:
    """The ``tau`` to store in Plant.params: one float when all stages are equal."""
    return taus[0] if len(set(taus)) == 1 else taus


def _spec_from_package(filename: str) -> mujoco.MjSpec:
    text = importlib.resources.files("ofc_mj").joinpath("xml", filename).read_text()
    return mujoco.MjSpec.from_string(text)


def _compile(spec: mujoco.MjSpec) -> mujoco.MjModel:
    """Compile with the activation callback removed.

    MuJoCo's compiler evaluates the actuator dynamics before a Python MjModel
    exists, and the bindings then fail ("Python exception raised") on any
    Python ``mjcb_act_dyn``; models with ``user`` actuators must be compiled
    without one (:func:`act_dyn_callback_uninstalled`).
    """
    with act_dyn_callback_uninstalled():
        return spec.compile()


def _first_order_gain(h: float, tau: float) -> float:
    return 1.0 / (1.0 - math.exp(-h / tau))


def _set_filters(spec: mujoco.MjSpec, tau: tuple[float, ...]) -> None:
    """Write the filter constants of every actuator (order 1: filterexact; 2: cascade)."""
    h = spec.option.timestep
    for act in spec.actuators:
        if len(tau) == 1:
            act.dynprm[0] = tau[0]
            act.gainprm[0] = _first_order_gain(h, tau[0])
        else:
            act.dynprm[0], act.dynprm[1] = tau
            act.dynprm[2] = CASCADE_MARKER
            act.gainprm[0] = 1.0


def _point_mass_2d(filter_order: int = 2, mass: float = 1.0, tau: float = 0.04):
    if not isinstance(filter_order, (int, np.integer)) or isinstance(filter_order, bool) or (
        filter_order not in (1, 2)
    ):
        raise ValueError(f"point_mass_2d: filter_order must be 1 or 2, got {filter_order!r}")
    filter_order = int(filter_order)
    mass = _positive("point_mass_2d", "mass", mass)
    taus = _taus("point_mass_2d", tau, filter_order)
    spec = _spec_from_package("point_mass_2d.xml" if filter_order == 1 else "point_mass_2d_2nd.xml")
    spec.body("hand").mass = mass
    _set_filters(spec, taus)
    params = {"filter_order": filter_order, "mass": mass, "tau": _tau_param(taus)}
    return _compile(spec), params, dict(body_joints=["x", "y"], ball_joints=[], tau=taus)


def _two_masses_1d(mass: float = 1.0, tau: float = 0.04):
    mass = _positive("two_masses_1d", "mass", mass)
    taus = _taus("two_masses_1d", tau, 2)
    spec = _spec_from_package("two_masses_1d.xml")
    spec.body("mass_1").mass = mass
    spec.body("mass_2").mass = mass
    _set_filters(spec, taus)
    params = {"mass": mass, "tau": _tau_param(taus)}
    return _compile(spec), params, dict(body_joints=["p1", "p2"], ball_joints=[], tau=taus)


def _throwing_2d(mass: float = 1.0, tau: float = 0.04):
    mass = _positive("throwing_2d", "mass", mass)
    taus = _taus("throwing_2d", tau, 2)
    spec = _spec_from_package("throwing_2d.xml")
    spec.body("hand").mass = mass
    _set_filters(spec, taus)
    params = {"mass": mass, "tau": _tau_param(taus)}
    return (
        _compile(spec),
        params,
        dict(body_joints=["x", "y"], ball_joints=["ball_x", "ball_y"], tau=taus),
    )


def _check_arm_size(M) -> int:
    if isinstance(M, bool) or not isinstance(M, (int, np.integer)) or not 1 <= M <= MAX_ARM_SIZE:
        raise ValueError(
            f"telescopic_arm: M must be an int in 1..{MAX_ARM_SIZE} (number of point masses), "
            f"got {M!r}"
        )
    return int(M)


def telescopic_arm_spec(
    M: int,
    *,
    mass: float = 1.0,
    tau: float = 0.04,
    stiffness: float = 50.0,
    damping: float = 10.0,
    rest_length: float = 0.3,
    gravity: float = 9.8,
) -> mujoco.MjSpec:
    """MjSpec of the telescopic arm of Figure 1 with ``M`` point masses (see module docstring).

    Names: joints ``X1..XM``; tendons ``tendon_<i-1>_<i>`` (single, i = 1..M) and
    ``tendon_<i-2>_<i>`` (double, i = 2..M); actuators ``act_...`` and sensors
    ``len_...``, ``vel_...``, ``frc_...`` with the same suffixes, actuators in
    the order singles 1..M then doubles 2..M, sensors all lengths, then all
    velocities, then all forces.
    """
    M = _check_arm_size(M)
    mass = _positive("telescopic_arm", "mass", mass)
    tau = _positive("telescopic_arm", "tau", tau)
    stiffness = _positive("telescopic_arm", "stiffness", stiffness)
    damping = _positive("telescopic_arm", "damping", damping)
    rest_length = _positive("telescopic_arm", "rest_length", rest_length)
    if isinstance(gravity, bool) or not isinstance(gravity, (int, float)) or gravity < 0:
        raise ValueError(f"telescopic_arm: gravity must be a number >= 0, got {gravity!r}")
    spec = mujoco.MjSpec()
    spec.modelname = f"telescopic_arm_{M}"
    spec.option.timestep = DT
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
    spec.option.gravity = [0.0, 0.0, -float(gravity)]
    parent = spec.worldbody
    for i in range(1, M + 1):
        body = parent.add_body(name=f"mass_{i}", pos=[0.0, 0.0, rest_length])
        body.explicitinertial = True
        body.mass = mass
        body.inertia = [1e-3, 1e-3, 1e-3]
        body.add_joint(
            name=f"X{i}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0.0, 0.0, 1.0], ref=rest_length
        )
        body.add_geom(
            name=f"mass_{i}", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.03, 0, 0],
            contype=0, conaffinity=0, rgba=[0.2, 0.4, 0.8, 1.0] if i < M else [0.8, 0.2, 0.2, 1.0],
        )
        parent = body
    spans = [(i - 1, i, [i]) for i in range(1, M + 1)]
    spans += [(i - 2, i, [i - 1, i]) for i in range(2, M + 1)]
    gain = _first_order_gain(DT, tau)
    for lo, hi, joints in spans:
        suffix = f"{lo}_{hi}"
        tendon = spec.add_tendon(name=f"tendon_{suffix}")
        for j in joints:
            tendon.wrap_joint(f"X{j}", 1.0)
        tendon.stiffness = [stiffness, 0.0, 0.0]
        tendon.damping = [damping, 0.0, 0.0]
        tendon.springlength = [rest_length * len(joints)] * 2
        spec.add_actuator(
            name=f"act_{suffix}",
            target=f"tendon_{suffix}",
            trntype=mujoco.mjtTrn.mjTRN_TENDON,
            dyntype=mujoco.mjtDyn.mjDYN_FILTEREXACT,
            dynprm=[tau] + [0.0] * (mujoco.mjNDYN - 1),
            gaintype=mujoco.mjtGain.mjGAIN_FIXED,
            gainprm=[gain] + [0.0] * (mujoco.mjNGAIN - 1),
            biastype=mujoco.mjtBias.mjBIAS_NONE,
            ctrllimited=mujoco.mjtLimited.mjLIMITED_FALSE,
        )
    for kind, stype in (
        ("len", mujoco.mjtSensor.mjSENS_TENDONPOS),
        ("vel", mujoco.mjtSensor.mjSENS_TENDONVEL),
    ):
        for lo, hi, _ in spans:
            spec.add_sensor(
                name=f"{kind}_{lo}_{hi}", type=stype, objtype=mujoco.mjtObj.mjOBJ_TENDON,
                objname=f"tendon_{lo}_{hi}",
            )
    for lo, hi, _ in spans:
        spec.add_sensor(
            name=f"frc_{lo}_{hi}", type=mujoco.mjtSensor.mjSENS_ACTUATORFRC,
            objtype=mujoco.mjtObj.mjOBJ_ACTUATOR, objname=f"act_{lo}_{hi}",
        )
    return spec


def _telescopic_arm(M=None, mass: float = 1.0, tau: float = 0.04):
    if M is None:
        raise ValueError(f"telescopic_arm: M is required (an int in 1..{MAX_ARM_SIZE})")
    M = _check_arm_size(M)
    model = _compile(telescopic_arm_spec(M, mass=mass, tau=tau))
    x0 = np.zeros(4 * M - 1)
    x0[:M] = 0.3
    endpoint = np.zeros(4 * M - 1)
    endpoint[:M] = 1.0
    extra = dict(
        body_joints=[f"X{i}" for i in range(1, M + 1)], ball_joints=[], tau=(float(tau),),
        x0=x0, endpoint=endpoint,
    )
    return model, {"M": M, "mass": float(mass), "tau": float(tau)}, extra


_REGISTRY: dict[str, tuple[str, Callable]] = {
    "point_mass_2d": (
        "1 kg point mass in the plane, x/y force actuators; filter_order=1|2 (default 2), "
        "mass, tau (Sims 1, 3, 4; notes section 2)",
        _point_mass_2d,
    ),
    "two_masses_1d": (
        "two independent 1 kg masses on 1D slides, one second-order actuator each (Sim 2)",
        _two_masses_1d,
    ),
    "throwing_2d": (
        "second-order 2D point-mass hand plus a ball attached until release (Sims 5, 6)",
        _throwing_2d,
    ),
    "telescopic_arm": (
        f"M = 1..{MAX_ARM_SIZE} 1 kg masses on a vertical pole, 2M-1 visco-elastic "
        "first-order actuators (Sims 7-10, Figure 1)",
        _telescopic_arm,
    ),
}

_PARAMS = {
    "point_mass_2d": ("filter_order", "mass", "tau"),
    "two_masses_1d": ("mass", "tau"),
    "throwing_2d": ("mass", "tau"),
    "telescopic_arm": ("M", "mass", "tau"),
}


def available() -> Mapping[str, str]:
    """Plant names with a one-line description each."""
    return {name: desc for name, (desc, _) in _REGISTRY.items()}


def load(name: str, **params) -> Plant:
    """Build plant ``name`` with ``params`` (see :func:`available`).

    point_mass_2d(filter_order=2, mass=1.0, tau=0.04), two_masses_1d(mass=1.0, tau=0.04),
    throwing_2d(mass=1.0, tau=0.04), telescopic_arm(M, mass=1.0, tau=0.04).
    ``tau`` of a second-order plant is one number for both stages or a pair (tau1, tau2).
    """
    if name not in _REGISTRY:
        raise ValueError(f"unknown plant {name!r}; valid plants: {', '.join(_REGISTRY)}")
    unknown = sorted(set(params) - set(_PARAMS[name]))
    if unknown:
        raise ValueError(
            f"plant {name!r} got unknown parameter(s) {unknown}; valid: {', '.join(_PARAMS[name])}"
        )
    model, resolved, extra = _REGISTRY[name][1](**params)
    extra.setdefault("x0", np.zeros(2 * model.nv + model.na))
    extra.setdefault("endpoint", None)
    plant = _make_plant(name, resolved, model, **extra)
    if plant.uses_callback:
        install_act_dyn_callback()
    return plant
