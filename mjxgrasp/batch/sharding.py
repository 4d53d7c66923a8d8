"""Spreading a batch of worlds over this process's accelerators: a 1-D mesh with axis "data".

Every world is independent, so the batch is split into equal contiguous blocks, one per local
device, and each device runs the single-device program on its block (shard_map, no
collectives). A batch is first padded to a multiple of the device count by repeating real rows;
the padding is dropped from the results. With one device nothing is sharded and the program is
the plain jitted one.

Processes never exchange data: in a multi-host study each process evaluates its own slice of
the (size, seed) pairs on its local devices (mjxgrasp.batch.multihost, mjxgrasp.sweep).
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec


DATA_AXIS = "data"


def local_mesh() -> Mesh | None:
    """The 1-D mesh ("data",) over jax.local_devices(), or None when there is only one."""
    return _mesh(tuple(jax.local_devices()))


@functools.lru_cache(maxsize=None)
def _mesh(devices: tuple) -> Mesh | None:
    if len(devices) < 2:
        return None
    return Mesh(np.array(devices), (DATA_AXIS,))


def mesh_size(mesh: Mesh | None) -> int:
    """Devices a batch is split over: 1 without a mesh."""
    return 1 if mesh is None else int(mesh.devices.size)


def shard_rows(fn: Callable, mesh: Mesh, n_batched: int, n_replicated: int) -> Callable:
    """fn(*batched, *replicated) run per device on its block of rows.

    The first n_batched arguments (leading dimension B, a multiple of the mesh size) are split
    along axis 0; the last n_replicated (e.g. scalars) are copied to every device. Every output
    leaf has leading dimension B and is split the same way.
    """
    rows, whole = PartitionSpec(DATA_AXIS), PartitionSpec()
    # check_vma off: the per-device program has no collectives to check, and loop carries that
    # start replicated (from the scalars) and become per-device would otherwise be type errors.
    return jax.shard_map(fn, mesh=mesh, in_specs=(rows,) * n_batched + (whole,) * n_replicated,
                         out_specs=rows, check_vma=False)


def place(x, mesh: Mesh | None, batched: bool) -> jax.Array:
    """x as a jax.Array: split over the mesh along axis 0 when batched, else copied to every
    device; on the default device when mesh is None."""
    if mesh is None:
        return jax.numpy.asarray(x)
    spec = PartitionSpec(DATA_AXIS) if batched else PartitionSpec()
    return jax.device_put(x, NamedSharding(mesh, spec))
