r"""Batched MuJoCo stepping: one :class:`mujoco.batch.Batch` step of every trial.

Every executor of the package that steps MuJoCo over trials (the closed loop of
:func:`ofc_mj.physics.run`, the ball flight of Sim 5) does it through
:meth:`BatchStepper.step`::

    ctrl  <- u_t                          (every trial)
    mj_step                               (C threads; no Python callback)
    act[user] <- advance_activations(act_t, u_t)     (Python path only)

A Batch runs no Python callbacks, so the Python activation callback of the
second-order filters (``dyntype="user"`` actuators, :mod:`ofc_mj.actdyn`) is
removed while a batch is open (:func:`open_batch`, in
:func:`ofc_mj.actdyn.no_python_act_dyn`) and restored afterwards.  In its place
:func:`open_batch` installs the compiled callback of :mod:`ofc_mj.actdyn_c`
(the same floating-point operations, in C), so MuJoCo's step advances the
cascades in the batch's threads and nothing runs between steps (*compiled
path*); the first step of every trial is checked against
:func:`ofc_mj.actdyn.advance_activations`, and any difference switches the
batch to the Python path with a warning.  Where the compiled callback is not
available (the Python path): without a callback MuJoCo sets ``act_dot = 0`` for
those actuators, so the step leaves their activations unchanged while using
them for the force (checked at the first step); their exact update
:func:`ofc_mj.actdyn.advance_activations` ``(model, act_t, ctrl_t)`` is then
written into the batch state.  Forces act with ``act_t`` and the new activations
depend only on ``(act_t, ctrl_t)``, so both paths equal ``mj_step`` with the
Python callback installed, bit for bit.  ``mjcb_act_dyn`` is process-global:
step a batch from one thread, and let no other thread change the callback
while it is open (a change between two steps is noticed, and the batch goes
on on the Python path with a warning).

A MuJoCo error, or a warning counter that rises (bad qpos, qvel, qacc,
ctrl, after which MuJoCo would reset the trial), raises :class:`StepError`
naming the trials; the caller says at which step.

Fork: a batch's threads exist only in the process that made it, and MuJoCo's
destructor of a batch joins them, so a forked child (a process pool's worker)
that destroyed a batch it inherited aborts there (``thread::join failed``; a
batch left in a reference cycle is destroyed by the child's garbage collector).  A forked child
therefore keeps every batch it inherits, unused, until it exits; its own
batches are its own.
"""

from __future__ import annotations

import contextlib
import os
import weakref
from collections.abc import Iterator

import mujoco
import mujoco.batch
import numpy as np
from numpy.typing import ArrayLike

from ofc_mj import actdyn_c, mjlog
from ofc_mj.actdyn import advance_activations, no_python_act_dyn
from ofc_mj.errors import FieldsError

__all__ = ["BatchStepper", "StepError", "new_batch", "open_batch", "user_act_index"]

_WARNING_NAMES = {int(v): k for k, v in mujoco.mjtWarning.__members__.items()}

#: The batches of this process that are alive (weakly held).
_batches: weakref.WeakSet[mujoco.batch.Batch] = weakref.WeakSet()
#: The batches a forked child inherited: never destroyed there (module docstring).
_inherited: list[mujoco.batch.Batch] = []


def _keep_inherited() -> None:
    """In a forked child: hold the parent's batches until the child exits."""
    _inherited.extend(_batches)


os.register_at_fork(after_in_child=_keep_inherited)


def new_batch(model: mujoco.MjModel, nsim: int, nthread: int) -> mujoco.batch.Batch:
    """A :class:`mujoco.batch.Batch` that a forked child will not destroy (module
    docstring): the package's batches are made here."""
    batch = mujoco.batch.Batch(model, nsim, nthread)
    _batches.add(batch)
    return batch


class StepError(FieldsError, RuntimeError):
    """MuJoCo failed in some trials of a batch step.

    Attributes:
      reason: what happened (``"MuJoCo error: ..."``, ``"MuJoCo warning mjWARN_..."``).
      trials: (k,) the trials (0-based) that failed, in increasing order.
    """

    def __init__(self, reason: str, trials: ArrayLike) -> None:
        self.reason = reason
        self.trials = np.asarray(trials, dtype=int).reshape(-1)
        super().__init__(f"{reason} (trials {self.trials.tolist()})")


def user_act_index(model: mujoco.MjModel) -> np.ndarray:
    """Activation entries of the actuators with dyntype="user"."""
    user = int(mujoco.mjtDyn.mjDYN_USER)
    idx = [
        np.arange(model.actuator_actadr[i], model.actuator_actadr[i] + model.actuator_actnum[i])
        for i in range(model.nu)
        if model.actuator_dyntype[i] == user and model.actuator_actnum[i] > 0
    ]
    return np.concatenate(idx).astype(int) if idx else np.zeros(0, dtype=int)


class BatchStepper:
    """A :class:`mujoco.batch.Batch` of ``nsim`` trials and its live state arrays.

    Attributes:
      model: the MjModel.
      batch: the Batch.
      qpos, qvel, act, ctrl, sensordata: (nsim, .) live views of the batch state.
      warning: (nsim, mjNWARNING) live warning counters.
      user: activation entries of the ``dyntype="user"`` actuators.
      compiled: True while the compiled callback advances them inside the step.

    Create it inside :func:`ofc_mj.actdyn.no_python_act_dyn` (or with :func:`open_batch`);
    ``compiled=True`` only inside :func:`ofc_mj.actdyn_c.compiled_act_dyn` that yielded True.
    """

    def __init__(
        self, model: mujoco.MjModel, nsim: int, nthread: int, *, compiled: bool = False
    ) -> None:
        self.model = model
        self.batch = new_batch(model, nsim, nthread)
        self.qpos = self.batch.bind("qpos")
        self.qvel = self.batch.bind("qvel")
        self.act = self.batch.bind("act")
        self.ctrl = self.batch.bind("ctrl")
        self.sensordata = self.batch.bind("sensordata")
        self.warning = self.batch.warning[:, :, 1]
        self.user = user_act_index(model)
        self.compiled = bool(compiled) and self.user.size > 0
        self._callback = mujoco.get_mjcb_act_dyn() if self.compiled else None
        self._stepped = False

    def set_state(self, qpos: np.ndarray, qvel: np.ndarray, act: np.ndarray) -> None:
        """Write the state of every trial: (nsim, nq), (nsim, nv), (nsim, na)."""
        self.qpos[:] = qpos
        self.qvel[:] = qvel
        self.act[:] = act

    def _failed(self) -> np.ndarray | None:
        """Trials whose warning counters rose, or None.  (A MuJoCo error, a nonzero
        ``batch.status``, is raised by the batch's call itself.)"""
        if self.warning.any():
            return np.nonzero(self.warning.any(axis=1))[0]
        return None

    def forward(self) -> None:
        """``mj_forward`` of every trial (sensors of the current state); StepError on failure."""
        try:
            self.batch.forward()
        except mujoco.batch.SimulationError as exc:
            raise StepError(f"MuJoCo error in mj_forward: {exc}", exc.ids) from None
        if self.warning.any():
            raise StepError("MuJoCo warning in mj_forward", np.nonzero(self.warning.any(axis=1))[0])

    def step(self, ctrl: np.ndarray | None = None) -> None:
        """One ``mj_step`` of every trial under ``ctrl`` (nsim, nu); StepError on failure.

        ``ctrl`` None: the controls already written into :attr:`ctrl`.  On the
        Python path the ``user`` activations are then advanced exactly (module
        docstring); on the compiled path the step did it.
        """
        if ctrl is not None:
            self.ctrl[:] = ctrl
        if self.compiled and mujoco.get_mjcb_act_dyn() is not self._callback:
            self._leave_compiled("mjcb_act_dyn was changed while the batch was open")
        keep = self.user.size and not (self.compiled and self._stepped)
        if keep:
            act_t, ctrl = self.act.copy(), self.ctrl.copy()
        try:
            self.batch.step()
        except mujoco.batch.SimulationError as exc:
            raise StepError(f"MuJoCo error: {exc}", exc.ids) from None
        failed = self._failed()
        if failed is not None:
            kinds = sorted({_WARNING_NAMES.get(int(k), str(k))
                            for k in np.nonzero(self.warning[failed[0]])[0]})
            raise StepError(f"MuJoCo warning {', '.join(kinds)}", failed)
        if keep and self.compiled:
            self._check_compiled(act_t, ctrl)
        elif keep:
            self._advance_user(act_t, ctrl)
        self._stepped = True

    def _advance_user(self, act_t: np.ndarray, ctrl: np.ndarray) -> None:
        """Python path: the ``user`` activations, left unchanged by the step, advanced."""
        user = self.user
        if not self._stepped and not np.array_equal(self.act[:, user], act_t[:, user]):
            raise RuntimeError(
                "dyntype='user' activations changed in a Batch step without a callback;"
                " this MuJoCo does not leave them unchanged (act_dot = 0)"
            )
        self.act[:, user] = np.asarray(advance_activations(self.model, act_t, ctrl))[:, user]

    def _check_compiled(self, act_t: np.ndarray, ctrl: np.ndarray) -> None:
        """Compiled path, first step: every trial's activations must be the Python path's.

        On any difference the exact ones are written, the compiled callback is
        removed and the batch goes on on the Python path (with a warning).
        """
        user = self.user
        exact = np.asarray(advance_activations(self.model, act_t, ctrl))[:, user]
        if np.array_equal(self.act[:, user], exact, equal_nan=True):
            return
        self.act[:, user] = exact
        self._leave_compiled("a batch step with it differed from advance_activations")

    def _leave_compiled(self, reason: str) -> None:
        """Go on on the Python path (our callback removed), saying why once."""
        self.compiled = False
        if mujoco.get_mjcb_act_dyn() is self._callback:
            mujoco.set_mjcb_act_dyn(None)
        actdyn_c.warn_once(reason)


@contextlib.contextmanager
def open_batch(
    model: mujoco.MjModel, nsim: int, nthread: int, *, compiled: bool = True
) -> Iterator[BatchStepper]:
    """A :class:`BatchStepper`, with Python activation callbacks removed while it is open.

    With ``compiled`` (default) the cascades' compiled callback is installed
    when the model has cascades and it passes its checks (:mod:`ofc_mj.actdyn_c`);
    ``compiled=False`` keeps the Python path.  Both give the same numbers.
    MuJoCo's warnings while it is open become one Python warning at the end
    (:func:`ofc_mj.mjlog.captured`), and nothing is written to ``MUJOCO_LOG.TXT``.
    """
    with (
        mjlog.captured("MuJoCo batch"),
        no_python_act_dyn(),
        actdyn_c.compiled_act_dyn(model, enabled=compiled) as installed,
    ):
        yield BatchStepper(model, nsim, nthread, compiled=installed)
