"""Subprocess of tests/test_sharding.py: one computation on a fixed batch, saved as .npz.

    python tests/shard_worker.py OUT.npz B [evaluate|plan]

evaluate: evaluate_grasp (default config, trajectories on); plan: the planning stage alone
(plans._plan: planner and IK, sharded like the simulation, a small compile). Run with
XLA_FLAGS=--xla_force_host_platform_device_count=N to spread the batch over N CPU devices; the
saved arrays must not depend on N.
"""

import os
import sys

import jax
import numpy as np

jax.config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])
jax.config.update("jax_persistent_cache_min_compile_time_secs",
                  float(os.environ.get("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "2")))

import mjxgrasp as mg  # noqa: E402


def batch(b: int) -> tuple[np.ndarray, np.ndarray]:
    """b (size (b, 3) m, seed (b,)) pairs: two box thicknesses, distinct seeds."""
    sizes = np.array([mg.CRACKER_BOX_SIZE, (0.05, 0.158, 0.21)])[np.arange(b) % 2]
    return sizes, np.arange(100, 100 + b) * 7


def plan_rows(b: int) -> dict:
    """plans._plan of batch(b)'s sizes, padded and placed as evaluate_grasp does, flattened
    to named arrays of the b real rows."""
    from mjxgrasp.batch import plans
    from mjxgrasp.batch.sharding import local_mesh, mesh_size
    from mjxgrasp.batching import pad_index
    from mjxgrasp.batching import bucket_size

    sizes, _ = batch(b)
    mesh = local_mesh()
    n = bucket_size(b, mesh_size(mesh))
    size_n = sizes[pad_index(b, n)].astype(np.float32)
    plan, path, summary = plans._plan(mg.load_scene(), size_n, mg.GraspConfig(), mesh)
    out = {f"plan_{k}": v for k, v in plan.items()} | {f"ik_{k}": v for k, v in summary.items()}
    return {k: np.asarray(v)[:b] for k, v in (out | {"path": path}).items()}


def main(out: str, b: int, what: str = "evaluate") -> None:
    if what == "plan":
        arrays = plan_rows(b)
    else:
        sizes, seeds = batch(b)
        res = mg.evaluate_grasp(mg.load_scene(), sizes, seeds,
                                mg.GraspConfig(record_trajectory=True))
        arrays = res.to_numpy()
    np.savez(out, n_devices=len(jax.local_devices()), **arrays)


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), *sys.argv[3:])
