"""What an engine of evaluate_grasp is: it resolves the config fields that depend on it, says
whether it can run a scene here, and simulates a Batch (batch/worlds.py) of planned worlds,
force test included, into one GraspResult.

Every engine takes the same Batch (the worlds, their padding, the devices and each distinct
grasp's plan, planned once) and returns the same record: GraspResult's fields, whose per-world
verdicts come from sim/rollout.verdicts on every engine, and, when asked, the replay inputs
record_rollouts hands to a MuJoCo C replay.
"""

from __future__ import annotations

from mjxgrasp.batch.result import GraspResult
from mjxgrasp.config import GraspConfig
from mjxgrasp.model.scene import Scene


class GraspEngine:
    """name: the impl it runs ("jax", "warp", "c"). The defaults here are an engine's that
    runs every scene, everywhere, with the force test's layout "parallel"; run is each
    engine's own."""

    name: str

    def resolve(self, cfg: GraspConfig) -> GraspConfig:
        """cfg (impl this engine's) with force_layout "auto" replaced by the layout it runs;
        ConfigError for a layout it cannot run."""
        return cfg if cfg.force_layout != "auto" else cfg.replace(force_layout="parallel")

    def require(self, name: str = "GraspConfig.impl") -> None:
        """BackendError (naming `name`) if this engine cannot run here at all (a missing
        package)."""
        return None

    def check(self, scene: Scene, cfg: GraspConfig) -> None:
        """BackendError if this engine cannot simulate `scene` under `cfg` here (require's
        reasons, a collision it does not implement)."""
        self.require()

    def note(self) -> str | None:
        """One line for a study's log about this engine on this machine, or None."""
        return None

    def run(self, batch, record: bool) -> tuple[GraspResult, dict | None]:
        """Simulate every world of `batch` (worlds.Batch): (GraspResult of the B worlds, the
        replay inputs (qpos0, ctrl, force, object_pos) when `record`, else None)."""
        raise NotImplementedError
