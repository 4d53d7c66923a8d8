"""The MuJoCo C engine of evaluate_grasp (impl "c"): the batch's plans, chunk by chunk, handed to
the closed-loop rollout of sim/c_rollout.py on a thread pool (or processes), which steps the
worlds of a chunk while the plan stage computes the next.

The plans come padded to the bucket the plan stage compiles for (repeats of real rows, as every
engine's calls are); c_rollout drops the padding.
"""

from __future__ import annotations

import jax
import numpy as np

from mjxgrasp.batch.engines.base import GraspEngine
from mjxgrasp.batch.plans import plan_rows
from mjxgrasp.batch.result import GraspResult
from mjxgrasp.batch.stages import compiled_plan, plan_config
from mjxgrasp.batch.worlds import Batch


class CEngine(GraspEngine):
    """impl="c": MuJoCo C (float64), every collision MuJoCo has; the force test runs as steps
    of each world (c_world.World) whatever the layout says."""

    name = "c"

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
