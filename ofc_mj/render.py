r"""Offscreen MuJoCo rendering of many trials at once: ``ofc-mj render``.

A :class:`Scene` holds ``K`` trials of a plant run in MuJoCo, ``qpos`` of shape
``(K, T, nq)``, and the task's targets as :class:`Marker` s.  :func:`render_scene`
builds **one** ``MjSpec`` in which every trial is a semi-transparent copy of the
plant's bodies (joints, body frames and geoms copied from the plant's compiled
model, without actuators, tendons or sensors: the render model only needs the
kinematics), adds every marker as a world site, and draws a trail per trial
(the path of each leaf body so far, as line geoms appended to the ``mjvScene``).
Frame ``t`` shows step ``t`` of every trial (copy ``k`` gets ``qpos[k, t]``), so
the spread of the copies and of the trails *is* the variability structure: in
Sim 1 the endpoints spread along the target line.

Camera.  Orthographic, looking along the axis of least extent of everything
drawn (the planar plants are seen from above, the vertical arm from the side),
framed to fit all trials and markers; a scale bar gives the length unit.

Cost (``benchmarks/bench_render.py``).  Shadows, reflections, skybox, haze and
multisampling are off (the scenes have no floor to shade or reflect, and
multisample resolve dominated the frame time on Mesa's llvmpipe); the
background is one emissive box.  Trail segments are written into the
``mjvScene`` once, past the geoms ``mjv_updateScene`` rewrites each frame, so a
frame costs one segment per trial and trail body.

OpenGL backend.  ``MUJOCO_GL`` is read when :mod:`mujoco` is *imported*, and
the rest of ofc_mj imports mujoco long before a render (physics needs no GL),
so setting ``MUJOCO_GL`` at render time does not change which context
``mujoco.Renderer`` makes (checked in mujoco 4.0.1: it stays GLFW, which fails
headless).  This module therefore never uses ``mujoco.Renderer``: it creates
the context itself, ``mujoco.egl.GLContext`` or ``mujoco.osmesa.GLContext``,
then ``MjrContext`` / ``mjv_updateScene`` / ``mjr_render`` / ``mjr_readPixels``.
The backend is ``MUJOCO_GL`` when set to ``egl``, ``osmesa`` or ``glfw``,
otherwise EGL (GPU drivers, or Mesa's llvmpipe on a CPU) and, if EGL fails,
OSMesa.  PyOpenGL fixes its platform (``PYOPENGL_PLATFORM``) at first import,
so the OSMesa fallback drops PyOpenGL's modules (only this module uses them)
and re-imports them for OSMesa.  If no backend works, :class:`RenderError`
says in one line what failed and which Debian package to install.  Only this
module touches OpenGL, and only ``ofc-mj render`` imports it.

Video.  ``.mp4`` through imageio + imageio-ffmpeg (H.264, yuv420p: even width
and height), ``.gif`` through Pillow, ``.png`` writes the last frame: the
optional extra ``ofc_mj[render]``.  One frame per time step, the last frame
held ``hold`` seconds, so at ``fps`` frames per second the video runs
``1 / (dt fps)`` times slower than real time; the overlay gives the time of
the movement.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # for a process that imports mujoco here first

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

__all__ = [
    "MARKER_KINDS",
    "Marker",
    "RenderError",
    "Scene",
    "SceneRenderer",
    "build_spec",
    "gl_backend",
    "render_frames",
    "render_scene",
]

MARKER_KINDS = ("sphere", "capsule", "line", "box")
VIDEO_SUFFIXES = (".mp4", ".gif", ".png")

#: Colour of the background box (emissive, so it renders as this colour).
BACKGROUND_RGBA = (0.97, 0.97, 0.96, 1.0)
#: Opacity of each trial's copy of the plant's geoms.
BODY_ALPHA = 0.35
#: Trail colour alpha and line width (pixels).
TRAIL_ALPHA = 0.55
TRAIL_WIDTH = 1.5
#: Colour and width (pixels) of the lines joining linked bodies.
LINK_RGBA = (0.25, 0.25, 0.25, 0.6)
LINK_WIDTH = 1.0
#: Radius of the dot at each trial's current position, relative to the view height.
HEAD_RADIUS = 0.007

_BACKENDS = ("egl", "osmesa", "glfw")
_INSTALL_HINT = {
    "egl": "Mesa's EGL (Debian: apt-get install libegl1 libgl1-mesa-dri) or a GPU driver",
    "osmesa": "OSMesa (Debian: apt-get install libosmesa6)",
    "glfw": "a display and glfw (pip install glfw)",
}


class RenderError(RuntimeError):
    """Rendering is impossible here (no OpenGL backend, no video writer)."""


# ----------------------------------------------------------------------------------- scene data


def _vec(name: str, value, shape: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    arr.setflags(write=False)
    return arr


def _point3(name: str, value) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape == (2,):
        arr = np.append(arr, 0.0)
    return _vec(name, arr, (3,))


@dataclasses.dataclass(frozen=True, eq=False)
class Marker:
    """A target drawn as a world site.

    Attributes:
      kind: ``"sphere"`` (``pos`` (3,) centre, ``size`` radius), ``"box"`` (``pos``
        (3,) centre, ``size`` (3,) half-sizes), ``"capsule"`` or ``"line"`` (``pos``
        (2, 3) end points, ``size`` radius; a line is a thin capsule).  Points may
        be given as (x, y), meaning (x, y, 0).
      pos, size: as above, metres.
      rgba: colour (4,), entries in [0, 1]; alpha < 1 for regions.
      label: text drawn beside the marker ("" for none).
    """

    kind: str
    pos: np.ndarray
    size: np.ndarray
    rgba: tuple[float, float, float, float] = (0.85, 0.15, 0.1, 1.0)
    label: str = ""

    def __post_init__(self):
        if self.kind not in MARKER_KINDS:
            raise ValueError(f"kind must be one of {MARKER_KINDS}, got {self.kind!r}")
        if self.kind in ("capsule", "line"):
            pos = np.asarray(self.pos, dtype=float)
            if pos.ndim != 2 or pos.shape[0] != 2 or pos.shape[1] not in (2, 3):
                raise ValueError(
                    f"pos of a {self.kind} must have shape (2, 3) (its end points), got {pos.shape}"
                )
            pos = np.stack([_point3("pos", p) for p in pos])
            if np.linalg.norm(pos[1] - pos[0]) == 0:
                raise ValueError(f"pos of a {self.kind} must have two distinct end points")
            pos.setflags(write=False)
            size = _vec("size", np.atleast_1d(np.asarray(self.size, dtype=float)), (1,))
        elif self.kind == "sphere":
            pos = _point3("pos", self.pos)
            size = _vec("size", np.atleast_1d(np.asarray(self.size, dtype=float)), (1,))
        else:
            pos = _point3("pos", self.pos)
            size = _vec("size", self.size, (3,))
        if not np.all(size > 0):
            raise ValueError(f"size must be positive, got {size}")
        rgba = _vec("rgba", self.rgba, (4,))
        if np.any(rgba < 0) or np.any(rgba > 1):
            raise ValueError(f"rgba entries must be in [0, 1], got {rgba}")
        object.__setattr__(self, "pos", pos)
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "rgba", tuple(float(c) for c in rgba))
        object.__setattr__(self, "label", str(self.label))

    @property
    def centre(self) -> np.ndarray:
        """The point at which the marker is drawn (a capsule's midpoint)."""
        return self.pos.mean(axis=0) if self.pos.ndim == 2 else self.pos

    @property
    def label_point(self) -> np.ndarray:
        """Where the label goes: the centre, or a capsule's second end point."""
        return self.pos[1] if self.pos.ndim == 2 else self.pos

    def extent(self) -> np.ndarray:
        """(2, 3) lower and upper corners of a box around the marker."""
        if self.pos.ndim == 2:
            lo, hi = self.pos.min(axis=0), self.pos.max(axis=0)
            r = self.size[0]
        elif self.kind == "sphere":
            lo = hi = self.pos
            r = self.size[0]
        else:
            lo = hi = self.pos
            r = self.size
        return np.stack([lo - r, hi + r])


@dataclasses.dataclass(frozen=True, eq=False)
class Scene:
    """K trials of a plant and the task's markers.

    Attributes:
      plant: the :class:`ofc_mj.plants.Plant` the trials ran on.
      qpos: (K, T, nq) joint positions of every trial and step (the plant
        state's first nq entries; for trajectories of a
        :class:`ofc_mj.tasks.TaskProblem`: ``common.plant_states(tp, traj)[..., :nq]``).
      markers: the targets (tuple of :class:`Marker`).
      title: shown in the top-left corner.
      dt: seconds per step (default: the plant's timestep).
      trail_bodies: names of the plant bodies that leave a trail (default:
        every leaf body, i.e. a body with no child bodies).
      links: pairs of plant body names joined by a line in every trial and
        frame (Sim 2: the two masses, whose difference is controlled).
      trial_offset: (3,) metres between successive trials' copies (default 0:
        overlaid); for 1-D plants, side by side copies show each trial apart.
    """

    plant: object
    qpos: np.ndarray
    markers: tuple = ()
    title: str = ""
    dt: float | None = None
    trail_bodies: tuple[str, ...] | None = None
    links: tuple[tuple[str, str], ...] = ()
    trial_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        model = getattr(self.plant, "model", None)
        if not isinstance(model, mujoco.MjModel):
            raise ValueError(
                f"plant must be an ofc_mj Plant (with a mujoco.MjModel .model), "
                f"got {type(self.plant).__name__}"
            )
        qpos = np.array(self.qpos, dtype=float)
        if qpos.ndim != 3 or qpos.shape[2] != model.nq or qpos.shape[0] < 1 or qpos.shape[1] < 1:
            raise ValueError(
                f"qpos must have shape (K, T, nq={model.nq}) with K, T >= 1, got {qpos.shape}"
            )
        if not np.all(np.isfinite(qpos)):
            k, t, j = np.argwhere(~np.isfinite(qpos))[0]
            raise ValueError(
                f"qpos must be finite; trial {k}, step {t}, entry {j} is {qpos[k, t, j]}"
            )
        qpos.setflags(write=False)
        object.__setattr__(self, "qpos", qpos)
        markers = tuple(self.markers)
        for i, m in enumerate(markers):
            if not isinstance(m, Marker):
                raise ValueError(f"markers[{i}] must be a Marker, got {type(m).__name__}")
        object.__setattr__(self, "markers", markers)
        dt = float(model.opt.timestep) if self.dt is None else float(self.dt)
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive number, got {self.dt!r}")
        object.__setattr__(self, "dt", dt)
        names = _body_names(model)
        if self.trail_bodies is None:
            trail = tuple(names[b] for b in _leaf_bodies(model))
        else:
            trail = tuple(str(b) for b in self.trail_bodies)
            bad = [b for b in trail if b not in names[1:]]
            if bad:
                raise ValueError(
                    f"trail_bodies must name bodies of the plant ({', '.join(names[1:])}), "
                    f"got {bad[0]!r}"
                )
        object.__setattr__(self, "trail_bodies", trail)
        links = tuple(tuple(str(b) for b in pair) for pair in self.links)
        for pair in links:
            if len(pair) != 2 or any(b not in names[1:] for b in pair):
                raise ValueError(
                    f"links must be pairs of body names of the plant ({', '.join(names[1:])}), "
                    f"got {pair!r}"
                )
        object.__setattr__(self, "links", links)
        offset = _vec("trial_offset", self.trial_offset, (3,))
        object.__setattr__(self, "trial_offset", tuple(float(v) for v in offset))

    @property
    def n_trials(self) -> int:
        return int(self.qpos.shape[0])

    @property
    def T(self) -> int:
        return int(self.qpos.shape[1])


def _body_names(model) -> list[str]:
    return [
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}"
        for b in range(model.nbody)
    ]


def _leaf_bodies(model) -> list[int]:
    parents = set(int(p) for p in model.body_parentid[1:])
    return [b for b in range(1, model.nbody) if b not in parents]


# --------------------------------------------------------------------------------- render model

_JOINT_QPOS = {
    int(mujoco.mjtJoint.mjJNT_FREE): 7,
    int(mujoco.mjtJoint.mjJNT_BALL): 4,
    int(mujoco.mjtJoint.mjJNT_SLIDE): 1,
    int(mujoco.mjtJoint.mjJNT_HINGE): 1,
}
_UNSUPPORTED_GEOMS = {int(mujoco.mjtGeom.mjGEOM_MESH), int(mujoco.mjtGeom.mjGEOM_HFIELD),
                      int(mujoco.mjtGeom.mjGEOM_SDF)}


def _copy_tree(spec: mujoco.MjSpec, model: mujoco.MjModel, prefix: str, alpha: float,
               offset=(0.0, 0.0, 0.0)) -> None:
    """Add the kinematic tree and geoms of ``model`` to ``spec``, names prefixed.

    The bodies attached to the world are moved by ``offset``.
    """
    made = {0: spec.worldbody}
    for b in range(1, model.nbody):
        parent_id = int(model.body_parentid[b])
        parent = made[parent_id]
        pos = model.body_pos[b] + (np.asarray(offset) if parent_id == 0 else 0.0)
        body = parent.add_body(
            name=f"{prefix}{_body_names(model)[b]}",
            pos=pos.tolist(),
            quat=model.body_quat[b].tolist(),
        )
        body.explicitinertial = True
        body.mass = 1.0
        body.inertia = [1e-3, 1e-3, 1e-3]
        made[b] = body
        for j in range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b]):
            jname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint{j}"
            jtype = int(model.jnt_type[j])
            kw = dict(name=f"{prefix}{jname}", type=mujoco.mjtJoint(jtype),
                      pos=model.jnt_pos[j].tolist(), axis=model.jnt_axis[j].tolist())
            if _JOINT_QPOS[jtype] == 1:
                kw["ref"] = float(model.qpos0[model.jnt_qposadr[j]])
            body.add_joint(**kw)
        for g in range(model.body_geomadr[b], model.body_geomadr[b] + model.body_geomnum[b]):
            if int(model.geom_type[g]) in _UNSUPPORTED_GEOMS:
                raise ValueError(
                    f"plant geom {g} has type {mujoco.mjtGeom(int(model.geom_type[g])).name}; "
                    "render copies primitive geoms only"
                )
            rgba = model.geom_rgba[g].copy()
            rgba[3] *= alpha
            body.add_geom(
                type=mujoco.mjtGeom(int(model.geom_type[g])),
                size=model.geom_size[g].tolist(),
                pos=model.geom_pos[g].tolist(),
                quat=model.geom_quat[g].tolist(),
                rgba=rgba.tolist(),
                contype=0,
                conaffinity=0,
            )


def _capsule_frame(a: np.ndarray, b: np.ndarray) -> tuple[list, list, float]:
    """(pos, quat, half length) of a capsule site from end point a to b."""
    axis = b - a
    half = 0.5 * float(np.linalg.norm(axis))
    quat = np.zeros(4)
    mujoco.mju_quatZ2Vec(quat, axis / (2 * half))
    return (0.5 * (a + b)).tolist(), quat.tolist(), half


def _camera_frame(lo: np.ndarray, hi: np.ndarray) -> dict:
    """Orthographic view along the axis of least extent, fitted to the box [lo, hi]."""
    span = hi - lo
    view = int(np.argmin(span))
    if view == 2:  # from above: x right, y up
        azimuth, elevation, across = 90.0, -90.0, (0, 1)
    elif view == 1:  # from the front (-y): x right, z up
        azimuth, elevation, across = 90.0, 0.0, (0, 2)
    else:  # from +x: y right, z up
        azimuth, elevation, across = 180.0, 0.0, (1, 2)
    return {
        "lookat": 0.5 * (lo + hi),
        "azimuth": azimuth,
        "elevation": elevation,
        "view_axis": view,
        "across": across,
    }


@dataclasses.dataclass(frozen=True)
class _Layout:
    """Where each trial's joints and trail bodies live in the render model."""

    qpos_index: np.ndarray  # (K, nq) into the render model's qpos
    trail_ids: np.ndarray  # (K, ntrail) body ids in the render model
    link_ids: np.ndarray  # (K, nlink, 2) body ids in the render model
    colours: np.ndarray  # (K, ntrail, 4) trail colours


def build_spec(scene: Scene, *, width: int, height: int) -> tuple[mujoco.MjSpec, dict]:
    """The render ``MjSpec``: K copies of the plant and the marker sites.

    Returns ``(spec, info)``; ``info["prefixes"]`` are the name prefixes of the
    copies (``"t<k>_"``).  :class:`SceneRenderer` adds the backdrop and the
    scale bar, which depend on the framing.
    """
    model = scene.plant.model
    spec = mujoco.MjSpec()
    spec.modelname = f"render_{getattr(scene.plant, 'name', 'plant')}"
    spec.option.gravity = [0.0, 0.0, 0.0]
    vis = spec.visual
    vis.global_.offwidth = int(width)
    vis.global_.offheight = int(height)
    vis.global_.orthographic = 1
    vis.global_.ipd = 0.0  # mono: no eye offset
    vis.quality.offsamples = 0
    vis.quality.shadowsize = 0
    vis.headlight.ambient = [0.45, 0.45, 0.45]
    vis.headlight.diffuse = [0.6, 0.6, 0.6]
    vis.headlight.specular = [0.1, 0.1, 0.1]
    flat = spec.add_material(name="ofc_flat")
    flat.emission = 1.0
    flat.specular = 0.0
    flat.shininess = 0.0
    prefixes = [f"t{k}_" for k in range(scene.n_trials)]
    for k, p in enumerate(prefixes):
        _copy_tree(spec, model, p, BODY_ALPHA, k * np.asarray(scene.trial_offset))
    for i, m in enumerate(scene.markers):
        kw = dict(name=f"marker{i}", rgba=list(m.rgba), material="ofc_flat", group=0)
        if m.kind == "sphere":
            kw.update(type=mujoco.mjtGeom.mjGEOM_SPHERE, pos=m.pos.tolist(),
                      size=[m.size[0], 0.0, 0.0])
        elif m.kind == "box":
            kw.update(type=mujoco.mjtGeom.mjGEOM_BOX, pos=m.pos.tolist(), size=m.size.tolist())
        else:
            pos, quat, half = _capsule_frame(m.pos[0], m.pos[1])
            kw.update(type=mujoco.mjtGeom.mjGEOM_CAPSULE, pos=pos, quat=quat,
                      size=[m.size[0], half, 0.0])
        spec.worldbody.add_site(**kw)
    return spec, {"prefixes": prefixes}


def _compile(spec: mujoco.MjSpec) -> mujoco.MjModel:
    # the render model has no actuators, so the activation callback does not matter
    return spec.compile()


# ------------------------------------------------------------------------------------ GL context

_backend: str | None = None


def _drop_pyopengl() -> None:
    for name in list(sys.modules):
        if name == "OpenGL" or name.startswith("OpenGL.") or name.startswith(
            ("mujoco.egl", "mujoco.osmesa")
        ):
            del sys.modules[name]


def _context_class(backend: str):
    current = os.environ.get("PYOPENGL_PLATFORM", "").lower()
    platform = {"egl": "egl", "osmesa": "osmesa", "glfw": ""}[backend]
    if current != platform:
        _drop_pyopengl()
        if platform:
            os.environ["PYOPENGL_PLATFORM"] = platform
        else:
            os.environ.pop("PYOPENGL_PLATFORM", None)
    if backend == "egl":
        from mujoco.egl import GLContext
    elif backend == "osmesa":
        from mujoco.osmesa import GLContext
    else:
        from mujoco.glfw import GLContext
    return GLContext


def _candidates() -> list[str]:
    requested = os.environ.get("MUJOCO_GL", "").strip().lower()
    if _backend is not None:
        return [_backend]
    if requested in ("osmesa", "glfw"):
        return [requested]
    return ["egl", "osmesa"]


def _open_context(width: int, height: int):
    """A current GL context of the first backend that works; RenderError if none."""
    global _backend
    failures = []
    for backend in _candidates():
        try:
            ctx = _context_class(backend)(width, height)
            ctx.make_current()
        except Exception as exc:  # noqa: BLE001 - any failure means: try the next backend
            reason = " ".join(str(exc).split()) or type(exc).__name__
            failures.append((backend, reason[:160]))
            continue
        _backend = backend
        os.environ["MUJOCO_GL"] = backend
        return ctx
    tried = "; ".join(f"{b}: {r}" for b, r in failures)
    hints = " or ".join(_INSTALL_HINT[b] for b, _ in failures)
    raise RenderError(f"no OpenGL backend for offscreen rendering ({tried}); install {hints}")


def gl_backend() -> str | None:
    """The backend in use (``"egl"``, ``"osmesa"``, ``"glfw"``), None before the first render."""
    return _backend


# ------------------------------------------------------------------------------------ renderer


class SceneRenderer:
    """Renders the frames of a :class:`Scene` (use as a context manager, or call close()).

    ``frame(t)`` returns (height, width, 3) uint8 of step ``t``; ``project(points)``
    gives the pixel (column, row from the top-left) of world points.  ``fps``
    (when given) lets the overlay state the slow-motion factor; ``overlay=False``
    draws no text (title, time, labels); ``samples`` is the multisampling
    (antialiasing) count, 0 by default: on llvmpipe 4 samples cost ~4x the
    frame time (``benchmarks/bench_render.py``).
    """

    def __init__(self, scene: Scene, *, width: int = 640, height: int = 480,
                 fps: float | None = None, overlay: bool = True, samples: int = 0):
        if not isinstance(scene, Scene):
            raise ValueError(f"scene must be a Scene, got {type(scene).__name__}")
        for name, v in (("width", width), ("height", height)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 16 <= v <= 4096:
                raise ValueError(f"{name} must be an integer in 16..4096, got {v!r}")
        self.scene = scene
        self.width, self.height = int(width), int(height)
        self._fps = None if fps is None else _check_fps(fps)
        self._overlay_on = bool(overlay)
        if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or not (
            0 <= samples <= 16
        ):
            raise ValueError(f"samples must be an integer in 0..16, got {samples!r}")
        spec, info = build_spec(scene, width=self.width, height=self.height)
        spec.visual.quality.offsamples = int(samples)
        model = _compile(spec)
        self._layout_from(model, info["prefixes"])
        self._positions = self._trail_positions(model)  # (T, K, ntrail, 3)
        lo, hi = self._bounds()
        frame = _camera_frame(lo, hi)
        self._add_backdrop_and_scale(spec, lo, hi, frame)
        self.model = _compile(spec)
        self._layout_from(self.model, info["prefixes"])  # ids unchanged; recomputed for safety
        self.data = mujoco.MjData(self.model)
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.lookat[:] = frame["lookat"]
        self.camera.azimuth = frame["azimuth"]
        self.camera.elevation = frame["elevation"]
        self.camera.distance = self._distance
        self.camera.orthographic = 1
        self.option = mujoco.MjvOption()
        self.option.sitegroup[:] = 1
        self.option.geomgroup[:] = 1
        self._ctx = _open_context(self.width, self.height)
        try:
            font = (mujoco.mjtFontScale.mjFONTSCALE_150 if self.height >= 720
                    else mujoco.mjtFontScale.mjFONTSCALE_100)
            self._con = mujoco.MjrContext(self.model, font)
            mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._con)
            heads = self._positions.shape[1] * self._positions.shape[2]
            # trail segments (T - 1 per trail), the heads and the links
            extra = heads * scene.T + self._link_positions.shape[1] * self._link_positions.shape[2]
            self._scn = mujoco.MjvScene(
                self.model, maxgeom=self.model.ngeom + self.model.nsite + extra + 100
            )
            for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION,
                         mujoco.mjtRndFlag.mjRND_SKYBOX, mujoco.mjtRndFlag.mjRND_HAZE,
                         mujoco.mjtRndFlag.mjRND_FOG):
                self._scn.flags[flag] = 0
        except Exception:
            self._ctx.free()
            raise
        self._pert = mujoco.MjvPerturb()
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._rgb = np.empty((self.height, self.width, 3), dtype=np.uint8)
        self._n_base: int | None = None
        self._n_trail = 0  # trail segments already in the scene (steps 1..)
        self._trail_step = 0
        plant_model = scene.plant.model
        self._lift = 1.05 * float(plant_model.geom_rbound.max()) if plant_model.ngeom else 0.0
        self._update(0, trails=False)  # the camera is fixed: keep its GL frame
        # mono rendering uses the average of the two eye cameras (offset by +-ipd/2)
        cam = mujoco.mjv_averageCamera(self._scn.camera[0], self._scn.camera[1])
        self._glcam = {
            "pos": np.array(cam.pos, float), "forward": np.array(cam.forward, float),
            "up": np.array(cam.up, float), "center": float(cam.frustum_center),
            "bottom": float(cam.frustum_bottom), "top": float(cam.frustum_top),
            "near": float(cam.frustum_near), "orthographic": bool(cam.orthographic),
        }
        labels = [(m.label, m.label_point, m.rgba) for m in scene.markers if m.label]
        labels.append((_length_label(self.scale_bar_m), self._scale_bar_label_at,
                       (0.2, 0.2, 0.2, 1.0)))
        pix = self.project(np.array([p for _, p, _ in labels]))
        self._labels = [(text, rgba, col, row)
                        for (text, _, rgba), (col, row) in zip(labels, pix, strict=True)]

    # -------------------------------------------------------------- set-up
    def _layout_from(self, model, prefixes) -> None:
        plant_model = self.scene.plant.model
        nq = plant_model.nq
        index = np.empty((len(prefixes), nq), dtype=int)
        for j in range(plant_model.njnt):
            jname = mujoco.mj_id2name(plant_model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint{j}"
            size = _JOINT_QPOS[int(plant_model.jnt_type[j])]
            src = int(plant_model.jnt_qposadr[j])
            for k, p in enumerate(prefixes):
                jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{p}{jname}")
                dst = int(model.jnt_qposadr[jid])
                index[k, src : src + size] = np.arange(dst, dst + size)
        ids = np.array(
            [[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{p}{b}")
              for b in self.scene.trail_bodies] for p in prefixes],
            dtype=int,
        ).reshape(len(prefixes), len(self.scene.trail_bodies))
        body_rgba = []
        for b in self.scene.trail_bodies:
            bid = mujoco.mj_name2id(plant_model, mujoco.mjtObj.mjOBJ_BODY, b)
            g = plant_model.body_geomadr[bid]
            body_rgba.append(plant_model.geom_rgba[g].copy() if g >= 0 else np.array(
                [0.2, 0.4, 0.8, 1.0]))
        colours = np.zeros((len(prefixes), len(body_rgba), 4), dtype=np.float32)
        colours[:] = np.array(body_rgba, dtype=np.float32).reshape(1, -1, 4)
        colours[..., 3] = TRAIL_ALPHA
        links = np.array(
            [[[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{p}{b}") for b in pair]
              for pair in self.scene.links] for p in prefixes],
            dtype=int,
        ).reshape(len(prefixes), len(self.scene.links), 2)
        self._layout = _Layout(qpos_index=index, trail_ids=ids, link_ids=links, colours=colours)

    def _trail_positions(self, model) -> np.ndarray:
        data = mujoco.MjData(model)
        out = np.empty((self.scene.T,) + self._layout.trail_ids.shape + (3,))
        self._link_positions = np.empty((self.scene.T,) + self._layout.link_ids.shape + (3,))
        self._geom_bounds = [np.full(3, np.inf), np.full(3, -np.inf)]
        for t in range(self.scene.T):
            data.qpos[self._layout.qpos_index] = self.scene.qpos[:, t]
            mujoco.mj_kinematics(model, data)
            out[t] = data.xpos[self._layout.trail_ids]
            self._link_positions[t] = data.xpos[self._layout.link_ids]
            if model.ngeom:
                r = model.geom_rbound[:, None]
                self._geom_bounds[0] = np.minimum(self._geom_bounds[0],
                                                  (data.geom_xpos - r).min(axis=0))
                self._geom_bounds[1] = np.maximum(self._geom_bounds[1],
                                                  (data.geom_xpos + r).max(axis=0))
        return out

    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        pts = [self._positions.reshape(-1, 3), self._link_positions.reshape(-1, 3)]
        pts += [np.stack(self._geom_bounds)] if np.all(np.isfinite(self._geom_bounds)) else []
        pts += [m.extent() for m in self.scene.markers]
        allp = np.vstack(pts)
        return allp.min(axis=0), allp.max(axis=0)

    def _add_backdrop_and_scale(self, spec, lo, hi, frame) -> None:
        aspect = self.width / self.height
        u, v = frame["across"]
        span = np.maximum(hi - lo, 1e-3)
        half_w, half_h = 0.5 * span[u], 0.5 * span[v]
        # vertical extent that fits both directions, with a margin
        extent = 1.25 * 2 * max(half_h, half_w / aspect)
        extent = max(extent, 0.05)
        spec.visual.global_.fovy = extent  # orthographic: vertical extent in metres
        self.extent = extent
        view = frame["view_axis"]
        depth = float(span[view])
        self._distance = depth + extent  # beyond everything along the view axis
        centre = 0.5 * (lo + hi)
        bg = spec.worldbody.add_geom(
            name="ofc_backdrop", type=mujoco.mjtGeom.mjGEOM_BOX,
            rgba=list(BACKGROUND_RGBA), material="ofc_flat", contype=0, conaffinity=0,
        )
        size = np.full(3, 2.0 * extent * max(aspect, 1.0))
        size[view] = 1e-3
        pos = centre.copy()
        # behind the content as seen from the camera (which looks along -z, +y or -x)
        sign = 1.0 if view == 1 else -1.0
        pos[view] = centre[view] + sign * (0.5 * depth + 0.01 * extent + 1e-3)
        bg.pos = pos.tolist()
        bg.size = size.tolist()
        # scale bar: a round length near a fifth of the view width, bottom right
        width_m = extent * aspect
        target = width_m / 5
        length = 10 ** math.floor(math.log10(target))
        for mult in (5, 2, 1):
            if mult * length <= target:
                length *= mult
                break
        self.scale_bar_m = length
        a = centre.copy()
        a[u] = centre[u] + 0.5 * width_m - 0.06 * width_m - length
        a[v] = centre[v] + 0.5 * extent - 0.06 * extent
        b = a.copy()
        b[u] += length
        pos_, quat, half = _capsule_frame(a, b)
        spec.worldbody.add_site(
            name="ofc_scale_bar", type=mujoco.mjtGeom.mjGEOM_CAPSULE, pos=pos_, quat=quat,
            size=[0.004 * extent, half, 0.0], rgba=[0.2, 0.2, 0.2, 1.0], material="ofc_flat",
        )
        self._scale_bar_label_at = a.copy()
        self._scale_bar_label_at[v] -= 0.045 * extent

    # -------------------------------------------------------------- projection
    def project(self, points) -> np.ndarray:
        """Pixel coordinates (N, 2) = (column, row from the top) of world points (N, 3)."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise ValueError(f"points must have shape (N, 3), got {np.shape(points)}")
        cam = self._glcam
        pos, fwd, up = cam["pos"], cam["forward"], cam["up"]
        right = np.cross(fwd, up)
        rel = pts - pos
        x, y, z = rel @ right, rel @ up, rel @ fwd
        if not cam["orthographic"]:
            x, y = x * cam["near"] / z, y * cam["near"] / z
        bottom, top = cam["bottom"], cam["top"]
        half_w = 0.5 * (top - bottom) * self.width / self.height
        col = (x - (cam["center"] - half_w)) / (2 * half_w) * self.width
        row = (top - y) / (top - bottom) * self.height
        return np.stack([col, row], axis=1)

    # -------------------------------------------------------------- frames
    def _update(self, t: int, *, trails: bool = True) -> None:
        data = self.data
        data.qpos[self._layout.qpos_index] = self.scene.qpos[:, t]
        mujoco.mj_kinematics(self.model, data)
        mujoco.mj_camlight(self.model, data)
        mujoco.mjv_updateScene(self.model, data, self.option, self._pert, self.camera,
                               mujoco.mjtCatBit.mjCAT_ALL, self._scn)
        if not trails:
            return
        n = self._scn.ngeom
        if self._n_base is None or n != self._n_base or t < self._trail_step:
            self._n_base, self._n_trail, self._trail_step = n, 0, 0
        self._append_trails(t)
        self._scn.ngeom = self._n_base + self._n_trail
        self._add_heads(t)
        self._add_links(t)

    def _add_links(self, t: int) -> None:
        """A line between each linked pair of bodies of every trial (rewritten every frame)."""
        geoms = self._scn.geoms
        line = int(mujoco.mjtGeom.mjGEOM_LINE)
        zero3, eye = np.zeros(3), np.eye(3).ravel()
        rgba = np.array(LINK_RGBA, dtype=np.float32)
        lift = -self._glcam["forward"] * self._lift
        K, nl = self._layout.link_ids.shape[:2]
        for k in range(K):
            for j in range(nl):
                a, b = self._link_positions[t, k, j]
                g = geoms[self._scn.ngeom]
                mujoco.mjv_initGeom(g, line, zero3, zero3, eye, rgba)
                mujoco.mjv_connector(g, line, LINK_WIDTH, a + lift, b + lift)
                self._scn.ngeom += 1

    def _add_heads(self, t: int) -> None:
        """A small opaque dot at each trail body's current position (rewritten every frame)."""
        geoms = self._scn.geoms
        sphere = int(mujoco.mjtGeom.mjGEOM_SPHERE)
        size = np.array([HEAD_RADIUS * self.extent, 0.0, 0.0])
        eye = np.eye(3).ravel()
        # drawn in front of every body copy: moved toward the camera by the largest geom
        lift = -self._glcam["forward"] * self._lift
        K, nb = self._layout.trail_ids.shape
        for k in range(K):
            for j in range(nb):
                rgba = self._layout.colours[k, j].copy()
                rgba[:3] *= 0.6
                rgba[3] = 1.0
                mujoco.mjv_initGeom(geoms[self._scn.ngeom], sphere, size,
                                    self._positions[t, k, j] + lift, eye, rgba)
                self._scn.ngeom += 1

    def _append_trails(self, t: int) -> None:
        """Write the trail segments of steps (trail_step, t] past the per-frame geoms."""
        geoms = self._scn.geoms
        line = int(mujoco.mjtGeom.mjGEOM_LINE)
        zero3, eye = np.zeros(3), np.eye(3).ravel()
        K, nb = self._layout.trail_ids.shape
        for s in range(self._trail_step + 1, t + 1):
            a_all, b_all = self._positions[s - 1], self._positions[s]
            for k in range(K):
                for j in range(nb):
                    g = geoms[self._n_base + self._n_trail]
                    mujoco.mjv_initGeom(g, line, zero3, zero3, eye, self._layout.colours[k, j])
                    mujoco.mjv_connector(g, line, TRAIL_WIDTH, a_all[k, j], b_all[k, j])
                    self._n_trail += 1
        self._trail_step = max(self._trail_step, t)

    def frame(self, t: int) -> np.ndarray:
        """The image (height, width, 3) uint8 of step ``t`` (0-based), trails up to ``t``."""
        if isinstance(t, bool) or not isinstance(t, (int, np.integer)) or not 0 <= t < self.scene.T:
            raise ValueError(f"t must be an integer step in 0..{self.scene.T - 1}, got {t!r}")
        self._ctx.make_current()
        self._update(int(t))
        mujoco.mjr_render(self._rect, self._scn, self._con)
        if self._overlay_on:
            self._overlay(int(t))
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._con)
        return np.flipud(self._rgb).copy()

    def _overlay(self, t: int) -> None:
        font = mujoco.mjtFont.mjFONT_NORMAL
        sc = self.scene
        for text, rgba, col, row in self._labels:  # beside the marker, on a pale box
            w, h = 8 * len(text) + 8, 18
            left = int(min(max(col + 6, 0), self.width - w))
            bottom = int(min(max(self.height - row + 4, 0), self.height - h))
            r, g, b = (0.7 * c for c in rgba[:3])
            mujoco.mjr_label(mujoco.MjrRect(left, bottom, w, h), font, text,
                             1.0, 1.0, 1.0, 0.6, r, g, b, self._con)
        if sc.title:
            mujoco.mjr_overlay(font, mujoco.mjtGridPos.mjGRID_TOPLEFT, self._rect, sc.title, "",
                               self._con)
        slow = 1.0 / (sc.dt * self._fps) if self._fps else None
        info = f"t = {1e3 * t * sc.dt:.0f} ms  |  {sc.n_trials} trials  |  MuJoCo"
        if slow is not None and abs(slow - 1) > 0.05:
            info += f"  |  {slow:.2g}x slower than real time"
        mujoco.mjr_overlay(font, mujoco.mjtGridPos.mjGRID_BOTTOMLEFT, self._rect, info, "",
                           self._con)

    def close(self) -> None:
        con, ctx = getattr(self, "_con", None), getattr(self, "_ctx", None)
        if con is not None:
            if ctx is not None:
                ctx.make_current()
            con.free()
            self._con = None
        if ctx is not None:
            ctx.free()
            self._ctx = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def _length_label(m: float) -> str:
    if m >= 1:
        return f"{m:g} m"
    if m >= 0.01:
        return f"{100 * m:g} cm"
    return f"{1000 * m:g} mm"


# ------------------------------------------------------------------------------------ writers


def _check_out(out) -> Path:
    path = Path(out).expanduser()
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f"out must end in one of {', '.join(VIDEO_SUFFIXES)}, got {str(out)!r}")
    return path


def _write(frames: Sequence[np.ndarray], path: Path, fps: float, hold: float) -> None:
    """Write ``frames``; the last one stays ``hold`` seconds longer."""
    suffix = path.suffix.lower()
    tmp = path.with_name(f".{path.stem}.partial{path.suffix}")
    try:
        if suffix == ".mp4":
            try:
                import imageio.v2 as imageio
                import imageio_ffmpeg  # noqa: F401
            except ImportError as exc:
                raise RenderError(
                    f"writing .mp4 needs imageio and imageio-ffmpeg ({exc}); "
                    "install them with: pip install 'ofc_mj[render]'"
                ) from None
            with imageio.get_writer(tmp, format="FFMPEG", mode="I", fps=fps, codec="libx264",
                                    pixelformat="yuv420p", macro_block_size=1,
                                    ffmpeg_log_level="error") as w:
                for f in frames:
                    w.append_data(f)
                for _ in range(int(round(hold * fps))):
                    w.append_data(frames[-1])
        else:
            try:
                from PIL import Image
            except ImportError:
                raise RenderError(
                    f"writing {suffix} needs Pillow; install it with: pip install 'ofc_mj[render]'"
                ) from None
            if suffix == ".png":
                Image.fromarray(frames[-1]).save(tmp, format="PNG")
            else:
                images = [Image.fromarray(f).quantize(colors=255, method=Image.Quantize.MEDIANCUT)
                          for f in frames]
                step_ms = max(int(round(1000 / fps)), 20)  # GIF delays are 10 ms units
                durations = [step_ms] * len(images)
                durations[-1] += int(round(1000 * hold))
                images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                               duration=durations, loop=0)
        tmp.replace(path)
    finally:
        if tmp.exists():
            tmp.unlink()


def render_frames(scene: Scene, *, width: int = 640, height: int = 480,
                  fps: float | None = None) -> list[np.ndarray]:
    """The frames of ``scene``, one per step 0..T-1 (``fps`` only for the overlay text)."""
    with SceneRenderer(scene, width=width, height=height, fps=fps) as r:
        return [r.frame(t) for t in range(scene.T)]


def _check_fps(fps) -> float:
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not 1 <= fps <= 240:
        raise ValueError(f"fps must be a number in 1..240, got {fps!r}")
    return float(fps)


def render_scene(scene: Scene, *, width: int = 640, height: int = 480, fps: float = 30.0,
                 out, hold: float = 1.0) -> Path:
    """Render ``scene`` to ``out`` (``.mp4``, ``.gif``, or ``.png``: the last frame).

    One frame per time step, the last one shown ``hold`` seconds longer; the
    file is written under a temporary name and renamed when complete.  Returns
    the path written.

    Raises:
      ValueError: bad arguments (``out`` suffix; odd width or height for mp4).
      RenderError: no OpenGL backend, or the video library is missing.
    """
    if not isinstance(scene, Scene):
        raise ValueError(f"scene must be a Scene, got {type(scene).__name__}")
    path = _check_out(out)
    fps = _check_fps(fps)
    if path.suffix.lower() == ".mp4" and (int(width) % 2 or int(height) % 2):
        raise ValueError(f"mp4 (yuv420p) needs an even width and height, got {width}x{height}")
    if isinstance(hold, bool) or not (isinstance(hold, (int, float)) and math.isfinite(hold)
                                      and hold >= 0):
        raise ValueError(f"hold must be a number of seconds >= 0, got {hold!r}")
    if not path.parent.is_dir():
        raise ValueError(f"out's folder {str(path.parent)!r} does not exist")
    frames = render_frames(scene, width=width, height=height, fps=fps)
    _write(frames, path, fps, hold)
    return path
