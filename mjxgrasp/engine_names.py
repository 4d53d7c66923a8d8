"""The engines' names, what a config checks before any engine is imported (no JAX here). The
engines themselves, one class each serving evaluate_grasp and evaluate_poses, are
batch/engines/ (`engines.engine(name)`, `engines.of(cfg)`, `engines.resolve_impl`).

  "jax"   MJX-JAX (float32, CPU or GPU)
  "warp"  MJX-Warp / MuJoCo Warp (float32; needs warp-lang)
  "c"     MuJoCo C (float64) on CPU threads or worker processes
  "auto"  warp where JAX's default backend is a GPU and warp-lang is installed, else jax
"""

from __future__ import annotations

from mjxgrasp.errors import ConfigError

ENGINES = ("jax", "warp", "c")
AUTO = "auto"
IMPLS = (AUTO, *ENGINES)


def check_impl(owner: str, impl, *, auto: bool = True) -> None:
    """ConfigError naming `owner` (e.g. "GraspConfig.impl") unless impl is an engine's name (or
    "auto" where `auto`)."""
    choices = IMPLS if auto else ENGINES
    if impl not in choices:
        raise ConfigError(f"{owner} must be one of {choices}, got {impl!r}")


def reads_warp_buffers(impl) -> bool:
    """Whether a run of `impl` reads the configs' warp_contacts / warp_njmax ("auto" may be
    warp)."""
    return impl in ("warp", AUTO)


def check_force_layout(impl: str, force_layout: str) -> None:
    """ConfigError where engine `impl` cannot run `force_layout` (MJX-Warp: no "sequential",
    the force test as steps of the rollout's loop)."""
    if impl == "warp" and force_layout == "sequential":
        raise ConfigError("GraspConfig.force_layout='sequential' runs on impl='jax' only; "
                          "impl='warp' needs force_layout 'parallel' or 'auto'")
