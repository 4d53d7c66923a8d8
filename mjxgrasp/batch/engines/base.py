"""What an engine is: one class per engine (MJX-JAX, MJX-Warp, MuJoCo C) serving both paths.

evaluate_grasp: it resolves the config fields that depend on it, says whether it can run a
scene here, and simulates a Batch (batch/worlds.py) of planned worlds, force test included,
into one GraspResult. Every engine takes the same Batch (the worlds, their padding, the devices
and each distinct grasp's plan, planned once) and returns the same record: GraspResult's fields,
whose per-world verdicts come from sim/rollout.verdicts on every engine, and, when asked, the
replay inputs record_rollouts hands to a MuJoCo C replay.

evaluate_poses: it steps the open-loop schedules (grasp/schedule.py) of a PoseScene into a
sim.engines.Trace (the steps: sim/engines/), one group (run_poses) or every group of a call
(run_groups); its options (threads, batch size ...) come from a PoseConfig (of).
"""

from __future__ import annotations

from typing import ClassVar

from mjxgrasp.batch.result import GraspResult
from mjxgrasp.config import GraspConfig
from mjxgrasp.metrics import fc
from mjxgrasp.model.scene import Scene


class Engine:
    """name: the impl it runs ("jax", "warp", "c"). The defaults here are an engine's that
    runs every scene, everywhere, with the force test's layout "parallel", on the JAX device;
    run and run_poses are each engine's own."""

    name: ClassVar[str]

    @classmethod
    def of(cls, cfg) -> "Engine":
        """The engine with the options of a PoseConfig (cfg.impl this engine's)."""
        return cls()

    # ---- evaluate_grasp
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

    # ---- evaluate_poses
    @staticmethod
    def process_env() -> dict:
        """Environment a command line sets (unless set) before JAX starts."""
        return {}

    def device(self, info: dict | None) -> str:
        """What ran, for summary.json (info: the JAX device's kind and platform)."""
        return f"{info['device_kind']} ({info['platform']})" if info else "unknown"

    def check_poses(self, scene) -> None:
        """BackendError or SceneError if this engine cannot step PoseScene `scene` here."""
        return None

    def run_poses(self, scene, s, holds=None):
        """The Trace of schedule `s` on `scene`; holds(ref (7,), pose (7,)) -> bool: the check
        a direction stops at (None: MuJoCo C and Warp fc.holds's default limits, MJX no stop)."""
        raise NotImplementedError

    def run_groups(self, items, limits=(fc.TRANS, fc.ANGLE)) -> list:
        """The Trace of each (scene, schedule) of items; limits: the hold check's (m,
        degrees). Here group by group; an engine with one pool for all overrides it."""
        holds = lambda ref, p: bool(fc.holds(ref, p, *limits))  # noqa: E731
        return [self.run_poses(scene, s, holds) for scene, s in items]
