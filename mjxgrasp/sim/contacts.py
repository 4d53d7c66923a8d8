"""Hand-object contacts read from MJX data, as padded arrays."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from mjxgrasp import mjx_compat

from mjxgrasp.model.scene import Scene


class HandContacts(NamedTuple):
    """Padded hand-object contacts of one world; N is the model's contact capacity."""

    pos: jax.Array  # (N, 3) contact points (midpoint between the surfaces), world, m
    normal: jax.Array  # (N, 3) unit normals pointing into the object
    mask: jax.Array  # (N,) bool, an active (penetrating) hand-object contact
    finger: jax.Array  # (N,) int32, 0..F-1 finger, F palm (hand.palm_index), -1 not the hand's
    force: jax.Array  # (N,) normal force, N (0 where masked)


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
    geom_finger = jnp.asarray(scene.geom_finger)
    g1, g2 = geom[:, 0], geom[:, 1]
    obj = scene.object_geom
    hand_geom = jnp.where(g1 == obj, g2, g1)
    is_pair = (g1 == obj) | (g2 == obj)
    finger = jnp.where(is_pair, geom_finger[jnp.maximum(hand_geom, 0)], -1)
    mask = live & is_pair & (finger >= 0) & (dist < 0)
    # MuJoCo's frame[0] points from geom1 to geom2: into the object when the object is geom2.
    n = frame[:, 0, :]
    normal = jnp.where((g2 == obj)[:, None], n, -n)
    force = jnp.where(mask, _normal_force(efc_force, adr, dim, pyramidal), 0.0)
    return HandContacts(pos=pos, normal=normal, mask=mask, finger=finger.astype(jnp.int32),
                        force=force)


def finger_touching(contacts: HandContacts, n_fingers: int) -> jax.Array:
    """(F,) bool: each finger (the hand's order) has at least one active contact with the
    object."""
    hit = contacts.mask[:, None] & (contacts.finger[:, None] == jnp.arange(n_fingers)[None, :])
    return jnp.any(hit, axis=0)
