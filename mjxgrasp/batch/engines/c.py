"""The MuJoCo C engine (impl "c"), float64 on the CPU, every collision MuJoCo has.

evaluate_grasp: the batch's plans, chunk by chunk, handed to the closed-loop rollout of
sim/c_rollout.py on a thread pool (or processes), which steps the worlds of a chunk while the
plan stage computes the next. The plans come padded to the bucket the plan stage compiles for
(repeats of real rows, as every engine's calls are); c_rollout drops the padding.

evaluate_poses: every world of every (object, scale) group of a call on one pool of threads or
worker processes (sim/engines/c.py).
"""

from __future__ import annotations

import dataclasses
import os
from typing import ClassVar

import jax
import numpy as np

from mjxgrasp.batch.engines.base import Engine
from mjxgrasp.batch.plans import plan_rows
from mjxgrasp.batch.result import GraspResult
from mjxgrasp.batch.stages import compiled_plan, plan_config
from mjxgrasp.batch.worlds import Batch
from mjxgrasp.metrics import fc
from mjxgrasp.sim.engines import c as steps


@dataclasses.dataclass
class CEngine(Engine):
    """impl="c". The force test of evaluate_grasp runs as steps of each world (c_world.World)
    whatever the layout says; its threads and processes come from the GraspConfig.
    evaluate_poses: threads: MuJoCo C threads, or worker processes (None: every CPU);
    processes: worker processes instead of threads (the same results); all_directions: False
    stops a grasp at its first failed direction, as the field's evaluator does."""

    threads: int | None = None
    all_directions: bool = True
    processes: bool = False
    name: ClassVar[str] = "c"

    @classmethod
    def of(cls, cfg) -> "CEngine":
        return cls(threads=cfg.c_threads or None, all_directions=cfg.all_directions,
                   processes=cfg.c_processes)

    def run(self, batch: Batch, record: bool) -> tuple[GraspResult, dict | None]:
        from mjxgrasp.sim import c_rollout  # noqa: PLC0415 (mujoco's C rollout: only when asked for)

        scene, cfg, plans = batch.scene, batch.cfg, batch.plans
        pad = batch.padded()
        rows = plan_rows(pad.size, batch.mesh)  # worlds a chunk: the open-loop inputs' shape
        extra = (() if batch.params is None else
                 (jax.ShapeDtypeStruct((plans.call_rows, batch.params.shape[1]), batch.dtype),))
        shapes = jax.eval_shape(
            compiled_plan(scene, plan_config(cfg), batch.mesh, batch.params is not None),
            jax.ShapeDtypeStruct((plans.call_rows, 3), batch.dtype), *extra)
        warm = c_rollout.warm_up(scene, cfg, shapes, batch.b, rows)  # compiles while the plan does
        calls = ((ix, plans.of(pad[ix])) for ix in np.arange(pad.size).reshape(-1, rows))
        fields, replay = c_rollout.simulate(scene, cfg, batch.size[pad], batch.seed[pad], batch.b,
                                            calls, record, warm)
        if not cfg.force_test:
            fields.update(force_margin=None, wrench_test_passed=None)
        return GraspResult(**fields), replay

    def _workers(self) -> int:
        return self.threads or os.cpu_count() or 1

    def device(self, info: dict | None) -> str:
        return f"CPU (MuJoCo C, {self._workers()} {'processes' if self.processes else 'threads'})"

    def run_poses(self, scene, s, holds=None, limits=(fc.TRANS, fc.ANGLE)):
        """limits: the check's (m, degrees) where holds is None; a callable of the caller's
        runs on threads, whatever processes."""
        if holds is None:
            return self.run_groups([(scene, s)], limits)[0]
        return steps.run(scene, s, holds, self._workers(), self.all_directions)

    def run_groups(self, items, limits=(fc.TRANS, fc.ANGLE)) -> list:
        """Every world of all the groups on one pool."""
        return steps.run_groups(items, limits, self._workers(), self.all_directions,
                                self.processes)
