"""Grasp planning from the object's size: wrist pose and fingertip targets, in the world frame.

The box stands centred on the table (x: grasp axis, y: width, z: height). The inverted hand
sits on the -x side with its palm facing +x: the four fingers press on the -x face, the thumb
reaches over the top and presses on the +x face. Fingertip sites are the centres of the pads'
curvature, so a target on a face lies one pad radius outside it.

The wrist is placed from the fingers' open pose (`FINGER_OPEN`): their tips sit
`pregrasp_clearance` outside the -x face, the palm's proximal end `TOP_GAP` above the box top
(room for the thumb to cross it). The thumb aims `THUMB_DEPTH` below the top edge, the deepest
its layout reaches on a 6 cm box; the fingers' targets keep their open-pose height, clamped into
the face and above the table.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from mjxgrasp.config import GraspConfig
from mjxgrasp.scene import Scene

FINGER_OPEN = (0.0, 0.0, 0.1, 0.1)  # yaw, pitch, flexor, dip of each finger before closing, rad
THUMB_OPEN = (0.0, 0.0, 0.0, 0.9, 0.4)  # thumb start: curled down, beyond the far face, rad
TOP_GAP = 0.045  # m, palm base (wrist) above the box top
THUMB_DEPTH = 0.04  # m, thumb target below the box top
APPROACH_HEIGHT = 0.06  # m, the hand starts this far above its pre-grasp pose
TABLE_MARGIN = 0.005  # m, fingertip pads kept this far above the table


@dataclasses.dataclass(frozen=True)
class HandGeometry:
    """Offsets of the open hand, measured once with MuJoCo C (wrist at the origin)."""

    q_open: np.ndarray  # (21,) open finger pose, rad
    tip_open: np.ndarray  # (5, 3) tip sites at q_open relative to the wrist position, m
    pad: np.ndarray  # (5,) pad radii, m


@functools.lru_cache(maxsize=8)
def hand_geometry(scene: Scene) -> HandGeometry:
    m = scene.mj_model
    d = mujoco.MjData(m)
    q = np.concatenate([THUMB_OPEN] + [FINGER_OPEN] * 4)
    d.qpos[:] = scene.home_qpos
    d.qpos[scene.wrist_qpos] = 0.0
    d.qpos[scene.finger_qpos] = q
    mujoco.mj_kinematics(m, d)
    return HandGeometry(q_open=q, tip_open=d.site_xpos[scene.tip_site].copy(),
                        pad=scene.pad_radius.copy())



def plan_grasp(scene: Scene, size: jax.Array, cfg: GraspConfig) -> dict:
    """Plan one grasp of a box of full extents `size` (3,) m resting centred on the table.

    Returns a dict of arrays:
      wrist (3,): pre-grasp wrist position (slide joints), m
      wrist_start (3,): where the rollout starts, APPROACH_HEIGHT above `wrist`, m
      contact (5, 3): planned fingertip-site positions at contact, m
      inward (5, 3): unit inward normal of the face each fingertip presses on
      pregrasp (5, 3), squeeze (5, 3), overshoot (5, 3): contact - clearance * inward,
        contact + squeeze * inward, contact + (squeeze + max_overshoot) * inward, m
      q_open (21,): open finger pose the IK starts from, rad
    """
    geo = hand_geometry(scene)
    dt = size.dtype
    w, depth, h = size[0], size[1], size[2]
    tip = jnp.asarray(geo.tip_open, dt)
    pad = jnp.asarray(geo.pad, dt)
    c = cfg.pregrasp_clearance

    wx = -w / 2 - pad[1:].mean() - c - tip[1:, 0].mean()
    wy = -tip[1:, 1].mean()
    wz = h + TOP_GAP
    wrist = jnp.stack([wx, wy, wz])

    fy = jnp.clip(wy + tip[1:, 1], -depth / 2 + pad[1:], depth / 2 - pad[1:])
    fz = jnp.maximum(wz + tip[1:, 2], pad[1:] + TABLE_MARGIN)
    fingers = jnp.stack([jnp.broadcast_to(-w / 2 - pad[1:], (4,)), fy, fz], axis=1)
    thumb = jnp.stack([w / 2 + pad[0], fy.mean(),
                       jnp.maximum(h - THUMB_DEPTH, pad[0] + TABLE_MARGIN)])
    contact = jnp.concatenate([thumb[None], fingers], axis=0)
    inward = jnp.asarray([[-1.0, 0, 0]] + [[1.0, 0, 0]] * 4, dt)
    return dict(
        wrist=wrist,
        wrist_start=wrist + jnp.asarray([0, 0, APPROACH_HEIGHT], dt),
        contact=contact,
        inward=inward,
        pregrasp=contact - c * inward,
        squeeze=contact + cfg.squeeze * inward,
        overshoot=contact + (cfg.squeeze + cfg.max_overshoot) * inward,
        q_open=jnp.asarray(geo.q_open, dt),
    )
