"""One study over several processes (typically one per host): start-up, slices and a barrier.

JAX's own machinery does the coordination: `jax.distributed.initialize` connects the processes
(auto-detected under SLURM and Open MPI, or given a coordinator address) and gives each its
process index. Processes exchange no arrays: each evaluates a contiguous slice of the study's
(size, seed) pairs on its local devices (mjxgrasp.batch.sharding) and writes its own results part;
the barrier only says when every part is complete, so that process 0 can merge them.
"""

from __future__ import annotations

import os
from collections.abc import Mapping

import jax

# Read when the options are not given (JAX itself reads JAX_COORDINATOR_ADDRESS).
ENV_COORDINATOR = "JAX_COORDINATOR_ADDRESS"
ENV_NUM_PROCESSES = "JAX_NUM_PROCESSES"
ENV_PROCESS_ID = "JAX_PROCESS_ID"

# A study's processes finish at different times; the slowest may lag by hours on a large run.
DONE_TIMEOUT_S = 7 * 24 * 3600
START_TIMEOUT_S = 600


def _env_int(environ: Mapping[str, str], name: str) -> int | None:
    text = environ.get(name)
    if text is None or not text.strip():
        return None
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"${name} must be an integer, got {text!r}") from None


def cluster_launch(environ: Mapping[str, str] = os.environ) -> bool:
    """Whether the environment is a launch of several processes that JAX can auto-detect:
    an srun step of more than one task (SLURM) or an mpirun of more than one rank (Open MPI)."""
    slurm = _env_int(environ, "SLURM_STEP_NUM_TASKS") or _env_int(environ, "SLURM_NTASKS")
    if "SLURM_JOB_ID" in environ and "SLURM_PROCID" in environ and (slurm or 1) > 1:
        return True
    ompi = _env_int(environ, "OMPI_COMM_WORLD_SIZE")
    return "OMPI_MCA_orte_hnp_uri" in environ and (ompi or 1) > 1


def initialize(coordinator: str | None = None, num_processes: int | None = None,
               process_id: int | None = None,
               environ: Mapping[str, str] = os.environ) -> tuple[int, int]:
    """Start jax.distributed if this is one process of several; return (process index, count).

    coordinator: "HOST:PORT" of process 0 (default $JAX_COORDINATOR_ADDRESS); num_processes and
    process_id default to $JAX_NUM_PROCESSES and $JAX_PROCESS_ID. With none of them set and no
    cluster launch detected (cluster_launch), nothing is started: (0, 1). Must run before any
    JAX computation.
    """
    coordinator = coordinator or environ.get(ENV_COORDINATOR) or None
    if num_processes is None:
        num_processes = _env_int(environ, ENV_NUM_PROCESSES)
    if process_id is None:
        process_id = _env_int(environ, ENV_PROCESS_ID)
    if jax.distributed.is_initialized():
        return jax.process_index(), jax.process_count()
    explicit = (coordinator, num_processes, process_id) != (None, None, None)
    if not explicit and not cluster_launch(environ):
        return 0, 1
    if num_processes == 1 and not process_id:
        return 0, 1
    if coordinator is not None and ":" not in coordinator:
        raise ValueError(f"coordinator must be HOST:PORT, got {coordinator!r}")
    jax.distributed.initialize(coordinator, num_processes, process_id)
    return jax.process_index(), jax.process_count()


def process_info() -> tuple[int, int]:
    """(process index, process count); (0, 1) unless jax.distributed is initialized."""
    if not jax.distributed.is_initialized():
        return 0, 1
    return jax.process_index(), jax.process_count()


def process_slice(n: int, index: int, count: int) -> slice:
    """Process `index`'s share of n items: contiguous, sizes differing by at most one, and
    together, over index 0..count-1, every item exactly once in order."""
    if not 0 <= index < count:
        raise ValueError(f"process index must be in [0, {count}), got {index}")
    return slice(n * index // count, n * (index + 1) // count)


def barrier(name: str, timeout_s: float) -> None:
    """Wait until every process of the study reaches barrier `name` (no-op for one process).

    Uses the coordination service that jax.distributed.initialize started (as JAX's own
    checkpointing does), so no device collectives and no compilation; falls back to
    jax.experimental.multihost_utils.sync_global_devices.
    """
    if process_info()[1] == 1:
        return
    from mjxgrasp.mjx_compat import coordination_client  # noqa: PLC0415

    client = coordination_client()
    if client is not None and hasattr(client, "wait_at_barrier"):
        client.wait_at_barrier(name, int(timeout_s * 1000))
    else:
        from jax.experimental import multihost_utils

        multihost_utils.sync_global_devices(name)


def shutdown() -> None:
    """jax.distributed.shutdown() if it was initialized."""
    if jax.distributed.is_initialized():
        jax.distributed.shutdown()
