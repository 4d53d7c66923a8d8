"""How the package's programs are compiled: one XLA option set for every compiled stage.

XLA:CPU's fusion emitters are off for the stages: they compile and run faster on the CPU
without them, at the same agreement with MuJoCo C (docs/performance.md has the numbers). It is a
per-program compile option, not XLA_FLAGS: nothing else in the user's process changes. Other
backends compile with their defaults.
"""

from __future__ import annotations

import jax

CPU_COMPILER_OPTIONS = {"xla_cpu_use_fusion_emitters": False}


def jit(fun):
    """jax.jit of a stage, with CPU_COMPILER_OPTIONS where the default backend is the CPU."""
    cpu = jax.default_backend() == "cpu"
    return jax.jit(fun, compiler_options=dict(CPU_COMPILER_OPTIONS) if cpu else None)
