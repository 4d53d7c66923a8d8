"""The steps of the open-loop pose schedules (grasp/schedule.py) on each engine: MuJoCo C
(engines/c.py), MJX-JAX and the per-group MJX-Warp reference (engines/mjx.py), MuJoCo Warp on
a union model of every group of a call (engines/warp.py). Each returns base.Trace; the engines
that call them, one class each, are batch/engines/."""

from __future__ import annotations

from mjxgrasp.sim.engines.base import Trace

__all__ = ["Trace"]
