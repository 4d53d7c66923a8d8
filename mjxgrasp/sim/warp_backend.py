"""What GraspConfig(impl="warp") needs beyond impl="jax": MJX's MuJoCo Warp backend.

The IK and the grasp plan keep running on the MJX-JAX model in evaluate.py's planning stage
(they differentiate through forward kinematics); every physics step (the rollout and the force
test) runs on an MJX-Warp model and Data built from the same MjModel, with the same friction
and per-world object fields (scene.batch_models works on either).

Two things differ from MJX-JAX inside the vmapped per-world function:
  * Contacts are not per world. MJX-Warp writes the contacts of all B worlds into one buffer of
    Capacity.contact_slots slots (mjx_compat.warp_contacts: unbatched under vmap, `nacon` of
    them in use, each tagged with its world). `world_contacts_rows` finds a world's own through
    its constraint rows, which are per world (njmax of them).
  * Buffers can overflow: more contacts than the buffer's slots, rows than njmax (MJX-Warp then
    drops contacts or rows and sets the world's overflow bits), or more hand-object
    contacts in a world than the K slots gathered (`buffer_overflow`, WorldContacts.truncated);
    the rollout reports such a world in GraspResult.overflow and as diverged.
Data fields without a per-world batch dimension (contacts) must never get one: merge Data with
Data.where, never with a tree_map over every leaf.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
from mujoco import mjx

from mjxgrasp import mjx_compat
from mjxgrasp.errors import BackendError, SceneError
from mjxgrasp.model.scene import Scene
from mjxgrasp.sim.contacts import active, pair_finger
from mjxgrasp.sim.state import STATE_FIELDS

# MuJoCo Warp's OverflowType bits that mean dropped contacts or constraint rows (nefc > njmax,
# njmax_nnz, broadphase and narrowphase or CCD beyond the contact slots). The solver's iteration
# limits (ITERATIONS, LS_ITERATIONS) also set bits; they are not overflows of a buffer.
OVERFLOW_BITS = (1 << 0) | (1 << 1) | (1 << 2) | (1 << 3) | (1 << 4)
CONTACTS_PER_PAIR = 8  # pair_capacity's slots per colliding geom pair (MJX-JAX makes 4)
MAX_CONTACTS = 512  # and at most this many per world (a grasp touches far fewer)


def warp_available() -> bool:
    """True when MJX can run impl="warp" here (warp-lang importable by MJX)."""
    try:
        from mujoco.mjx import warp as mjxw  # noqa: PLC0415
    except Exception:  # noqa: BLE001
        return False
    return bool(getattr(mjxw, "WARP_INSTALLED", False))


def require_warp(name: str = "impl") -> None:
    """ValueError naming `name` unless impl="warp" can run here."""
    if not warp_available():
        raise BackendError(f"{name}='warp' needs warp-lang (pip install -e '.[warp]'; "
                         "an NVIDIA GPU, or the CPU for small batches); use impl='jax'")


def require_warp_model(m: mujoco.MjModel, label: str) -> None:
    """require_warp, then SceneError for what `label` (MJX-Warp, MuJoCo Warp) does not run."""
    require_warp("impl")
    if m.opt.enableflags & int(mujoco.mjtEnableBit.mjENBL_SLEEP):
        raise SceneError(f"{label} engine: sleeping (mjENBL_SLEEP) is not supported here; "
                         "turn it off in the MJCF")


@functools.lru_cache(maxsize=8)
def warp_model(scene: Scene, physics: str = "paper") -> mjx.Model:
    """The scene's MJX-Warp model (float32) under physics profile `physics` on this process's
    first local device."""
    from mjxgrasp.model.physics import physics_mj_model  # noqa: PLC0415

    require_warp()
    with jax.ensure_compile_time_eval():
        m = mjx.put_model(physics_mj_model(scene, physics), impl="warp",
                          device=jax.local_devices()[0])
    # No printf from the kernels (once per world and step on a GPU): overflows are read from
    # the Data and reported per rollout; the solver's iteration limits are not errors.
    return mjx_compat.silence_overflow_warnings(m)


@functools.lru_cache(maxsize=8)
def _contact_pairs(scene: Scene) -> tuple[int, int]:
    """(all contact slots, hand-object slots) that MJX-JAX allocates for the scene: each geom
    pair its collision function's most contacts (a pair MJX-JAX has no function for, such as
    a cylinder and a box, MJX's largest count)."""
    obj = scene.object_geom
    n_all = n_hand = 0
    for g1, g2, ncon in mjx_compat.pair_contacts(scene.mj_model):
        n_all += ncon
        other = g2 if g1 == obj else g1
        if obj in (g1, g2) and scene.geom_finger[other] >= 0:
            n_hand += ncon
    return n_all, n_hand


@functools.lru_cache(maxsize=8)
def _default_njmax(scene: Scene) -> int:
    with jax.ensure_compile_time_eval():
        return int(mjx_compat.jax_efc_force(mjx.make_data(scene.mjx_model)).shape[0])


class Capacity(NamedTuple):
    """Static MJX-Warp buffer sizes of `nworld` worlds (one compiled batch; 1: one world's)."""

    nworld: int  # worlds per warp call (per device)
    contact_slots: int  # contact buffer slots shared by all worlds
    njmax: int  # constraint rows per world
    hand_slots: int = 0  # K: hand-object contacts gathered per world per step (the rollout's)

    def of_worlds(self, n: int) -> "Capacity":
        """The same buffers per world for n worlds."""
        return self._replace(nworld=int(n), contact_slots=self.contact_slots // self.nworld * n)


def rows_needed(m: mujoco.MjModel, contacts: int) -> int:
    """Constraint rows per world that `contacts` contacts of m, its equalities, joint and
    tendon limits and friction losses can need."""
    elliptic = int(m.opt.cone) == int(mujoco.mjtCone.mjCONE_ELLIPTIC)
    dim = int(m.geom_condim.max()) if m.ngeom else 3
    per = dim if elliptic else max(2 * (dim - 1), 1)
    limits = int(m.jnt_limited.sum()) + int(m.tendon_limited.sum())
    friction = int((m.dof_frictionloss > 0).sum()) + int((m.tendon_frictionloss > 0).sum())
    return contacts * per + 6 * int(m.neq) + limits + friction


def pair_capacity(m: mujoco.MjModel, contacts: int = 0, njmax: int = 0) -> Capacity:
    """One world's buffers (nworld 1) of `m` for evaluate_poses's MJX-Warp reference: `contacts`
    slots and `njmax` rows; 0: generous ones, CONTACTS_PER_PAIR slots for each geom pair that
    can collide (at most MAX_CONTACTS) and every row they can need (rows_needed)."""
    full = min(CONTACTS_PER_PAIR * max(len(mjx_compat.pair_contacts(m)), 1), MAX_CONTACTS)
    return Capacity(nworld=1, contact_slots=int(contacts or full),
                    njmax=int(njmax or rows_needed(m, full)))


def capacity(scene: Scene, nworld: int, contacts_per_world: int = 0, njmax: int = 0) -> Capacity:
    """evaluate_grasp's buffer sizes for `nworld` worlds; 0 picks MJX-JAX's per-world sizes
    (every contact the model can generate, one slot each, and the constraint rows they
    need)."""
    n_all, n_hand = _contact_pairs(scene)
    per = contacts_per_world or n_all
    # a world with more hand-object contacts than it has slots on average is truncated and
    # reported (WorldContacts.truncated), never silently cut
    return Capacity(nworld=int(nworld), contact_slots=int(per) * int(nworld),
                    njmax=int(njmax or _default_njmax(scene)), hand_slots=min(n_hand, int(per)))


def template_data(mj_model: mujoco.MjModel, njmax: int) -> mjx.Data:
    """MJX-Warp Data of `mj_model` with one contact slot and `njmax` rows (grow_contacts makes
    the slots), on this process's first local device."""
    # One contact slot: the buffer-sized fields are broadcast from it inside the trace
    # (`empty_data`), so no buffer of B-dependent size is ever a constant of the program.
    require_warp()
    with jax.ensure_compile_time_eval():
        return mjx_compat.warp_make_data(mj_model, njmax, jax.local_devices()[0])


@functools.lru_cache(maxsize=16)
def _template(scene: Scene, njmax: int) -> mjx.Data:
    return template_data(scene.mj_model, njmax)


def empty_data(scene: Scene, contact_slots: int, njmax: int) -> mjx.Data:
    """Fresh MJX-Warp Data (the model's qpos0) with `contact_slots` contact slots for all
    worlds and `njmax` constraint rows per world; per-world fields have no batch dimension."""
    return mjx_compat.grow_contacts(_template(scene, njmax), contact_slots)


def freeze_state(d_new: mjx.Data, d: mjx.Data, frozen: jax.Array) -> mjx.Data:
    """`d_new` with the state fields (STATE_FIELDS) of `d` where `frozen` (() bool, per world).

    Everything else MuJoCo recomputes from these at the next step, so a frozen world steps
    from its last finite state again; selecting these few fields instead of the whole Data
    (Data.where) moves a few hundred bytes a world per step instead of ~75 kB."""
    return d_new.replace(**{f: jnp.where(frozen, getattr(d, f), getattr(d_new, f))
                            for f in STATE_FIELDS})


def hand_object(scene: Scene, g1: jax.Array, g2: jax.Array) -> jax.Array:
    """bool, same shape: the geom pair (g1, g2) is a hand geom and the object (contacts.py's
    pair rule)."""
    return pair_finger(scene.geom_finger, scene.object_geom, g1, g2) >= 0


class WorldContacts(NamedTuple):
    """One world's hand-object contacts in the shared buffer."""

    slots: jax.Array  # (K,) int32 buffer index of each gathered contact, -1 for an empty slot
    truncated: jax.Array  # () bool: the world had more than K active hand-object contacts


# the constraint types of contact rows
_CONTACT_ROW_TYPES = tuple(int(c) for c in (mujoco.mjtConstraint.mjCNSTR_CONTACT_FRICTIONLESS,
                                            mujoco.mjtConstraint.mjCNSTR_CONTACT_PYRAMIDAL,
                                            mujoco.mjtConstraint.mjCNSTR_CONTACT_ELLIPTIC))


def world_contacts_rows(scene: Scene, d: mjx.Data, cap: Capacity) -> WorldContacts:
    """The active (penetrating) hand-object contacts of this world in MJX-Warp Data `d` after
    a step, read through its own constraint rows (no sort of the shared buffer).

    MuJoCo Warp gives every active contact (dist < margin - gap, here dist < 0) a contiguous
    block of its world's efc rows and records the buffer index in the rows' id; the block's first
    row is the contact's efc_address[0]. So a world finds its contacts among its njmax rows,
    O(B njmax) for all worlds and no global sort; every contact that has rows is found (one
    whose rows did not fit is an overflow, reported by buffer_overflow). Called per world
    under vmap; the slots are in row order, not buffer order.
    """
    i = mjx_compat.warp_contacts(d)
    cid, first = _contact_rows(d, cap)
    finger = pair_finger(scene.geom_finger, scene.object_geom, i.geom[cid, 0], i.geom[cid, 1])
    keep = first & active(finger, i.dist[cid])
    count = jnp.sum(keep, dtype=jnp.int32)
    (idx,) = jnp.nonzero(keep, size=cap.hand_slots, fill_value=-1)
    slots = jnp.where(idx >= 0, cid[jnp.maximum(idx, 0)], -1).astype(jnp.int32)
    return WorldContacts(slots=slots, truncated=count > cap.hand_slots)


def _contact_rows(d: mjx.Data, cap: Capacity):
    """(njmax,) buffer index each efc row refers to, and (njmax,) bool: the row is the first
    row of a contact (one True per contact of this world that has rows)."""
    r = mjx_compat.warp_rows(d)
    rows = jnp.arange(cap.njmax, dtype=jnp.int32)
    cid = jnp.clip(r.id, 0, cap.contact_slots - 1)
    typ = r.type
    is_contact = functools.reduce(jnp.logical_or, [typ == c for c in _CONTACT_ROW_TYPES])
    first = is_contact & (rows < r.nefc) & (
        mjx_compat.warp_contacts(d).efc_address[cid, 0] == rows)
    return cid, first


def world_usage(d: mjx.Data, cap: Capacity) -> tuple[jax.Array, jax.Array]:
    """(contacts, rows) this world uses after a step: its active contacts of every pair (table
    included) and its constraint rows; () int32 each, per world under vmap. Their peaks over a
    rollout say how small GraspConfig.warp_contacts / warp_njmax can be."""
    return (jnp.sum(_contact_rows(d, cap)[1], dtype=jnp.int32),
            mjx_compat.warp_rows(d).nefc.astype(jnp.int32))


def buffer_overflow(d: mjx.Data) -> jax.Array:
    """() bool per world: MJX-Warp dropped contacts or constraint rows of this world so far
    (its overflow bits are sticky until the Data is reset)."""
    return (mjx_compat.warp_overflow(d) & OVERFLOW_BITS) != 0


def tile_fields(m: mjx.Model, fields, n: int):
    """(model, in_axes) with `fields` repeated n times along a new leading axis, for a vmap of
    n copies of one world: MJX-Warp maps worlds to rows of a batched model field by index, so
    each copy must carry its own world's rows (a model field closed over would be shared as
    row w % B of the flattened batch, the wrong world)."""
    tiled = {f: jnp.broadcast_to(getattr(m, f), (n,) + getattr(m, f).shape) for f in fields}
    axes = jax.tree_util.tree_map(lambda _: None, m).replace(**{f: 0 for f in fields})
    return m.replace(**tiled), axes



class WarpSim(NamedTuple):
    """What the per-world rollout needs under impl="warp" besides its MJX-Warp model
    (rollout.rollout's `sim`)."""

    world: jax.Array  # () int32, this world's index in the warp call (0..nworld-1)
    cap: Capacity
