"""Subprocess of tests/test_sharding.py: evaluate_grasp on a fixed batch, saved as .npz.

    python tests/shard_worker.py OUT.npz B

Run with XLA_FLAGS=--xla_force_host_platform_device_count=N to spread the batch over N CPU
devices; the saved arrays must not depend on N.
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


def main(out: str, b: int) -> None:
    sizes, seeds = batch(b)
    res = mg.evaluate_grasp(mg.load_scene(), sizes, seeds, mg.GraspConfig(record_trajectory=True))
    np.savez(out, n_devices=len(jax.local_devices()), **res.to_numpy())


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]))
