"""Headless MuJoCo rendering: an OpenGL context without a display, RGB and segmentation frames.

The OpenGL backend is MUJOCO_GL when set (`egl`, `osmesa` or `glfw`), else EGL when libEGL is
installed (Mesa's software rasteriser on a CPU-only host, the NVIDIA driver on a GPU host), else
OSMesa when libOSMesa is, else GLFW (needs a display). The choice is made when the first
renderer is created and written back to MUJOCO_GL so that later imports agree; PyOpenGL fixes
its platform at first import, so the backend cannot change within a process.
On a bare Linux host: `apt-get install libegl1 libgl1-mesa-dri` (EGL) or `libosmesa6` (OSMesa).

mujoco.Renderer is not used because it picks its backend from MUJOCO_GL when mujoco is first
imported, which an application importing mjxgrasp has usually done already.
"""

from __future__ import annotations

import ctypes.util
import dataclasses
import os

import mujoco
import numpy as np

BACKENDS = ("egl", "osmesa", "glfw")
HAND_GROUP = 3  # hand collision geoms are in geom group 3 (models/hand.xml), hidden by default
POINT_RGBA = np.array([1.0, 0.85, 0.1, 1.0], np.float32)  # contact points
NORMAL_RGBA = np.array([0.1, 0.8, 1.0, 1.0], np.float32)  # contact normals, into the object
POINT_RADIUS = 0.004  # m
NORMAL_LENGTH = 0.04  # m
NORMAL_WIDTH = 0.003  # m, arrow shaft radius


class RenderError(RuntimeError):
    """No OpenGL context could be created (no EGL, OSMesa or display), or a bad frame request."""


def gl_backend() -> str:
    """The OpenGL backend offscreen rendering uses (see the module docstring)."""
    env = os.environ.get("MUJOCO_GL", "").strip().lower()
    if env:
        if env not in BACKENDS:
            raise RenderError(f"MUJOCO_GL={env!r}: offscreen rendering supports {BACKENDS}")
        return env
    platform = os.environ.get("PYOPENGL_PLATFORM", "").strip().lower()
    if platform in ("egl", "osmesa"):  # PyOpenGL would refuse the other one
        return platform
    if ctypes.util.find_library("EGL"):
        return "egl"
    if ctypes.util.find_library("OSMesa"):
        return "osmesa"
    return "glfw"


def gl_context(width: int, height: int):
    """A current OpenGL context of the gl_backend() for a width x height pixel framebuffer."""
    backend = gl_backend()
    try:
        if backend == "egl":
            from mujoco.egl import GLContext
        elif backend == "osmesa":
            from mujoco.osmesa import GLContext
        else:
            from mujoco.glfw import GLContext
        ctx = GLContext(width, height)
        ctx.make_current()
    except Exception as e:  # ImportError, OSError, PyOpenGL and GLFW errors alike
        raise RenderError(
            f"no OpenGL context for headless rendering (backend {backend}: {e}). Install EGL "
            "(apt-get install libegl1 libgl1-mesa-dri) or OSMesa (libosmesa6 and "
            "MUJOCO_GL=osmesa)") from e
    os.environ.setdefault("MUJOCO_GL", backend)
    return ctx


def _check_size(model: mujoco.MjModel, width: int, height: int) -> None:
    vis = model.vis.global_
    for name, v, cap in (("width", width, vis.offwidth), ("height", height, vis.offheight)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 16 <= v <= cap:
            raise ValueError(f"{name} must be an integer in [16, {cap}] pixels (the model's "
                             f"offscreen buffer, <visual><global off{name}>), got {v!r}")


@dataclasses.dataclass(frozen=True)
class FreeCamera:
    """A camera looking at `lookat` (3,) m from `distance` m, azimuth and elevation in degrees
    (MuJoCo's free camera), for a model without a camera of its own."""

    lookat: tuple
    distance: float
    azimuth: float = 135.0
    elevation: float = -25.0


class Offscreen:
    """Frames of `camera` at width x height pixels, rendered by MuJoCo into an offscreen buffer.

    camera: the name of one of the model's cameras, or a FreeCamera. One OpenGL and MuJoCo
    render context serves every model compiled from the same MJCF (the object's size may
    differ: geometry is taken from each frame's model). Use as a context manager, or call
    close().
    """

    def __init__(self, model: mujoco.MjModel, width: int = 320, height: int = 240,
                 camera: str | FreeCamera = "grasp"):
        _check_size(model, width, height)
        self._cam = mujoco.MjvCamera()
        if isinstance(camera, FreeCamera):
            self._cam.type = mujoco.mjtCamera.mjCAMERA_FREE
            self._cam.lookat[:] = camera.lookat
            self._cam.distance, self._cam.azimuth = camera.distance, camera.azimuth
            self._cam.elevation = camera.elevation
        else:
            self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
            self._cam.fixedcamid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
            if self._cam.fixedcamid < 0:
                names = [model.camera(i).name for i in range(model.ncam)]
                raise ValueError(f"camera {camera!r} is not in the model; it has {names}")
        self.width, self.height = int(width), int(height)
        self._gl = gl_context(self.width, self.height)
        self._con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._con)
        self._scene = mujoco.MjvScene(model, maxgeom=2000)
        self._opt = mujoco.MjvOption()
        self._opt.geomgroup[HAND_GROUP] = 1
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)

    def __enter__(self) -> "Offscreen":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Free the render and OpenGL contexts (the renderer is unusable afterwards)."""
        if self._gl is not None:
            self._gl.make_current()
            self._con.free()
            self._gl.free()
            self._gl = None

    def _update(self, m: mujoco.MjModel, d: mujoco.MjData, contacts) -> None:
        if self._gl is None:
            raise RenderError("this Offscreen renderer is closed")
        self._gl.make_current()
        mujoco.mjv_updateScene(m, d, self._opt, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL,
                               self._scene)
        if contacts is not None:
            add_contact_markers(self._scene, *contacts)

    def _read(self) -> np.ndarray:
        rgb = np.empty((self.height, self.width, 3), np.uint8)
        mujoco.mjr_render(self._rect, self._scene, self._con)
        mujoco.mjr_readPixels(rgb, None, self._rect, self._con)
        return np.flipud(rgb)  # OpenGL's rows run bottom to top

    def rgb(self, m: mujoco.MjModel, d: mujoco.MjData, contacts=None) -> np.ndarray:
        """The frame of state d (kinematics computed, e.g. by mj_forward): (H, W, 3) uint8.

        contacts: optional (pos (N, 3), normal (N, 3)) in world coordinates, m: drawn as dots
        with arrows ending at the point along the normal.
        """
        self._update(m, d, contacts)
        return self._read()

    def rgb_at(self, m: mujoco.MjModel, qpos, contacts=None) -> np.ndarray:
        """rgb of configuration qpos (nq,) of m at rest (its kinematics by mj_forward)."""
        d = mujoco.MjData(m)
        d.qpos[:] = qpos
        mujoco.mj_forward(m, d)
        return self.rgb(m, d, contacts)

    def segmentation(self, m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
        """Which geom each pixel shows: (H, W) int32 geom ids, -1 for background."""
        self._update(m, d, None)
        flags = self._scene.flags
        seg, idc = mujoco.mjtRndFlag.mjRND_SEGMENT, mujoco.mjtRndFlag.mjRND_IDCOLOR
        flags[seg] = flags[idc] = 1
        try:
            rgb = self._read().astype(np.int64)
        finally:
            flags[seg] = flags[idc] = 0
        segid = rgb[..., 0] + (rgb[..., 1] << 8) + (rgb[..., 2] << 16)  # 0 = background
        ngeom = self._scene.ngeom
        lut = np.full(ngeom + 2, -1, np.int32)  # the last entry: any colour that is no id
        for g in self._scene.geoms[:ngeom]:
            if g.segid >= 0 and g.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                lut[g.segid + 1] = g.objid
        return lut[np.minimum(segid, ngeom + 1)]


def add_contact_markers(scene: mujoco.MjvScene, pos, normal) -> None:
    """Append a dot per contact point pos (N, 3) m and an arrow along normal (N, 3) (unit,
    pointing into the object) that ends at the point, to an updated scene."""
    pos, normal = np.asarray(pos, np.float64), np.asarray(normal, np.float64)
    eye = np.eye(3).ravel()
    for p, n in zip(pos, normal):
        if scene.ngeom + 2 > scene.maxgeom:
            break
        g = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_SPHERE, np.full(3, POINT_RADIUS), p, eye,
                            POINT_RGBA)
        a = scene.geoms[scene.ngeom + 1]
        mujoco.mjv_initGeom(a, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), eye,
                            NORMAL_RGBA)
        mujoco.mjv_connector(a, mujoco.mjtGeom.mjGEOM_ARROW, NORMAL_WIDTH,
                             p - NORMAL_LENGTH * n, p)
        scene.ngeom += 2
