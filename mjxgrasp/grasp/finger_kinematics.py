"""Tip-site positions and analytic Jacobians from each finger's own chain (pure JAX).

Each finger is a serial chain hanging off a common root body (the palm), which hangs off the
world through the wrist's slides. The chains are read from the MjModel once per scene, in
numpy; evaluating them is a handful of 3 x 3 products per joint, batched over the F fingers
(shorter chains padded with identity steps), instead of MJX kinematics of the whole model and a
forward-mode Jacobian over all the finger joints (21 on the DexHand).

The conventions are MuJoCo's (mj_kinematics): a body's frame is its parent's moved by body_pos
and body_quat, then by each of its joints in order, a hinge rotating by qpos - qpos0 about
jnt_axis through jnt_pos, a slide translating by qpos - qpos0 along jnt_axis (both in the body
frame). A hinge's Jacobian column is axis x (p_tip - anchor), a slide's is its axis.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from mjxgrasp.errors import SceneError
from mjxgrasp.model.scene import Scene

_HINGE, _SLIDE = int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)


class Links(NamedTuple):
    """A chain of L steps (numpy, float64), each a body offset then one joint (or none).

    Leading dims (...) stack chains (the fingers). A body with several joints takes one step
    per joint, all but the first with an identity offset; a body without joints, or a padding
    step, has a joint of neither kind.
    """

    rot: np.ndarray  # (..., L, 3, 3) body offset rotation (body_quat), in the previous frame
    pos: np.ndarray  # (..., L, 3) body offset (body_pos), m
    axis: np.ndarray  # (..., L, 3) unit joint axis in the body frame
    anchor: np.ndarray  # (..., L, 3) joint position in the body frame, m
    hinge: np.ndarray  # (..., L) 1.0 for a hinge, else 0.0
    slide: np.ndarray  # (..., L) 1.0 for a slide, else 0.0
    qpos0: np.ndarray  # (..., L) the joint's reference qpos (0 where no joint)
    qpos_adr: np.ndarray  # (..., L) int, the joint's qpos address (0 where no joint)
    finger_col: np.ndarray  # (..., L) int, the joint's index in q (J,), -1 if not a finger's


class Chains(NamedTuple):
    """Everything the kinematics read from the model, resolved once (numpy)."""

    base: Links  # world -> root body (the palm); no finger joints
    fingers: Links  # (F, L) root -> each tip site's body, the hand's finger order
    site_pos: np.ndarray  # (F, 3) tip site in its body's frame, m
    onehot: np.ndarray  # (F, L, J) step -> column of the finger Jacobian


def _quat_mat(quat) -> np.ndarray:
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, np.asarray(quat, np.float64))
    return mat.reshape(3, 3)


def _path(m: mujoco.MjModel, body: int) -> list[int]:
    """Bodies from the world's child down to `body`, root first."""
    path = []
    while body > 0:
        path.append(body)
        body = int(m.body_parentid[body])
    return path[::-1]


def _steps(m: mujoco.MjModel, bodies: list[int], col_of_qpos: dict[int, int], length: int):
    """Links of the chain through `bodies` (root first), padded to `length` steps."""
    rows = []
    for b in bodies:
        if m.body_mocapid[b] >= 0:
            raise SceneError(f"finger kinematics: body {m.body(b).name!r} on a finger chain is "
                             "a mocap body")
        offset = (_quat_mat(m.body_quat[b]), m.body_pos[b])
        joints = range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b])
        for i, j in enumerate(joints):
            rot, pos = offset if i == 0 else (np.eye(3), np.zeros(3))
            kind = int(m.jnt_type[j])
            if kind not in (_HINGE, _SLIDE):
                raise SceneError(
                    f"finger kinematics: joint {m.joint(j).name!r} is a "
                    f"{mujoco.mjtJoint(kind).name[6:].lower()} joint; only hinge and slide "
                    "joints are supported on the chains from the world to the tip sites")
            adr = int(m.jnt_qposadr[j])
            rows.append((rot, pos, m.jnt_axis[j], m.jnt_pos[j], float(kind == _HINGE),
                         float(kind == _SLIDE), m.qpos0[adr], adr, col_of_qpos.get(adr, -1)))
        if m.body_jntnum[b] == 0:
            rows.append((*offset, np.zeros(3), np.zeros(3), 0.0, 0.0, 0.0, 0, -1))
    pad = (np.eye(3), np.zeros(3), np.zeros(3), np.zeros(3), 0.0, 0.0, 0.0, 0, -1)
    rows += [pad] * (length - len(rows))
    cols = [np.array(c) for c in zip(*rows)]
    return Links(*(c.astype(np.int32) if c.dtype.kind == "i" else c.astype(np.float64)
                   for c in cols))


def _n_steps(m: mujoco.MjModel, bodies: list[int]) -> int:
    return sum(max(int(m.body_jntnum[b]), 1) for b in bodies)


def read_chains(m: mujoco.MjModel, tip_site, finger_qpos, slices) -> Chains:
    """Read the F tip sites' chains from `m`.

    Args:
      tip_site: (F,) site ids, the hand's finger order.
      finger_qpos: (J,) qpos addresses of the finger joints (hand.joint_names order).
      slices: (F,) slices of q holding each finger's joints (hand.slices).
    Raises ValueError if a chain holds a joint other than a hinge or slide, or a mocap body, or
    if finger k's chain below the common root does not hold exactly finger k's joints (then the
    per-finger blocks of the Jacobian would miss terms).
    """
    col_of_qpos = {int(a): i for i, a in enumerate(finger_qpos)}
    paths = [_path(m, int(m.site_bodyid[s])) for s in tip_site]
    n_common = 0
    while all(len(p) > n_common + 1 and p[n_common] == paths[0][n_common] for p in paths):
        n_common += 1
    base, tails = paths[0][:n_common] or [0], [p[n_common:] for p in paths]  # 0: the world
    base_steps = _steps(m, base, col_of_qpos, _n_steps(m, base))
    if np.any(base_steps.finger_col >= 0):
        raise SceneError("finger kinematics: a finger joint lies above the fingers' common "
                         "root body")
    length = max(_n_steps(m, t) for t in tails)
    per = [_steps(m, t, col_of_qpos, length) for t in tails]
    n_q = len(finger_qpos)
    for k, (sl, s) in enumerate(zip(slices, per)):
        want = set(range(n_q)[sl])
        got = set(s.finger_col[s.finger_col >= 0].tolist())
        if got != want:
            raise SceneError(f"finger kinematics: the chain of tip site {int(tip_site[k])} "
                             f"holds finger joints {sorted(got)}, expected finger {k}'s "
                             f"{sorted(want)}")
    fingers = Links(*(np.stack(c) for c in zip(*per)))
    onehot = (fingers.finger_col[..., None] == np.arange(n_q)).astype(np.float64)
    return Chains(base_steps, fingers, m.site_pos[np.asarray(tip_site)].copy(), onehot)


@functools.lru_cache(maxsize=8)
def scene_chains(scene: Scene) -> Chains:
    """read_chains of the scene's tip sites (cached per scene)."""
    return read_chains(scene.mj_model, scene.tip_site, scene.finger_qpos, scene.hand.slices)


# The 3 x 3 products are written out as sums of elementwise products, not dots: on a GPU, XLA
# runs a float32 dot in TF32 by default (a 10-bit mantissa: 0.1 mm at a 0.1 m finger, ten times
# the IK's tolerance), and each tiny dot is a kernel of its own where elementwise code fuses.


def matvec3(a, v):
    """a (..., n, 3) @ v (..., 3) -> (..., n), as elementwise multiply-adds."""
    return a[..., 0] * v[..., None, 0] + a[..., 1] * v[..., None, 1] + a[..., 2] * v[..., None, 2]


def _mm(a, b):
    """a (..., 3, 3) @ b (..., 3, 3) -> (..., 3, 3)."""
    return (a[..., :, 0, None] * b[..., None, 0, :] + a[..., :, 1, None] * b[..., None, 1, :]
            + a[..., :, 2, None] * b[..., None, 2, :])


def _walk(steps: Links, values, rot, pos, dtype):
    """Pose after every step of `steps`, starting from (rot (..., 3, 3), pos (..., 3)).

    values (..., L) are the joints' qpos. Returns the final (rot, pos) and each joint's world
    anchor and axis (..., L, 3).
    """
    def c(x):
        return jnp.asarray(x, dtype)

    axis, anchor = c(steps.axis), c(steps.anchor)
    delta = values - c(steps.qpos0)
    angle, shift = delta * c(steps.hinge), delta * c(steps.slide)
    kx = np.cross(np.eye(3), steps.axis[..., None, :])  # kx @ v = axis x v
    s, co = jnp.sin(angle)[..., None, None], jnp.cos(angle)[..., None, None]
    r_joint = jnp.eye(3, dtype=dtype) + s * c(kx) + (1 - co) * c(kx @ kx)  # Rodrigues (..., L, 3, 3)
    t_joint = anchor - matvec3(r_joint, anchor) + axis * shift[..., None]
    anchors, axes = [], []
    for i in range(values.shape[-1]):
        pos = pos + matvec3(rot, c(steps.pos[..., i, :]))
        rot = _mm(rot, c(steps.rot[..., i, :, :]))
        anchors.append(pos + matvec3(rot, anchor[..., i, :]))
        axes.append(matvec3(rot, axis[..., i, :]))
        pos = pos + matvec3(rot, t_joint[..., i, :])
        rot = _mm(rot, r_joint[..., i, :, :])
    return rot, pos, jnp.stack(anchors, -2), jnp.stack(axes, -2)


def base_pose(scene: Scene, qpos_base: jax.Array):
    """World pose of the fingers' common root body (the palm): rot (3, 3), pos (3,), m."""
    ch = scene_chains(scene)
    dtype = qpos_base.dtype
    return _walk(ch.base, qpos_base[ch.base.qpos_adr], jnp.eye(3, dtype=dtype),
                 jnp.zeros(3, dtype), dtype)[:2]


def step_values(scene: Scene, qpos_base: jax.Array, q: jax.Array) -> jax.Array:
    """(F, L) qpos of each step of the finger chains: q (J,) on finger joints, else qpos_base."""
    f = scene_chains(scene).fingers
    return jnp.where(f.finger_col >= 0, q[np.maximum(f.finger_col, 0)], qpos_base[f.qpos_adr])


def chain_tips(scene: Scene, root, values: jax.Array):
    """Tip sites and the Jacobian columns of every step, from the root's pose.

    Args:
      root: (rot (3, 3), pos (3,)) from base_pose.
      values: (F, L) the steps' qpos (step_values).
    Returns:
      tip: (F, 3) tip site positions, m.
      cols: (F, L, 3) d tip / d values, m/rad (m/m for a slide); zero on steps without a joint.
    """
    ch = scene_chains(scene)
    dtype = values.dtype
    f, n = ch.fingers, ch.site_pos.shape[0]
    rot, pos, anchors, axes = _walk(f, values, jnp.broadcast_to(root[0], (n, 3, 3)),
                                    jnp.broadcast_to(root[1], (n, 3)), dtype)
    tip = pos + matvec3(rot, jnp.asarray(ch.site_pos, dtype))  # (F, 3)
    cols = (jnp.cross(axes, tip[:, None] - anchors) * jnp.asarray(f.hinge, dtype)[..., None]
            + axes * jnp.asarray(f.slide, dtype)[..., None])  # (F, L, 3)
    return tip, cols


def tip_kinematics(scene: Scene, qpos_base: jax.Array, q: jax.Array):
    """Tip site world positions and their Jacobians w.r.t. the finger joints.

    Args:
      qpos_base: (nq,) qpos for every joint that is not a finger joint (the wrist), m / rad.
      q: (J,) finger joint angles (scene.hand.joint_names order), rad.
    Returns:
      p: (F, 3) tip site positions (scene.hand.fingers order), m.
      J: (F, 3, J) dp/dq, m/rad; finger k's block is J[k][:, scene.hand.slices[k]] and every
        other column of J[k] is exactly zero.
    """
    dtype = jnp.result_type(q, qpos_base)
    q, qpos_base = q.astype(dtype), qpos_base.astype(dtype)
    tip, cols = chain_tips(scene, base_pose(scene, qpos_base), step_values(scene, qpos_base, q))
    onehot = jnp.asarray(scene_chains(scene).onehot, dtype)  # (F, L, J) step -> finger column
    return tip, jnp.sum(cols[:, :, :, None] * onehot[:, :, None, :], axis=1)
