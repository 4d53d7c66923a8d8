"""Test-session settings: a persistent JAX compilation cache shared with subprocesses.

Compiling one grasp rollout takes minutes on a 2-core CPU; the cache lets tests that start a
fresh Python process (the CLI) reuse what an earlier test compiled.
"""

import os
import pathlib

_CACHE = pathlib.Path(__file__).resolve().parents[1] / ".jax_cache"
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(_CACHE))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "2")

# Single-threaded Eigen on XLA:CPU (see mjxgrasp/__init__.py): set here too, before JAX starts,
# so that every subprocess a test starts inherits it.
if "xla_cpu_multi_thread_eigen" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "")
                               + " --xla_cpu_multi_thread_eigen=false").strip()

import jax  # noqa: E402  (after the environment is set)

jax.config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])
jax.config.update("jax_persistent_cache_min_compile_time_secs",
                  float(os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"]))
