"""The engines of evaluate_grasp behind one door: `grasp_engine(impl)` is the registry, and
`resolve(cfg)` the one place where impl "auto" and the engine-dependent config fields are
decided. Every engine takes a batch.worlds.Batch and returns a GraspResult (base.GraspEngine).

  "jax"   MJX-JAX (engines/mjx.py)       every world its own Data; float32
  "warp"  MJX-Warp (engines/mjx.py)      the worlds of a device in one call; needs warp-lang
  "c"     MuJoCo C threads (engines/c.py)  float64, the closed loop of sim/c_rollout.py
"""

from __future__ import annotations

import jax

from mjxgrasp.batch.engines.base import GraspEngine
from mjxgrasp.config import GraspConfig
from mjxgrasp.errors import ConfigError
from mjxgrasp.sim import warp_backend


def resolve_impl(cfg: GraspConfig) -> GraspConfig:
    """cfg with impl "auto" replaced by the engine that runs: "warp" where JAX's default backend
    is a GPU and warp-lang is installed, else "jax"."""
    if cfg.impl != "auto":
        return cfg
    fast = jax.default_backend() == "gpu" and warp_backend.warp_available()
    return cfg.replace(impl="warp" if fast else "jax")


def grasp_engine(impl: str) -> GraspEngine:
    """The engine of `impl` ("jax", "warp" or "c"; resolve "auto" first: resolve_impl)."""
    from mjxgrasp.batch.engines.c import CEngine  # noqa: PLC0415
    from mjxgrasp.batch.engines.mjx import JaxEngine, WarpEngine  # noqa: PLC0415

    engines = {"jax": JaxEngine, "warp": WarpEngine, "c": CEngine}
    if impl not in engines:
        raise ConfigError(f"impl must be one of {tuple(engines)} (or 'auto'), got {impl!r}")
    return engines[impl]()


def require(impl: str, name: str = "GraspConfig.impl") -> None:
    """BackendError (naming `name`) if engine `impl` cannot run here; "auto" always can."""
    if impl != "auto":
        grasp_engine(impl).require(name)


def resolve(cfg: GraspConfig) -> tuple[GraspEngine, GraspConfig]:
    """(the engine that runs cfg, cfg with impl and force_layout resolved)."""
    cfg = resolve_impl(cfg)
    eng = grasp_engine(cfg.impl)
    return eng, eng.resolve(cfg)


__all__ = ["GraspEngine", "grasp_engine", "require", "resolve", "resolve_impl"]
