"""Hand-object and hand-hand contacts of poses, read by MuJoCo C's collision (no stepping): the
pre-check before simulating and the per-grasp contact metrics, the same for every engine.

As the field's evaluator reads them (DexGraspBench's MjHO.get_contact_info): the object's
geoms get margin = gap = `margin` (contacts are found up to that distance, none acts), a
contact's distance is negative inside. Which pairs are the hand's and the object's and which
way a normal points (into the object) are sim/contacts.py's rules, per hand body here.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import mujoco
import numpy as np

from mjxgrasp import xla
from mjxgrasp.batching import Q1_CHUNK, chunks
from mjxgrasp.metrics.quality import ferrari_canny
from mjxgrasp.sim.contacts import into_object, pair_finger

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
    slot = np.full(m.nbody, -1)
    slot[scene.hand_bodies] = np.arange(H)
    body = slot[m.geom_bodyid]  # (ngeom,) the hand body slot of each geom, -1 not the hand's
    obj = m.geom_bodyid == scene.obj_body
    out = dict(ho_penetration=np.zeros(W), hh_penetration=np.zeros(W),
               ho_distance=np.full(W, margin), links=np.zeros(W, int),
               pos=np.zeros((W, H, 3)), normal=np.zeros((W, H, 3)), mask=np.zeros((W, H), bool))
    for w in range(W):
        d.qpos[:] = qpos[w]
        mujoco.mj_fwdPosition(m, d)
        _fold(d.contact, w, body, obj, out)
    n = np.linalg.norm(out["normal"], axis=-1, keepdims=True)
    out["normal"] = np.where(n > 0, out["normal"] / np.maximum(n, 1e-12), 0.0)
    return Touch(**out)


def _fold(con, w, body, obj, out) -> None:
    """Fold the contacts con (MjData.contact after collision) of world w into out."""
    g = np.reshape(con.geom, (-1, 2))
    dist = np.asarray(con.dist)
    out["hh_penetration"][w] = np.max(-dist[(body[g[:, 0]] >= 0) & (body[g[:, 1]] >= 0)],
                                      initial=0.0)
    b = pair_finger(body, obj, g[:, 0], g[:, 1], np)
    ho = b >= 0
    out["ho_penetration"][w] = np.max(-dist[ho], initial=0.0)
    out["ho_distance"][w] = np.min(dist[ho], initial=out["ho_distance"][w])
    out["links"][w] = len(np.unique(b[ho & (dist < LINK_CONTACT)]))
    q = ho & (dist < Q1_RANGE)
    normal = into_object(np.reshape(con.frame, (-1, 9))[:, :3], g[:, 1], obj, np)
    k = np.bincount(b[q], minlength=len(out["mask"][w]))
    for field, v in (("pos", np.reshape(con.pos, (-1, 3))), ("normal", normal)):
        np.add.at(out[field][w], b[q], v[q])
        out[field][w] /= np.maximum(k, 1)[:, None]
    out["mask"][w] = k > 0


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
    q = np.zeros(len(qpos))
    for idx, real in chunks(len(qpos), Q1_CHUNK):
        q[idx[:real]] = np.asarray(jax.device_get(_q1_program()(
            t.pos[idx], t.normal[idx], t.mask[idx], np.float32(friction * Q1_FRICTION_SCALE),
            centers[idx], np.float32(scene.radius))), np.float64)[:real]
    return np.where(t.mask.sum(axis=1) >= 2, q, 0.0)
