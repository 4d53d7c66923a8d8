"""How the package's programs are compiled: the XLA options of every program mjxgrasp compiles.

On the CPU every program compiles with CPU_OPTIONS, as options of that program (not XLA_FLAGS:
nothing else in the user's process changes, and the process's own XLA_FLAGS cannot change these):

- single-threaded Eigen (`xla_cpu_multi_thread_eigen=False`): XLA:CPU's float32 reductions in
  Eigen's kernels otherwise take another order, so a marginal grasp held in one process was
  dropped in another depending on the environment that started it; it also keeps a kernel from
  fanning out into the thread pool it runs on (a hang of the kind mjxgrasp/_cpu_linalg.py works
  around). It costs nothing measurable here (docs/performance.md).

The rollout's stages (STAGE_OPTIONS) also compile without XLA:CPU's fusion emitters: they compile
and run faster on the CPU without them, at the same agreement with MuJoCo C. Other backends
compile with their defaults.
"""

from __future__ import annotations

import jax

CPU_OPTIONS = {"xla_cpu_multi_thread_eigen": False}  # every program on the CPU
STAGE_OPTIONS = {**CPU_OPTIONS, "xla_cpu_use_fusion_emitters": False}  # the rollout's stages


def jit(fun, *, stage: bool = True):
    """jax.jit of one of mjxgrasp's programs: with STAGE_OPTIONS (stage) or CPU_OPTIONS where
    the default backend is the CPU, XLA's defaults elsewhere."""
    if jax.default_backend() != "cpu":
        return jax.jit(fun)
    return jax.jit(fun, compiler_options=dict(STAGE_OPTIONS if stage else CPU_OPTIONS))
