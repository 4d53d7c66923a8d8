"""The one batch of an evaluate_grasp call: its validated inputs, built once, flowing down to the
engine that simulates it.

`Batch.of` checks the inputs (sizes, seeds, params, config), mounts the hand for the strategy,
resolves the config's engine-dependent fields (impl, force_layout) and its static part (the
stages' compile key), and plans each distinct grasp once (plans.WorldPlans, lazily). Every
engine (batch/engines/) reads what it needs from here: the worlds, their padding to a compiled
bucket, the devices and the plans; none validates, resolves or plans again.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

from mjxgrasp.batch.plans import WorldPlans
from mjxgrasp.batch.sharding import local_mesh, mesh_size
from mjxgrasp.batching import bucket_size, pad_index
from mjxgrasp.config import GraspConfig
from mjxgrasp.errors import InputError
from mjxgrasp.grasp.params import validate_params
from mjxgrasp.grasp.planner import strategy_scene
from mjxgrasp.model.scene import Scene, validate_sizes


def validate_seeds(seeds, batch: int) -> np.ndarray:
    """Check seeds: integers of shape (B,) matching the batch; return int64 numpy."""
    a = np.asarray(seeds)
    if a.ndim != 1 or a.shape[0] != batch:
        raise InputError(f"seeds must have shape ({batch},) to match object_size, got {a.shape}")
    if a.dtype == bool or not np.issubdtype(a.dtype, np.integer):
        if not (np.issubdtype(a.dtype, np.floating) and np.all(np.isfinite(a))
                and np.all(a == np.round(a))):
            raise InputError(f"seeds must be integers in [0, 2**31), got dtype {a.dtype}")
    a = a.astype(np.int64)
    if np.any(a < 0) or np.any(a >= 2**31):
        raise InputError("seeds must be integers in [0, 2**31)")
    return a


@dataclasses.dataclass
class Batch:
    """B worlds of one call, validated, with their plans.

    scene: mounted for cfg.grasp_strategy. size (B, 3) m as validated (MuJoCo C builds its
    models from these; MJX and the plans read them in JAX's float dtype); seed (B,) int64;
    params (B, P) or None. cfg: impl and force_layout resolved (the engine's); static: cfg
    with config.DYNAMIC_FIELDS at their defaults (what the compiled stages are keyed by).
    mesh: the local devices (None: one). n: the bucket size B is padded to (repeats of real
    rows, pad_index). plans: each distinct (size, params) row planned once, as asked for."""

    scene: Scene
    size: np.ndarray
    seed: np.ndarray
    params: np.ndarray | None
    cfg: GraspConfig
    static: GraspConfig
    mesh: object
    n: int
    plans: WorldPlans

    @staticmethod
    def of(scene: Scene, object_size, seeds, cfg: GraspConfig, params=None) -> "Batch":
        """The batch of evaluate_grasp's arguments, cfg already resolved by its engine
        (engines.Engine.resolve). InputError naming a bad argument."""
        size = validate_sizes(object_size, shape=scene.shape)
        seed = validate_seeds(seeds, size.shape[0])
        params = validate_params(params, size.shape[0])
        scene = strategy_scene(scene, cfg.grasp_strategy)  # the hand mounted for the strategy
        mesh = local_mesh()
        dtype = np.dtype(jnp.zeros(()).dtype)
        return Batch(scene=scene, size=size, seed=seed, params=params, cfg=cfg,
                     static=cfg.static(), mesh=mesh,
                     n=bucket_size(size.shape[0], mesh_size(mesh)),
                     plans=WorldPlans(scene, size.astype(dtype), cfg, mesh, params))

    @property
    def b(self) -> int:
        """How many worlds (real rows)."""
        return int(self.size.shape[0])

    @property
    def dtype(self) -> np.dtype:
        """JAX's float dtype (float32 unless jax_enable_x64): the plans' and MJX's."""
        return np.dtype(jnp.zeros(()).dtype)

    def padded(self, rows: np.ndarray | None = None, n: int | None = None) -> np.ndarray:
        """Indices of `rows` (default: every world) padded to n rows (default: the batch's
        bucket) with repeats of real rows; a result's first len(rows) rows are the real ones."""
        rows = np.arange(self.b) if rows is None else np.asarray(rows)
        return rows[pad_index(rows.size, self.n if n is None else n)]
