"""Hand-object contacts as one record (HandContacts) for every engine, and the rules that make a
contact one: which geom pairs are the hand's and the object's, which are active, which way the
normal points.

Readers: hand_contacts here (MJX-JAX and MJX-Warp Data), sim/c_world.py (MuJoCo C's contact
sensors of each finger and the palm, whose normal MuJoCo already orients from the hand to the
object), replay/crosscheck.c_contacts (MuJoCo C's contacts at a configuration) and sim/touch.py
(a pose's contacts per hand body); sim/warp_backend.py gathers MJX-Warp's slots with
pair_finger and active."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from mjxgrasp import mjx_compat

from mjxgrasp.model.scene import Scene


class HandContacts(NamedTuple):
    """Padded hand-object contacts of one world; N is the model's contact capacity (or the
    reader's slots). Over a trajectory every field has a leading (T,) axis."""

    pos: jax.Array  # (N, 3) contact points (midpoint between the surfaces), world, m
    normal: jax.Array  # (N, 3) unit normals pointing into the object
    mask: jax.Array  # (N,) bool, an active (penetrating) hand-object contact
    finger: jax.Array  # (N,) int32, 0..F-1 finger, F palm (hand.palm_index), -1 not the hand's
    force: jax.Array  # (N,) normal force, N (0 where masked; NaN where the reader has none)


def is_object(g, obj, xp=jnp):
    """(N,) bool: geom g (N,) is the object's. obj: the object's geom id, or an (ngeom,) bool
    mask of its geoms (an object of several convex pieces, model/floating.PoseScene)."""
    return g == obj if np.ndim(obj) == 0 else xp.asarray(obj)[g]


def pair_finger(geom_finger, obj, g1, g2, xp=jnp):
    """(N,) the label (scene.geom_finger: 0..F-1 a finger, F the palm; or any label >= 0 of a
    hand geom, -1 elsewhere) of the hand geom of each geom pair (g1, g2) (N,) with the object
    (obj: is_object's); -1 where the pair is not a hand geom and the object. xp: the array
    module (numpy for MuJoCo C)."""
    o1, o2 = is_object(g1, obj, xp), is_object(g2, obj, xp)
    hand_geom = xp.where(o1, g2, g1)
    return xp.where(o1 | o2, xp.asarray(geom_finger)[xp.maximum(hand_geom, 0)], -1)


def active(finger, dist):
    """(N,) bool: a hand-object contact (pair_finger >= 0) that penetrates (dist < 0)."""
    return (finger >= 0) & (dist < 0)


def into_object(frame_normal, g2, obj, xp=jnp):
    """(N, 3) contact normals pointing into the object: MuJoCo's frame[0] (frame_normal (N, 3))
    points from geom1 to geom2, into the object when the object (obj: is_object's) is geom2
    (g2 (N,))."""
    return xp.where(is_object(g2, obj, xp)[:, None], frame_normal, -frame_normal)


def _normal_force(efc_force: jax.Array, adr, dim, pyramidal: bool) -> jax.Array:
    """(N,) normal force of contacts whose constraint rows start at adr (N,) (-1: none), of
    contact dimension dim (N,). An elliptic cone's first row is the normal force; a pyramidal
    cone's 2 (dim - 1) rows are edge forces whose sum is the normal force (mju_decodePyramid)."""
    last = efc_force.shape[0] - 1  # an address past njmax (a Warp overflow) must not wrap
    if not pyramidal:
        return jnp.where(adr >= 0, efc_force[jnp.clip(adr, 0, last)], 0.0)
    k = jnp.arange(10)  # condim 6: 10 edges
    rows = jnp.maximum(2 * (jnp.asarray(dim) - 1), 1)  # condim 1 (frictionless): one row
    f = efc_force[jnp.clip(jnp.asarray(adr)[:, None] + k, 0, last)]
    return jnp.where(adr >= 0, jnp.sum(jnp.where(k < rows[:, None], f, 0.0), axis=1), 0.0)


def hand_contacts(scene: Scene, d: mjx.Data, slots: jax.Array | None = None,
                  pyramidal: bool = False) -> HandContacts:
    """Every active contact between a hand geom and the object, from `d` after a step.

    MJX-JAX Data (slots None): its N contact slots are this world's. MJX-Warp Data keeps the
    contacts of all worlds in one buffer: `slots` (K,) int32 are this world's entries in it, -1
    for an empty one (warp_backend.world_contacts_rows); N is then K. pyramidal: the model's cone is
    pyramidal (m.opt.cone; physics profile "point"), which changes how the normal force is read.
    """
    if slots is None:
        c = mjx_compat.jax_contact(d)
        geom, dist, frame, pos = c.geom, c.dist, c.frame, c.pos
        adr, dim = np.asarray(c.efc_address), np.asarray(c.dim)
        live = True
    else:
        i = mjx_compat.warp_contacts(d)
        j = jnp.maximum(slots, 0)
        geom, dist = i.geom[j], i.dist[j]
        frame, pos = i.frame[j], i.pos[j]
        adr = i.efc_address[j, 0]  # the first row: efc rows are per world
        dim = i.dim[j]
        live = slots >= 0
    efc_force = (mjx_compat.jax_efc_force(d) if slots is None
                 else mjx_compat.warp_rows(d).force)
    g1, g2 = geom[:, 0], geom[:, 1]
    finger = pair_finger(scene.geom_finger, scene.object_geom, g1, g2)
    mask = live & active(finger, dist)
    normal = into_object(frame[:, 0, :], g2, scene.object_geom)
    force = jnp.where(mask, _normal_force(efc_force, adr, dim, pyramidal), 0.0)
    return HandContacts(pos=pos, normal=normal, mask=mask, finger=finger.astype(jnp.int32),
                        force=force)


def finger_touching(contacts: HandContacts, n_fingers: int) -> jax.Array:
    """(F,) bool: each finger (the hand's order) has at least one active contact with the
    object."""
    hit = contacts.mask[:, None] & (contacts.finger[:, None] == jnp.arange(n_fingers)[None, :])
    return jnp.any(hit, axis=0)
