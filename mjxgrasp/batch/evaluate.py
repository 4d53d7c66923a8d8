"""evaluate_grasp: thousands of grasp attempts, each world's plan, closed-loop rollout and force
test, on the engine its config names (batch/engines/: MJX-JAX or MJX-Warp through compiled,
vmapped stages, or MuJoCo C on threads). The inputs are checked and batched once (worlds.Batch);
the engine is picked once (engines.resolve)."""

from __future__ import annotations

import dataclasses

import numpy as np

from mjxgrasp.batch import engines
from mjxgrasp.batch.result import GraspResult
from mjxgrasp.batch.worlds import Batch
from mjxgrasp.config import GraspConfig
from mjxgrasp.errors import ConfigError
from mjxgrasp.metrics.failures import checks_of
from mjxgrasp.metrics.margin import fragile, verdict_margin
from mjxgrasp.model.scene import Scene


def evaluate_grasp(scene: Scene, object_size, seeds, cfg: GraspConfig | None = None,
                   params=None) -> GraspResult:
    """Simulate one grasp attempt per (object size, seed) pair, the worlds batched.

    Args:
      scene: from load_scene().
      object_size: (B, 3) full object extents in m, each in [0.01, 0.30]; x is the grasp axis.
        For the scene's shape (scene.object_shape, objects.py): a box's sides; a cylinder's or
        capsule's (2 radius, 2 radius, height), a sphere's (2 radius,) x 3.
      seeds: (B,) integers in [0, 2**31): the seed fixes every random draw of its rollout.
      cfg: GraspConfig (static: a new config compiles a new function, cached afterwards).
        impl="warp" runs the physics on MuJoCo Warp (needs warp-lang); a rollout whose
        contacts overflowed its buffers is flagged in GraspResult.overflow, counted as
        diverged, and a RuntimeWarning says how many.
      params: the grasp's free numbers per world (mjxgrasp.grasp.params): a GraspParams, an
        array (P,) for every world or (B, P), one row per world, each column within
        params.BOUNDS (InputError otherwise). They are traced inputs of the plan stage, so one
        compiled call scores many grasps. None (default): today's grasp, today's program.
    Returns:
      GraspResult with leading dimension B.
    """
    res, _ = _evaluate(scene, object_size, seeds, cfg, params=params)
    return res


def _evaluate(scene: Scene, object_size, seeds, cfg: GraspConfig | None,
              record_controls: bool = False, params=None):
    """evaluate_grasp's checks and run, with (record_controls) the recording for a C replay:
    (GraspResult with margins, replay dict of arrays or None)."""
    cfg = GraspConfig() if cfg is None else cfg
    if not isinstance(cfg, GraspConfig):
        raise ConfigError(f"cfg must be a GraspConfig, got {type(cfg).__name__}")
    engine, cfg = engines.resolve(cfg)
    checks_of(cfg)  # ConfigError for an unregistered check, before anything compiles
    engine.check(scene, cfg)
    batch = Batch.of(scene, object_size, seeds, cfg, params)
    res, replay = engine.run(batch, record_controls)
    if not cfg.record_trajectory:
        res = dataclasses.replace(res, trajectory=None)
    return with_margins(res, cfg), replay


def with_margins(res: GraspResult, cfg: GraspConfig) -> GraspResult:
    """res with verdict_margin and fragile filled in (mjxgrasp.metrics.margin; cheap, not compiled)."""
    margin = verdict_margin(res, cfg)
    return dataclasses.replace(res, verdict_margin=margin, fragile=fragile(res, cfg, margin))


def record_rollouts(scene: Scene, object_size, seeds, cfg: GraspConfig | None = None, *,
                    force_test: bool = False, params=None):
    """evaluate_grasp plus what a MuJoCo C replay needs (benchmarks, cross-checks, pictures).

    Returns (GraspResult, dict(qpos0 (B, nq), ctrl (B, T, nu), force (B, T, 3), object_pos
    (B, T, 3))): the initial state, the control applied at each of the T steps, the force on the
    object's centre of mass (xfrc_applied of the object body) and the object's position after
    each step, as numpy arrays. The force test is not part of the recording; it runs (its own
    compiled stage, after the recorded rollout) only with force_test=True and cfg.force_test,
    so that the result is evaluate_grasp's whole result (the sweep records this way when it
    draws pictures: one compile serves both). params: as evaluate_grasp's.
    """
    cfg = GraspConfig() if cfg is None else cfg
    if isinstance(cfg, GraspConfig) and not force_test:
        cfg = cfg.replace(force_test=False)
    res, replay = _evaluate(scene, object_size, seeds, cfg, record_controls=True, params=params)
    return res, {k: np.asarray(v) for k, v in replay.items()}
