"""Grasp planning from the object's size: wrist pose and fingertip targets, in the world frame.

Two strategies (GraspConfig.grasp_strategy): "thumb_over" (below) and "opposition" (at the end
of this docstring).

The box stands centred on the table (x: grasp axis, y: width, z: height). The inverted hand
sits on the -x side with its palm facing +x: the four fingers press on the -x face, the thumb
reaches over the top and presses on the +x face. Fingertip sites are the centres of the pads'
curvature, so a target on a face lies one pad radius outside it.

The hand's numbers (its open pose, the thumb depths, the opposition table) come from its table,
scene.hand (hands/table.py; the DexHand's in hands/dexhand.py); the opposing finger (the thumb)
is alone on the +x face, every other finger on the -x face.

The wrist is placed from the fingers' open pose (hand.open_pose), which is their pre-grasp
pose: the tips sit `pregrasp_clearance` (on average) outside the -x face, the palm's proximal
end `TOP_GAP` above the box top (room for the thumb to cross it). The thumb aims
hand.thumb_depths[0] below the top edge, the deepest its layout reaches on a 6 cm box without
its inner phalanges touching the top edge; the fingers' targets keep their open-pose height,
clamped into the face and above the table.

"opposition": the hand is mounted tilted by OPPOSITION_TILT about the world y axis
(strategy_scene; the constant's home is hands/opposition.py, whose table search mounts it so
too), its palm over the box facing down and +x, the fingers pointing down and back (-x) and
the thumb hanging down beyond the +x face. The four fingertips press on the -x face and
the thumb on the +x face, all at one height, OPPOSITION_DEPTH below the top: opposed point
contacts, in force closure with Coulomb friction alone. The wrist and the IK's start pose come
from the hand's opposition table (hand.opposition), measured offline with MuJoCo C kinematics
(hands/opposition.py; per box thickness: a pose whose thumb and fingertips are level, their
pads facing the faces, the hand clear of the box above the contacts and the curling joints
farthest from their upper limits, so that the squeeze has room).
Boxes thicker than the table's range are still attempted; what the hand cannot span leaves the
IK off its targets by more than a pad radius and fails as "ik".
"""

from __future__ import annotations

import copy
import dataclasses
import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from mjxgrasp.config import GRASP_STRATEGIES, GraspConfig
from mjxgrasp.errors import ConfigError, SceneError
from mjxgrasp.hands.opposition import OPPOSITION_DEPTH, OPPOSITION_TILT, tilt_palm
from mjxgrasp.model.scene import Scene, mjx_model_of

TOP_GAP = 0.05  # m, palm base (wrist) above the box top
STRATEGIES = GRASP_STRATEGIES  # the planner's name for them

# --- "opposition" (its tilt and depth: OPPOSITION_TILT, OPPOSITION_DEPTH of hands/opposition.py)
APPROACH_HEIGHT = 0.06  # m, the hand starts this far above its pre-grasp pose
TABLE_MARGIN = 0.005  # m, fingertip pads kept this far above the table


@dataclasses.dataclass(frozen=True)
class HandGeometry:
    """Offsets of the open hand, measured once with MuJoCo C (wrist at the origin)."""

    q_open: np.ndarray  # (J,) open finger pose, rad
    tip_open: np.ndarray  # (F, 3) tip sites at q_open relative to the wrist position, m
    pivot: np.ndarray  # (F, 3) each finger's pivot joint (hand.pivots), same frame, m
    pad: np.ndarray  # (F,) pad radii, m


@functools.lru_cache(maxsize=8)
def strategy_scene(scene: Scene, strategy: str) -> Scene:
    """The scene with the hand mounted for `strategy` (GraspConfig.grasp_strategy): the same
    scene for "thumb_over"; for "opposition" a copy whose palm is turned OPPOSITION_TILT about
    the world y axis (MuJoCo C and MJX models alike; crosscheck.c_model copies the palm's
    orientation from scene.mj_model). A scene already mounted for `strategy` is returned as is."""
    if strategy not in STRATEGIES:
        raise ConfigError(f"strategy must be one of {STRATEGIES}, got {strategy!r}")
    if strategy not in scene.hand.strategies:
        raise ConfigError(f"grasp_strategy: hand {scene.hand.name!r} supports "
                          f"{scene.hand.strategies}, not {strategy!r}")
    if scene.mount == strategy:
        return scene
    if scene.mount != "thumb_over":
        raise SceneError(f"scene: mounted for {scene.mount!r}; pass the scene of load_scene()")
    m = copy.copy(scene.mj_model)
    tilt_palm(m, scene.hand.palm, OPPOSITION_TILT)
    return dataclasses.replace(scene, mj_model=m, mjx_model=mjx_model_of(m, scene.object_geom)[0],
                               mount=strategy)


def plan_depths(scene: Scene, cfg: GraspConfig) -> tuple[float, ...]:
    """Depths (m) of the contacts below the box top that the rollout tries, in order: the
    thumb's (hand.thumb_depths) or, for "opposition", every contact's."""
    if cfg.grasp_strategy == "opposition":
        return (OPPOSITION_DEPTH,)
    return scene.hand.thumb_depths


@functools.lru_cache(maxsize=8)
def hand_geometry(scene: Scene) -> HandGeometry:
    m = scene.mj_model
    d = mujoco.MjData(m)
    q = scene.hand.q_open()
    d.qpos[:] = scene.home_qpos
    d.qpos[scene.wrist_qpos] = 0.0
    d.qpos[scene.finger_qpos] = q
    mujoco.mj_kinematics(m, d)
    pitch = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in scene.hand.pivots]
    return HandGeometry(q_open=q, tip_open=d.site_xpos[scene.tip_site].copy(),
                        pivot=d.xanchor[pitch].copy(), pad=scene.pad_radius.copy())


def surface_x(scene: Scene, size: jax.Array, y, z, pad, side: float):
    """x of a pad centre (radius pad, m) touching the object of extents `size` (3,) m on its
    `side` (+1: +x, -1: -x) at (y, z), m (arrays broadcast): the face at +-w/2 for a box; for
    round shapes (objects.py) the point on the surface offset by pad along its normal (a
    cylinder's or capsule's side: its circle at y; a sphere's, or a capsule's cap above or below
    its side: the sphere at (y, z)); for a convex mesh the hull's faces moved out by pad, along
    the line at (y, z). z=None: at half height (the fingers of "thumb_over", whose height the
    arc of their pitch joint sets). The fingers' straight inward moves stay along x: the
    contact itself is found by the simulation."""
    w, h = size[0], size[2]
    kind = scene.object_shape
    shape = jnp.broadcast_shapes(jnp.shape(y), jnp.shape(pad), jnp.shape(z) if z is not None
                                 else ())
    if kind == "box":
        return side * jnp.broadcast_to(w / 2 + pad, shape)
    zb = jnp.zeros(()) if z is None else z - h / 2  # height above the body's centre
    if kind == "mesh":
        pl = scene.object_mesh.planes  # (F, 4): n . p + d <= 0 inside, body frame
        nx = side * pl[:, 0]
        keep = nx > 1e-9  # the faces a ray from the centre towards `side` leaves through
        n, d, nx = pl[keep], pl[keep, 3], nx[keep]
        y_, z_, p_ = (jnp.asarray(a)[..., None] for a in (y, zb, pad))
        t = jnp.min((p_ - d - n[:, 1] * y_ - n[:, 2] * z_) / nx, axis=-1)
        return side * jnp.broadcast_to(t, shape)
    r = w / 2
    big = (r + pad) ** 2
    if kind == "cylinder" or z is None:
        return side * jnp.sqrt(jnp.maximum(big - y**2, 0.0))
    # a sphere's centre, or the nearest cap's centre of a capsule
    dz = zb if kind == "sphere" else zb - jnp.clip(zb, -(h / 2 - r), h / 2 - r)
    return side * jnp.sqrt(jnp.maximum(big - y**2 - dz**2, 0.0))


def plan_grasp(scene: Scene, size: jax.Array, cfg: GraspConfig,
               thumb_depth: float | jax.Array | None = None, params: dict | None = None) -> dict:
    """Plan one grasp of a box of full extents `size` (3,) m resting centred on the table.

    `thumb_depth` (m) is how far below the top edge the thumb's target lies (for "opposition":
    every target; plan_depths lists the depths tried; None: the first of them). `scene` must
    be mounted for cfg.grasp_strategy (strategy_scene). `params` ({name: () value}, the columns
    of mjxgrasp.grasp.params, traced) replaces the planner's lengths and cfg's squeeze,
    max_overshoot and pregrasp_clearance; None: those constants, today's grasp.

    Returns a dict of arrays:
      wrist (3,): pre-grasp wrist position (slide joints), m
      wrist_start (3,): where the rollout starts, APPROACH_HEIGHT above `wrist`, m
      contact (F, 3): planned fingertip-site positions at contact, m (the hand's finger order)
      inward (F, 3): unit inward normal of the face each fingertip presses on
      pregrasp (F, 3), squeeze (F, 3), overshoot (F, 3): the targets moved pregrasp_clearance
        outward, squeeze and squeeze + max_overshoot inward (for the fingers along the arc of
        their pitch joint, which is nearly the inward normal), m
      q_open (J,): open finger pose the IK starts from, rad
    """
    if thumb_depth is None:
        thumb_depth = plan_depths(scene, cfg)[0]
    if params is not None:
        thumb_depth = thumb_depth + params["depth_offset"]
    if cfg.grasp_strategy == "opposition":
        return _plan_opposition(scene, size, cfg, thumb_depth, params)
    return _plan_thumb_over(scene, size, cfg, thumb_depth, params)


def _plan_thumb_over(scene: Scene, size: jax.Array, cfg: GraspConfig, thumb_depth,
                     params: dict | None) -> dict:
    """plan_grasp of the thumb-over strategies: the fingers on the -x face along their pitch
    arcs, the opposing finger (thumb) on the +x face thumb_depth below the top edge."""
    v = _lengths(cfg, params)
    geo = hand_geometry(scene)
    k0, o = scene.hand.opposing_index, scene.hand.others  # the thumb; the fingers
    dt = size.dtype
    w, depth, h = size[0], size[1], size[2]
    tip = jnp.asarray(geo.tip_open, dt)
    pad = jnp.asarray(geo.pad, dt)
    c = v["clearance"]

    # the open tips are c from the face on average (+-3 mm: the finger bases are staggered)
    wx = -w / 2 - pad[o].mean() - c - tip[o, 0].mean()
    wy = _shifted(-tip[o, 1].mean(), params)
    wz = h + v["top_gap"]
    wrist = jnp.stack([wx, wy, wz])

    # A finger's targets lie on the arc its open tip sweeps about the pitch joint, so that
    # pitch alone reaches them (moving along x at constant height would need the flexor and
    # DIP joints to extend past zero).
    pivot = jnp.asarray(geo.pivot[o], dt) + wrist
    radius = jnp.linalg.norm((tip[o] - jnp.asarray(geo.pivot[o], dt))[:, ::2], axis=-1)

    def finger_points(x):  # (F-1,) target x -> (F-1, 3) points on the arcs
        z = pivot[:, 2] - jnp.sqrt(jnp.maximum(radius**2 - (x - pivot[:, 0]) ** 2, 0.0))
        return jnp.stack([x, fy, jnp.maximum(z, pad[o] + TABLE_MARGIN)], axis=1)

    fy = jnp.clip(wy + tip[o, 1], -depth / 2 + pad[o], depth / 2 - pad[o])
    face = surface_x(scene, size, fy, None, pad[o], -1.0)  # (F-1,) x of the pads on the -x side
    tz = jnp.maximum(h - thumb_depth, pad[k0] + TABLE_MARGIN)
    thumb = jnp.stack([surface_x(scene, size, fy.mean(), tz, pad[k0], 1.0), fy.mean(), tz])
    inward = _inward(scene, dt)

    def targets(depth_in):  # points depth_in inside the contact surfaces (negative: outside)
        t = thumb + depth_in * inward[k0]
        return _by_finger(scene, t, finger_points(face + depth_in))

    pregrasp = targets(-c).at[o].set(tip[o] + wrist)  # fingers: exactly their open pose

    return dict(
        wrist=wrist,
        wrist_start=_start(wrist, v["approach"], dt),
        contact=targets(0.0),
        inward=inward,
        pregrasp=pregrasp,
        squeeze=targets(v["squeeze"]),
        overshoot=targets(v["squeeze"] + v["overshoot"]),
        q_open=jnp.asarray(geo.q_open, dt),
    )


def _lengths(cfg: GraspConfig, params: dict | None) -> dict:
    """The plan's free lengths, m: params' (traced) where given, else cfg's and the constants."""
    if params is not None:
        return params
    return dict(clearance=cfg.pregrasp_clearance, squeeze=cfg.squeeze,
                overshoot=cfg.max_overshoot, approach=APPROACH_HEIGHT, top_gap=TOP_GAP)


def _shifted(wy, params: dict | None):
    """The wrist's y moved by params' lateral offset (None: unchanged, not even by + 0)."""
    return wy if params is None else wy + params["lateral"]


def _start(wrist: jax.Array, approach, dtype) -> jax.Array:
    """(3,) the rollout's first wrist position: `approach` m above `wrist`."""
    if isinstance(approach, float):
        return wrist + jnp.asarray([0, 0, approach], dtype)
    return wrist + jnp.zeros(3, dtype).at[2].set(jnp.asarray(approach, dtype))


def _inward(scene: Scene, dtype) -> jax.Array:
    """(F, 3) the inward normals: -x for the opposing finger, +x for the others."""
    n = np.tile([1.0, 0.0, 0.0], (scene.hand.n_fingers, 1))
    n[scene.hand.opposing_index] = -n[scene.hand.opposing_index]
    return jnp.asarray(n, dtype)


def _by_finger(scene: Scene, opposing: jax.Array, others: jax.Array) -> jax.Array:
    """(F, ...) rows in the hand's finger order from the opposing finger's row and the others'."""
    k0 = scene.hand.opposing_index
    return jnp.concatenate([others[:k0], opposing[None], others[k0:]], axis=0)


def _table(scene: Scene):
    t = scene.hand.opposition
    if t is None:
        raise ConfigError(f"grasp_strategy: hand {scene.hand.name!r} has no opposition table "
                          "(hands.table.OppositionTable)")
    return t


@functools.lru_cache(maxsize=8)
def _opposition_y(scene: Scene) -> np.ndarray:
    """(F,) tip y relative to the wrist at the table's middle pose, m (the curls move the tips
    in the x-z plane only)."""
    m = scene.mj_model
    d = mujoco.MjData(m)
    t = _table(scene)
    k = len(t.w) // 2
    d.qpos[:] = scene.home_qpos
    d.qpos[scene.wrist_qpos] = 0.0
    d.qpos[scene.finger_qpos] = np.concatenate([rows[k] for rows in t.pose])
    mujoco.mj_kinematics(m, d)
    return d.site_xpos[scene.tip_site, 1].copy()


def _plan_opposition(scene: Scene, size: jax.Array, cfg: GraspConfig, depth,
                     params: dict | None = None) -> dict:
    """plan_grasp for "opposition" (see the module docstring); the same dict."""
    if scene.mount != "opposition":
        raise SceneError("scene: plan 'opposition' on strategy_scene(scene, 'opposition')")
    dt = size.dtype
    w, width, h = size[0], size[1], size[2]
    pad = jnp.asarray(scene.pad_radius, dt)
    t = _table(scene)
    k0, o = scene.hand.opposing_index, scene.hand.others

    def arr(v):
        return jnp.asarray(np.asarray(v, np.float64), dt)

    tw = arr(t.w)

    def interp(col):  # table column (W,) -> value at this thickness (clamped at the ends)
        return jnp.interp(w, tw, col)

    y = jnp.asarray(_opposition_y(scene), dt)
    zc = jnp.maximum(h - depth, pad.max() + TABLE_MARGIN)  # the contacts' height
    wy = _shifted(-y[o].mean(), params)  # the fingers centred on the face
    wrist = jnp.stack([-interp(arr(t.x)), wy, zc - interp(arr(t.z))])
    ty = jnp.clip(wy + y, -width / 2 + pad, width / 2 - pad)
    x = _by_finger(scene, surface_x(scene, size, ty[k0:k0 + 1], zc, pad[k0:k0 + 1], 1.0)[0],
                   surface_x(scene, size, ty[o], zc, pad[o], -1.0))
    contact = jnp.stack([x, ty, jnp.broadcast_to(zc, (scene.hand.n_fingers,))], axis=1)
    inward = _inward(scene, dt)
    q_open = jnp.concatenate([jax.vmap(interp, in_axes=1)(arr(rows)) for rows in t.pose])
    v = _lengths(cfg, params)
    return dict(
        wrist=wrist,
        wrist_start=_start(wrist, v["approach"], dt),
        contact=contact,
        inward=inward,
        pregrasp=contact - v["clearance"] * inward,
        squeeze=contact + v["squeeze"] * inward,
        overshoot=contact + (v["squeeze"] + v["overshoot"]) * inward,
        q_open=q_open,
    )
