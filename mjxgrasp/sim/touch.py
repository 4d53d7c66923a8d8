"""Hand-object and hand-hand contacts of poses, read by MuJoCo C's collision (no stepping): the
pre-check before simulating and the per-grasp contact metrics, the same for every engine.

As the field's evaluator reads them (DexGraspBench's MjHO.get_contact_info): the object's
geoms get margin = gap = `margin` (contacts are found up to that distance, none acts), a
contact's distance is negative inside. Normals point into the object (hand -> object).
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import mujoco
import numpy as np

from mjxgrasp import xla
from mjxgrasp.metrics.quality import ferrari_canny

LINK_CONTACT = 0.002  # m: a hand body within this of the object counts as touching it
Q1_RANGE = 0.005  # m: contacts within this enter Q1 (the field's analytic metrics)
Q1_FRICTION_SCALE = 0.5  # Q1 with half the simulated friction, as the field computes it


@dataclasses.dataclass(frozen=True)
class Touch:
    """Per pose (W,): ho_penetration, hh_penetration m (>= 0: the deepest hand-object and
    hand-hand overlap), ho_distance m (the nearest hand-object distance within the margin, the
    margin when none), links (hand bodies within LINK_CONTACT of the object). Per hand body
    (W, H, 3) pos and normal (mean of its contacts within Q1_RANGE), mask (W, H)."""

    ho_penetration: np.ndarray
    hh_penetration: np.ndarray
    ho_distance: np.ndarray
    links: np.ndarray
    pos: np.ndarray
    normal: np.ndarray
    mask: np.ndarray


def _margin_model(scene, margin: float) -> mujoco.MjModel:
    m = scene.mj_model.__copy__()
    m.geom_margin[scene.object_geoms] = margin
    m.geom_gap[scene.object_geoms] = margin
    return m


def read(scene, qpos: np.ndarray, margin: float = 0.01) -> Touch:
    """The contacts of poses qpos (W, nq) of PoseScene `scene`, within `margin` m."""
    m = _margin_model(scene, margin)
    d = mujoco.MjData(m)
    W, H = len(qpos), len(scene.hand_bodies)
    slot = {int(b): i for i, b in enumerate(scene.hand_bodies)}
    hand = np.isin(m.geom_bodyid, scene.hand_bodies)
    obj = m.geom_bodyid == scene.obj_body
    out = dict(ho_penetration=np.zeros(W), hh_penetration=np.zeros(W),
               ho_distance=np.full(W, margin), links=np.zeros(W, int),
               pos=np.zeros((W, H, 3)), normal=np.zeros((W, H, 3)), mask=np.zeros((W, H), bool))
    for w in range(W):
        d.qpos[:] = qpos[w]
        mujoco.mj_fwdPosition(m, d)
        _one(m, d, w, slot, hand, obj, out)
    n = np.linalg.norm(out["normal"], axis=-1, keepdims=True)
    out["normal"] = np.where(n > 0, out["normal"] / np.maximum(n, 1e-12), 0.0)
    return Touch(**out)


def _one(m, d, w, slot, hand, obj, out) -> None:
    """Fold the contacts of world w (d after collision) into out."""
    sums = {}
    touching = set()
    for c in d.contact[:d.ncon]:
        g1, g2 = int(c.geom1), int(c.geom2)
        dist = float(c.dist)
        if hand[g1] and hand[g2]:
            out["hh_penetration"][w] = max(out["hh_penetration"][w], -dist)
            continue
        if not ((hand[g1] and obj[g2]) or (obj[g1] and hand[g2])):
            continue
        out["ho_penetration"][w] = max(out["ho_penetration"][w], -dist)
        out["ho_distance"][w] = min(out["ho_distance"][w], dist)
        b = slot[int(m.geom_bodyid[g1 if hand[g1] else g2])]
        if dist < LINK_CONTACT:
            touching.add(b)
        if dist < Q1_RANGE:
            n = np.array(c.frame[:3]) * (1.0 if obj[g2] else -1.0)
            p, k, s = sums.get(b, (np.zeros(3), 0, np.zeros(3)))
            sums[b] = (p + c.pos, k + 1, s + n)
    out["links"][w] = len(touching)
    for b, (p, k, s) in sums.items():
        out["pos"][w, b], out["normal"][w, b], out["mask"][w, b] = p / k, s / k, True


Q1_CHUNK = 64  # poses per Q1 call (the last padded): one compile per hand


def _contacts_q1(pos, normal, mask, friction, center, radius):
    return ferrari_canny(pos, normal, mask, friction=friction, center=center, radius=radius)


@functools.lru_cache(maxsize=None)
def _q1_program():
    return xla.jit(_contacts_q1, stage=False)


def q1(scene, t: Touch, qpos: np.ndarray, friction: float) -> np.ndarray:
    """(W,) Q1 (mjxgrasp.ferrari_canny) of the per-body contacts of t at poses qpos (W, nq):
    torques about the object's centre of mass over its bounding radius, friction x
    Q1_FRICTION_SCALE; 0 for fewer than two touching bodies."""
    m = scene.mj_model
    d = mujoco.MjData(m)
    centers = np.zeros((len(qpos), 3))
    for w in range(len(qpos)):
        d.qpos[:] = qpos[w]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        centers[w] = d.xipos[scene.obj_body]
    W = len(qpos)
    pad = -W % Q1_CHUNK
    args = [np.concatenate([a, np.repeat(a[:1], pad, 0)]) for a in (t.pos, t.normal, t.mask,
                                                                    centers)]
    q = np.concatenate([np.asarray(jax.device_get(_q1_program()(
        *(a[i:i + Q1_CHUNK] for a in args[:3]), np.float32(friction * Q1_FRICTION_SCALE),
        args[3][i:i + Q1_CHUNK], np.float32(scene.radius))), np.float64)
        for i in range(0, W + pad, Q1_CHUNK)])[:W]
    return np.where(t.mask.sum(axis=1) >= 2, q, 0.0)
