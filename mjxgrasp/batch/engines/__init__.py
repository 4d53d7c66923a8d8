"""The one engine door of evaluate_grasp and evaluate_poses: `engine(impl)` maps the names of
mjxgrasp/engine_names.py to the engines, `resolve_impl` is the one place "auto" is decided and
`resolve(cfg)` the engine-dependent GraspConfig fields; `of(cfg)` is a PoseConfig's engine.

  "jax"   MJX-JAX (engines/mjx.py)         every world its own Data; float32
  "warp"  MJX-Warp (engines/mjx.py)        the worlds of a device in one call; needs warp-lang
  "c"     MuJoCo C (engines/c.py)          float64, threads or worker processes

Each is one class (base.Engine) serving both paths; their steps are sim/ modules.
"""

from __future__ import annotations

import jax

from mjxgrasp.batch.engines.base import Engine
from mjxgrasp.config import GraspConfig
from mjxgrasp.engine_names import AUTO, check_impl
from mjxgrasp.errors import BackendError


def _classes() -> dict:
    from mjxgrasp.batch.engines.c import CEngine  # noqa: PLC0415
    from mjxgrasp.batch.engines.mjx import JaxEngine, WarpEngine  # noqa: PLC0415

    return {cls.name: cls for cls in (JaxEngine, WarpEngine, CEngine)}


def resolve_impl(cfg):
    """cfg with impl "auto" replaced by the engine that runs: "warp" where JAX's default backend
    is a GPU and warp-lang is installed, else "jax"."""
    if cfg.impl != AUTO:
        return cfg
    fast = jax.default_backend() == "gpu" and available("warp")
    return cfg.replace(impl="warp" if fast else "jax")


def engine(impl: str, **options) -> Engine:
    """The engine of `impl` ("jax", "warp" or "c"; resolve "auto" first: resolve_impl) with
    its options (the engine class's fields)."""
    check_impl("impl", impl, auto=False)
    return _classes()[impl](**options)


def of(cfg) -> Engine:
    """The engine a PoseConfig names (cfg.impl) with its options (threads, batch size ...)."""
    check_impl("impl", cfg.impl, auto=False)
    return _classes()[cfg.impl].of(cfg)


def available(impl: str) -> bool:
    """Whether engine `impl` can run here (its require passes)."""
    try:
        engine(impl).require()
    except BackendError:
        return False
    return True


def require(impl: str, name: str = "GraspConfig.impl") -> None:
    """BackendError (naming `name`) if engine `impl` cannot run here; "auto" always can."""
    if impl != AUTO:
        engine(impl).require(name)


def resolve(cfg: GraspConfig) -> tuple[Engine, GraspConfig]:
    """(the engine that runs cfg, cfg with impl and force_layout resolved)."""
    cfg = resolve_impl(cfg)
    eng = engine(cfg.impl)
    return eng, eng.resolve(cfg)


__all__ = ["Engine", "available", "engine", "of", "require", "resolve", "resolve_impl"]
