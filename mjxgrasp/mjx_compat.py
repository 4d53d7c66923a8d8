"""The one module that reads or writes private internals of MJX, MuJoCo Warp and JAX.

Everything else in mjxgrasp goes through the functions here (tests/test_layout.py fails if
another module names `_impl`, `_src`, `collision_driver`, a `contact__*` / `efc__*` field,
`naconmax` or `naccdmax`), so moving to the next mujoco-mjx or JAX means checking this file.

Tested with mujoco 4.0.1, mujoco-mjx 3.17.0 and jax / jaxlib 0.10.2 on the CPU, and jax 0.11.2
on the GPU host. What it relies on:

MJX-JAX (impl="jax")
  * `mjx.Data._impl.contact`: the Contact of every contact slot of the model (geom, dist, pos,
    frame, efc_address, dim), one world's.
  * `mjx.Data._impl.efc_force`: (nefc,) constraint forces; its length is the world's rows.
MJX-Warp (impl="warp")
  * `mjx.Data._impl.contact__geom`, `__dist`, `__pos`, `__frame`, `__efc_address`, `__dim`,
    `__worldid` and `nacon`: the contact buffer shared by all worlds (no per-world dimension).
  * `mjx.Data._impl.efc__id`, `efc__type`, `efc__force`, `nefc`: the world's constraint rows.
  * `mjx.Data._impl.overflow`: MuJoCo Warp's sticky OverflowType bits of the world.
  * `mjx.Data._impl.naconmax` / `naccdmax`: the contact buffer's size, static.
  * `mjx.make_data(..., impl="warp", naconmax=, njmax=)`.
  * `mjx.Model.opt._impl.warn_overflow`: the kernels' printf on overflow.
mjx.Model._impl (either impl)
  * read and replaced by name (`model_impl_field`, `replace_model_impl`): MJX-JAX's
    `geom_rbound_hfield`, MJX-Warp's `dof_length` (static numpy fields that scale with an object).
mujoco.mjx._src
  * `collision_driver._geom_groups`, `_COLLISION_FUNC[types].ncon`, `_MAX_NCON`: the contact
    slots MJX-JAX allocates per geom pair.
  * `types.tree_path_to_attr_str`: a Data leaf's field name.
jax._src
  * `distributed.global_state.client.wait_at_barrier`: the coordination service's barrier.
  * `interpreters.mlir.register_lowering` / `lower_fun` and `lax.linalg`'s `cholesky_p`,
    `_cholesky_lowering`, `triangular_solve_p`, `_triangular_solve_lowering`, `lu_p`,
    `_lu_python`: the CPU lowerings that _cpu_linalg replaces.

Only jax and mujoco.mjx are imported here up front; the private sub-modules are imported where
they are used.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
from mujoco import mjx

# --- MJX-JAX Data


def jax_contact(d: mjx.Data):
    """MJX-JAX Data's Contact (fields geom (N, 2), dist (N,), pos (N, 3), frame (N, 3, 3),
    efc_address (N,), dim (N,)): every contact slot of the model, this world's."""
    return d._impl.contact


def jax_efc_force(d: mjx.Data) -> jax.Array:
    """(nefc,) N: MJX-JAX Data's constraint forces."""
    return d._impl.efc_force


# --- MJX-Warp Data


class WarpContacts(NamedTuple):
    """MJX-Warp's contact buffer, shared by the worlds of one call (naconmax slots)."""

    geom: jax.Array  # (naconmax, 2) int32
    dist: jax.Array  # (naconmax,) m
    pos: jax.Array  # (naconmax, 3) m
    frame: jax.Array  # (naconmax, 3, 3)
    efc_address: jax.Array  # (naconmax, >=1) int32: a contact's first row in its world's rows
    dim: jax.Array  # (naconmax,) int32
    worldid: jax.Array  # (naconmax,) int32
    nacon: jax.Array  # (1,) int32: slots in use


class WarpRows(NamedTuple):
    """One world's constraint rows in MJX-Warp Data (njmax of them)."""

    id: jax.Array  # (njmax,) int32: the contact buffer index a contact row belongs to
    type: jax.Array  # (njmax,) int32: mjtConstraint
    force: jax.Array  # (njmax,) N
    nefc: jax.Array  # () int32: rows in use


def warp_contacts(d: mjx.Data) -> WarpContacts:
    """The shared contact buffer of MJX-Warp Data `d`."""
    i = d._impl
    return WarpContacts(geom=i.contact__geom, dist=i.contact__dist, pos=i.contact__pos,
                        frame=i.contact__frame, efc_address=i.contact__efc_address,
                        dim=i.contact__dim, worldid=i.contact__worldid, nacon=i.nacon)


def warp_rows(d: mjx.Data) -> WarpRows:
    """This world's constraint rows of MJX-Warp Data `d`."""
    i = d._impl
    return WarpRows(id=i.efc__id, type=i.efc__type, force=i.efc__force, nefc=i.nefc)


def warp_overflow(d: mjx.Data) -> jax.Array:
    """() int: this world's MuJoCo Warp OverflowType bits (sticky until the Data is reset)."""
    return d._impl.overflow


def warp_make_data(mj_model: mujoco.MjModel, njmax: int, device) -> mjx.Data:
    """MJX-Warp Data of `mj_model` with one contact slot and `njmax` rows on `device`
    (grow_contacts makes the slots)."""
    return mjx.make_data(mj_model, impl="warp", naconmax=1, njmax=njmax, device=device)


def grow_contacts(t: mjx.Data, slots: int) -> mjx.Data:
    """MJX-Warp Data `t` made with one contact slot, its contact fields broadcast to `slots`
    slots (for all worlds) inside the trace."""
    from mujoco.mjx._src.types import tree_path_to_attr_str  # noqa: PLC0415

    def grow(path, x):
        if tree_path_to_attr_str(path).startswith("contact__") and x.shape[:1] == (1,):
            return jnp.broadcast_to(x, (slots,) + x.shape[1:])
        return x

    d = jax.tree_util.tree_map_with_path(grow, t)
    return d.replace(_impl=d._impl.replace(naconmax=int(slots), naccdmax=int(slots)))


def mujoco_warp():
    """(warp, mujoco_warp): MuJoCo Warp as mujoco-mjx ships it (mujoco.mjx.third_party), for
    driving it without JAX (sim/engines/warp.py). Sets Warp quiet (no module-load lines)."""
    import warp as wp  # noqa: PLC0415
    from mujoco.mjx.third_party import mujoco_warp as mjw  # noqa: PLC0415

    wp.config.quiet = True
    return wp, mjw


def warp_world_data(mj_model: mujoco.MjModel, nworld: int, contacts: int, njmax: int):
    """mujoco_warp Data of nworld worlds: contacts x nworld contact slots shared by them, njmax
    constraint rows each."""
    _, mjw = mujoco_warp()
    return mjw.make_data(mj_model, nworld=nworld, naconmax=nworld * contacts, njmax=njmax)


def model_impl_field(m: mjx.Model, name: str):
    """Field `name` of mjx.Model `m`'s backend part (MJX-JAX's ModelJAX, MJX-Warp's ModelWarp)."""
    return getattr(m._impl, name)


def replace_model_impl(m: mjx.Model, **fields) -> mjx.Model:
    """mjx.Model `m` with `fields` of its backend part replaced (sim/engines/mjx.py: static
    fields that change with an object's scale, zeroed where a step does not read them)."""
    return m.replace(_impl=m._impl.replace(**fields)) if fields else m


def silence_overflow_warnings(m: mjx.Model) -> mjx.Model:
    """MJX-Warp model `m` whose kernels print nothing on a buffer overflow."""
    return m.replace(opt=m.opt.replace(_impl=m.opt._impl.replace(warn_overflow=0)))


# --- mujoco.mjx._src


def pair_contacts(m: mujoco.MjModel) -> list[tuple[int, int, int]]:
    """[(geom1, geom2, slots)]: every geom pair MJX-JAX collides in `m` and the contact slots it
    allocates for it (its collision function's most contacts; a pair with no function, such as
    a cylinder and a box, MJX's largest count)."""
    from mujoco.mjx._src import collision_driver as cd  # noqa: PLC0415

    out = []
    for key, pairs in cd._geom_groups(m).items():
        fn = cd._COLLISION_FUNC.get(key.types)
        ncon = fn.ncon if fn is not None else cd._MAX_NCON
        out += [(g1, g2, ncon) for g1, g2, _ in pairs]
    return out


# --- jax._src


def coordination_client():
    """The client of the coordination service jax.distributed.initialize started, or None."""
    from jax._src import distributed  # noqa: PLC0415

    return getattr(distributed.global_state, "client", None)


def register_lapack_free_cpu_lowerings() -> None:
    """Lower cholesky, triangular_solve and lu on the CPU as JAX does for other backends (XLA's
    Cholesky and TriangularSolve ops, JAX's blocked LU), for every program of the process."""
    from jax._src.interpreters import mlir  # noqa: PLC0415
    from jax._src.lax import linalg  # noqa: PLC0415

    mlir.register_lowering(linalg.cholesky_p, linalg._cholesky_lowering, platform="cpu")
    mlir.register_lowering(linalg.triangular_solve_p, linalg._triangular_solve_lowering,
                           platform="cpu")
    mlir.register_lowering(linalg.lu_p, mlir.lower_fun(linalg._lu_python, multiple_results=True),
                           platform="cpu")
