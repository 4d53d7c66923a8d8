"""The MJX engines: MJX-JAX (impl "jax") and MJX-Warp (impl "warp").

evaluate_grasp: a batch runs as compiled calls of the simulation stage (batch/stages.py:
approach, close, lift, perturbation; under force_layout "sequential" the force test as steps of
the same loop) and, under "parallel", of the force test stage from the final states. On the CPU
backend a batch larger than batching.cpu_chunk() worlds per device runs as calls of that many,
the last padded with repeats of real rows; each call takes its worlds' plans from the Batch.
The two engines differ in the worlds they step (sim.world.JaxWorlds or WarpWorlds), the force
layouts they run and what they refuse.

evaluate_poses: MJX-JAX steps each (object, scale) group's schedules compiled
(sim/engines/mjx.py); impl "warp" steps every group of a call on one union model with MuJoCo
Warp (sim/engines/warp.py), or, per_group, each group through MJX-Warp (the reference).
"""

from __future__ import annotations

import dataclasses
import warnings
from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.batch.engines.base import Engine
from mjxgrasp.batch.result import GraspResult
from mjxgrasp.batch.sharding import mesh_size, place
from mjxgrasp.batch.stages import Ahead, compile_ahead, compiled_force_test, compiled_simulation
from mjxgrasp.batch.worlds import Batch
from mjxgrasp.batching import cpu_chunk
from mjxgrasp.config import Checks, GraspConfig
from mjxgrasp.errors import BackendError, ConfigError
from mjxgrasp.metrics import fc
from mjxgrasp.model.scene import Scene
from mjxgrasp.sim.engines import mjx as mjx_steps
from mjxgrasp.sim.engines import warp as warp_steps
from mjxgrasp.sim.force_test import fold_force_overflow
from mjxgrasp.sim.warp_backend import require_warp
from mjxgrasp.sim.world import JaxWorlds, WarpWorlds, contact_friction


class MjxEngine(Engine):
    """evaluate_grasp's compiled stages on `worlds` (JaxWorlds or WarpWorlds)."""

    worlds: ClassVar = None
    compiles_ahead: ClassVar[bool] = False  # compile a first call's stages while tracing the next

    @classmethod
    def of(cls, cfg) -> "MjxEngine":
        return cls(batch_size=cfg.batch_size)

    def run(self, batch: Batch, record: bool) -> tuple[GraspResult, dict | None]:
        chunk = cpu_chunk() * mesh_size(batch.mesh)
        b, n = batch.b, batch.n
        if chunk and jax.default_backend() == "cpu" and n > chunk:
            calls = [(np.arange(i, min(i + chunk, b)), chunk) for i in range(0, b, chunk)]
        else:
            calls = [(np.arange(b), n)]
        outs = []
        for rows, k in calls:
            out = self._stages(batch, batch.padded(rows, k), record)
            # padding repeats real rows: it is dropped here
            outs.append(jax.tree_util.tree_map(lambda x: x[:rows.size], out)
                        if k != rows.size else out)
        out = outs[0] if len(outs) == 1 else jax.tree_util.tree_map(
            lambda *xs: jnp.concatenate(xs), *outs)
        return out if record else (out, None)

    def _stages(self, batch: Batch, rows: np.ndarray, record: bool):
        """The simulation and force test stages on worlds `rows` (n,), n a bucket size (the
        real ones, then repeats); a first call's stages compile while the next is traced
        (stages.compile_ahead). Returns (GraspResult, replay) if record, else GraspResult."""
        scene, static, mesh = batch.scene, batch.static, batch.mesh
        args = self.stage_inputs(batch, rows)
        # On the CPU one program serves evaluate_grasp and record_rollouts: the recording costs
        # nothing next to a step there, and a second compile of the rollout costs minutes.
        recorded = record or jax.default_backend() == "cpu"
        ahead = Ahead()
        if mesh is None and self.compiles_ahead:
            k = batch.plans.call_rows
            dtype = batch.dtype
            params = (None if batch.params is None
                      else jax.ShapeDtypeStruct((k, batch.params.shape[1]), dtype))
            ahead = compile_ahead(scene, batch.cfg, static, self.worlds, recorded,
                                  jax.ShapeDtypeStruct((k, 3), dtype), args, params)
        ahead.wait("plan")
        planned = jax.tree_util.tree_map(lambda a: place(a, mesh, True), batch.plans.of(rows))
        res, replay = self.simulate(batch, args, planned, recorded, ahead)
        return (res, replay) if record else res

    def stage_inputs(self, batch: Batch, rows: np.ndarray) -> tuple:
        """The simulation inputs of worlds `rows`: (size (n, 3), seed (n,) uint32, friction (3,),
        mass (), force_on ()) placed on the batch's devices."""
        cfg, mesh = batch.cfg, batch.mesh
        dtype = batch.dtype
        return (place(batch.size[rows].astype(dtype), mesh, True),
                place(batch.seed[rows].astype(np.uint32), mesh, True),
                place(contact_friction(cfg).astype(dtype), mesh, False),
                place(np.asarray(cfg.object_mass, dtype), mesh, False),
                place(np.asarray(batch.static.force_test), mesh, False))

    def simulate(self, batch: Batch, args: tuple, planned, record: bool,
                 ahead: Ahead | None = None):
        """The compiled simulation stage on the worlds of args (stage_inputs) with their plans,
        then (static.force_test, force_layout "parallel") the compiled force test stage from
        the final states (under "sequential" the simulation ran it): (GraspResult, replay or
        None)."""
        scene, static, mesh = batch.scene, batch.static, batch.mesh
        size, seed, friction, mass, force_on = args
        ahead = Ahead() if ahead is None else ahead
        ahead.wait("simulation")
        out = compiled_simulation(scene, static.replace(force_test=False), self.worlds, record,
                                  mesh)(size, seed, planned, friction, mass, force_on)
        res, state = out[:2]
        if static.force_layout == "sequential":
            if not static.force_test:
                res = dataclasses.replace(res, force_margin=None, wrench_test_passed=None)
        elif static.force_test:
            ahead.wait("force_test")
            force = compiled_force_test(scene, static, self.worlds, mesh)(
                size, state, res.lift_passed, res.diverged, friction, mass)
            res = _with_force_test(res, force)
        return res, (out[2] if record else None)


@dataclasses.dataclass
class JaxEngine(MjxEngine):
    """impl="jax": MJX-JAX, each world its own Data; on the CPU the force test runs as steps of
    the rollout's loop (one compile fewer, which costs more there than the test's parallel
    copies gain). evaluate_poses: batch_size: most worlds per call."""

    batch_size: int = 256
    name: ClassVar[str] = "jax"
    worlds: ClassVar = JaxWorlds()
    compiles_ahead: ClassVar[bool] = True

    def __post_init__(self):
        Checks("JaxEngine").integer("batch_size", self.batch_size, 1, 1 << 20)

    def resolve(self, cfg: GraspConfig) -> GraspConfig:
        if cfg.force_layout != "auto":
            return cfg
        seq = jax.default_backend() == "cpu"
        return cfg.replace(force_layout="sequential" if seq else "parallel")

    def check(self, scene: Scene, cfg: GraspConfig) -> None:
        if not scene.jax_contacts:
            raise BackendError(
                f"cfg.impl: MJX-JAX cannot collide the scene's {scene.object_shape} object "
                "with every hand geom (no cylinder-box function: the palm is a box); run it "
                "with impl='warp' (MuJoCo Warp, the `warp` extra; CPU or GPU), impl='c', or "
                "grasp a capsule")

    def note(self) -> str | None:
        if jax.default_backend() != "cpu":
            return None
        return ("note: MJX-JAX on the CPU (no GPU here); impl 'c' (--impl c: MuJoCo C, the same "
                "closed-loop rollout on every CPU thread) runs 10-25 times faster on a 2-core CPU "
                "(docs/performance.md)")

    def check_poses(self, scene) -> None:
        mjx_steps.prepare(scene, mjx_steps.JAX)

    def run_poses(self, scene, s, holds=None):
        return mjx_steps.run(scene, s, mjx_steps.JAX, self.batch_size, holds=holds)


@dataclasses.dataclass
class WarpEngine(MjxEngine):
    """impl="warp": MJX-Warp, the worlds of a device in one call (sim/warp_backend.py); a world
    whose contacts overflowed a buffer is flagged (GraspResult.overflow) and diverged.
    evaluate_poses: batch_size: worlds per launch; contacts, njmax: the approach's contact
    slots and constraint rows per world (0: sim/engines/warp.py's START_CONTACTS and
    warp_backend.rows_needed; the hold's follow the approach's use); usage: what the last
    run_groups used. per_group: each group through MJX-Warp instead (the reference: contacts,
    njmax its fixed buffers per world, 0: warp_backend.pair_capacity; a world that overflows
    them is diverged)."""

    batch_size: int = 4096
    contacts: int = 0
    njmax: int = 0
    per_group: bool = False
    name: ClassVar[str] = "warp"
    worlds: ClassVar = WarpWorlds()

    def __post_init__(self):
        check = Checks("WarpEngine")
        check.integer("batch_size", self.batch_size, 1, 1 << 20)
        check.integer("contacts", self.contacts, 0, 100_000)
        check.integer("njmax", self.njmax, 0, 1_000_000)
        self.usage: dict = {}
        self._batches: dict = {}  # sim/engines/warp.py's, kept between calls

    @classmethod
    def of(cls, cfg) -> "WarpEngine":
        return cls(batch_size=cfg.batch_size, contacts=cfg.warp_contacts, njmax=cfg.warp_njmax)

    def resolve(self, cfg: GraspConfig) -> GraspConfig:
        if cfg.force_layout == "sequential":
            raise ConfigError("GraspConfig.force_layout='sequential' runs on impl='jax' only; "
                              f"impl resolved to 'warp' ({jax.default_backend()} backend)")
        return super().resolve(cfg)

    def require(self, name: str = "GraspConfig.impl") -> None:
        require_warp(name)

    def run(self, batch: Batch, record: bool) -> tuple[GraspResult, dict | None]:
        res, replay = super().run(batch, record)
        warn_overflow(res, batch.cfg, stacklevel=4)  # at evaluate_grasp's caller's call
        return res, replay

    @staticmethod
    def process_env() -> dict:
        """XLA must not reserve 75% of the GPU's memory, which MuJoCo Warp allocates itself."""
        return {"XLA_PYTHON_CLIENT_PREALLOCATE": "false"}

    def device(self, info: dict | None) -> str:
        return super().device(info) if self.per_group else warp_steps.device()

    def check_poses(self, scene) -> None:
        if self.per_group:
            mjx_steps.prepare(scene, mjx_steps.WARP, self.contacts, self.njmax)
        else:
            warp_steps.check(scene)

    def run_poses(self, scene, s, holds=None, limits=(fc.TRANS, fc.ANGLE)):
        """limits: the check's (m, degrees) where holds is None (MuJoCo Warp)."""
        if self.per_group:
            return mjx_steps.run(scene, s, mjx_steps.WARP, self.batch_size, self.contacts,
                                 self.njmax, holds)
        return self.run_groups([(scene, s)], limits, holds)[0]

    def run_groups(self, items, limits=(fc.TRANS, fc.ANGLE), holds=None) -> list:
        """Every world of all the groups on one union model (holds, where given, replaces the
        limits' check); per_group: group by group."""
        if self.per_group:
            return super().run_groups(items, limits)
        traces, usage = warp_steps.run_groups(
            items, limits, holds, batch_size=self.batch_size, contacts=self.contacts,
            njmax=self.njmax, cache=self._batches)
        self.usage = usage or self.usage
        return traces


def _with_force_test(res: GraspResult, force: dict) -> GraspResult:
    """res with the force test's fields; under impl="warp" a world whose test overflowed a
    buffer gets every verdict a diverged world gets (force_test.fold_force_overflow)."""
    fields = dict(force_margin=force["force_margin"], wrench_test_passed=force["wrench_test_passed"])
    if "force_overflow" not in force:
        return dataclasses.replace(res, **fields)
    out = {f.name: getattr(res, f.name) for f in dataclasses.fields(res)} | fields
    return GraspResult(**fold_force_overflow(out, force["force_overflow"]))


def warn_overflow(res: GraspResult, cfg: GraspConfig, stacklevel: int = 2) -> None:
    """A RuntimeWarning when MJX-Warp buffers overflowed in some world (impl="warp")."""
    if res.overflow is None:
        return
    k = int(np.count_nonzero(np.asarray(res.overflow)))
    if k:
        warnings.warn(
            f"impl='warp': {k} of {res.overflow.shape[0]} rollouts overflowed MJX-Warp's contact "
            f"or constraint buffers (GraspConfig.warp_contacts={cfg.warp_contacts}, "
            f"warp_njmax={cfg.warp_njmax}; 0 = the model's full capacity: 38 and 252); they are reported "
            "as diverged (GraspResult.overflow). Raise those settings.",
            RuntimeWarning, stacklevel=stacklevel + 1)
