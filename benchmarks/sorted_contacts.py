"""The sort-based gather of a world's hand-object contacts from MJX-Warp's shared contact buffer:
what the rollout's row-based gather (mjxgrasp.sim.warp_backend.world_contacts_rows) replaced.
Kept for the comparison in benchmarks/warp_profile.py and tests/test_warp.py."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from mujoco import mjx

from mjxgrasp import mjx_compat
from mjxgrasp.model.scene import Scene
from mjxgrasp.sim.warp_backend import Capacity, WorldContacts, hand_object


def world_contacts(scene: Scene, d: mjx.Data, world: jax.Array, cap: Capacity) -> WorldContacts:
    """The active (penetrating) hand-object contacts of world `world` (int32 scalar, batched
    under vmap) in MJX-Warp Data `d` after a step, in buffer order.

    The sort by world runs on the unbatched contact buffer, so under vmap it is computed once
    for all worlds and each world then gathers its own K slots through its world index:
    O(contact_slots log contact_slots + B K) a step.
    """
    i = mjx_compat.warp_contacts(d)
    n = cap.contact_slots
    hand = hand_object(scene, i.geom[:, 0], i.geom[:, 1])
    live = jnp.arange(n) < jnp.minimum(i.nacon[0], n)
    key = jnp.where(live & hand & (i.dist < 0), i.worldid, cap.nworld)
    order = jnp.argsort(key, stable=True).astype(jnp.int32)
    ranks = jnp.arange(cap.nworld, dtype=key.dtype)
    start = jnp.searchsorted(key[order], ranks, side="left").astype(jnp.int32)
    stop = jnp.searchsorted(key[order], ranks, side="right").astype(jnp.int32)
    s, count = start[world], stop[world] - start[world]
    k = jnp.arange(cap.hand_slots, dtype=jnp.int32)
    slots = jnp.where(k < count, order[jnp.minimum(s + k, n - 1)], -1)
    return WorldContacts(slots=slots, truncated=count > cap.hand_slots)
