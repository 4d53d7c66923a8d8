"""Engines that step open-loop pose schedules (grasp/schedule.py): one door for MuJoCo C, MJX-JAX
and MuJoCo Warp. `engine(name)` is the registry; base.Trace is what every engine returns.
"warp" is MuJoCo Warp driven directly on a union model of every group of a call
(engines/warp.py); engines/mjx.py's MjxEngine(impl="warp") steps one group at a time through
MJX (kept as the per-group reference)."""

from __future__ import annotations

from mjxgrasp.errors import ConfigError
from mjxgrasp.sim.engines.base import Engine, Trace

ENGINES = ("c", "jax", "warp")


def engine(name: str, **options) -> Engine:
    """The engine `name` ("c": MuJoCo C on threads; "jax": MJX; "warp": MJX-Warp)."""
    if name == "c":
        from mjxgrasp.sim.engines.c import CEngine  # noqa: PLC0415

        return CEngine(**options)
    if name == "jax":
        from mjxgrasp.sim.engines.mjx import MjxEngine  # noqa: PLC0415

        return MjxEngine(impl="jax", **options)
    if name == "warp":
        from mjxgrasp.sim.engines.warp import WarpEngine  # noqa: PLC0415

        return WarpEngine(**options)
    raise ConfigError(f"impl must be one of {ENGINES}, got {name!r}")


def engine_of(cfg) -> Engine:
    """The engine a PoseConfig names (cfg.impl), with its options (threads, batch size ...)."""
    if cfg.impl == "c":
        from mjxgrasp.sim.engines.c import CEngine  # noqa: PLC0415

        return CEngine.of(cfg)
    if cfg.impl == "warp":
        from mjxgrasp.sim.engines.warp import WarpEngine  # noqa: PLC0415

        return WarpEngine.of(cfg)
    from mjxgrasp.sim.engines.mjx import MjxEngine  # noqa: PLC0415

    if cfg.impl not in ENGINES:
        raise ConfigError(f"impl must be one of {ENGINES}, got {cfg.impl!r}")
    return MjxEngine.of(cfg)


__all__ = ["ENGINES", "Engine", "Trace", "engine", "engine_of"]
