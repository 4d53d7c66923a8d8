"""evaluate_grasp: thousands of grasp attempts in one jit-compiled, vmapped MJX call."""

from __future__ import annotations

import dataclasses
import functools
import os
import warnings
from typing import Optional

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.config import GraspConfig
from mjxgrasp.errors import BackendError, ConfigError, InputError
from mjxgrasp.failures import checks_of
from mjxgrasp.margin import fragile, verdict_margin
from mjxgrasp.physics import physics_mj_model
from mjxgrasp.planner import strategy_scene
from mjxgrasp.rollout import (fold_force_overflow, force_test_stage, holds_object, plan_and_solve,
                              rollout)
from mjxgrasp.scene import Scene, batch_models, mjx_model_of, validate_sizes
from mjxgrasp.sharding import local_mesh, mesh_size, pad_index, place, round_up, shard_rows
from mjxgrasp.warp_backend import WarpSim, capacity, require_warp, resolve_impl, warp_model


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class GraspResult:
    """Per-rollout results; every field has leading dimension B (one row per world).

    | field                 | shape        | meaning                                                   |
    |-----------------------|--------------|-----------------------------------------------------------|
    | success               | (B,) bool    | the protocol's verdict (see GraspConfig.protocol); under   |
    |                       |              | "lift" physical: a missed IK tolerance alone does not fail |
    | reach_success         | (B, 5) bool  | fingertip within reach_threshold (0.1 m) of its target    |
    | ik_converged          | (B,) bool    | pre-grasp and contact-target IK met ik_tolerance          |
    | ik_residual           | (B,) float   | largest fingertip IK error of those solves, m             |
    | plan_usable           | (B,) bool    | every contact target within its pad radius (scene.        |
    |                       |              | pad_radius) of the IK's tip; False fails the grasp as "ik" |
    | contact_count         | (B,) int32   | hand-object contact points when the grasp is judged        |
    | contact_spread        | (B,) float   | max distance of a contact from their centroid, m           |
    | normal_sum_norm       | (B,) float   | norm of the sum of unit contact normals                    |
    | normal_sum_norm_force | (B,) float   | same, normals weighted by normal force / total force       |
    | grasp_valid           | (B,) bool    | Algorithm 1 (normal_weighting chooses unit or force)       |
    | perturbation_passed   | (B,) bool    | Algorithm 2: displacement <= max_displacement throughout   |
    | max_displacement      | (B,) float   | largest object displacement in the perturbation, m         |
    |                       |              | (relative to the hand under "lift", to the start on table) |
    | lift_passed           | (B,) bool    | object rose >= lift_height - max_lift_slip ("lift" only)   |
    | object_rise           | (B,) float   | object height gain from the judged grasp to perturbation, m |
    | diverged              | (B,) bool    | non-finite or runaway state; the rollout is a failure      |
    | first_valid_step      | (B,) int32   | first step with a valid Algorithm 1 grasp, -1 if none      |
    | q1                    | (B,) float   | Ferrari-Canny epsilon of the judged contacts (8-edge cones, |
    |                       |              | torque / (half box diagonal)), 0 without force closure     |
    | fingertip_error       | (B, 5) float | judged fingertip site to its planned contact target, m     |
    | fingertip_error_xyz   | (B, 5, 3)    | signed p_final - p_target, m                               |
    | total_movement        | (B, 5) float | fingertip path length over close + settle, m               |
    | movement_efficiency   | (B, 5) float | straight-line displacement / (path length + 1e-6)          |
    | failure               | (B,) int32   | first failed check, a code of mjxgrasp.FAILURE_CAUSES; 0 = |
    |                       |              | success                                                    |
    | hold_contacts         | (B,) int32   | fewest hand-object contacts in a step after the judged     |
    |                       |              | grasp (lift, hold, perturbation); 0: let go, caught again  |
    | verdict_margin        | (B,) float   | smallest normalised distance of a verdict quantity from    |
    |                       |              | its threshold, >= 0 for a success (mjxgrasp.margin)        |
    | fragile               | (B,) bool    | the verdict may flip in another engine or precision:       |
    |                       |              | |verdict_margin| < 0.1, or held after losing its grip      |
    | force_margin          | (B, 6) float | force held along +x -x +y -y +z -z (wrench.FORCE_DIRECTIONS) |
    |                       |              | before the object slipped, N (None without force_test;    |
    |                       |              | 0 under "lift" when the lift failed)                       |
    | wrench_test_passed    | (B,) bool    | every direction held force_required x m g (or None)        |
    | trajectory            | (B, T, 5, 3) | fingertip positions over close + settle, m (or None)       |
    | overflow              | (B,) bool    | impl="warp" only (None under "jax"): MJX-Warp's contact or |
    |                       |              | constraint buffers overflowed in this world (contacts were |
    |                       |              | dropped); it is also `diverged`. See GraspConfig.warp_*    |
    | peak_contacts         | (B,) int32   | impl="warp" only: most active contacts (every pair, table  |
    |                       |              | included) this world had in one step of the protocol       |
    | peak_rows             | (B,) int32   | impl="warp" only: most constraint rows in one step; with   |
    |                       |              | peak_contacts, what warp_contacts / warp_njmax must hold   |
    """

    success: jax.Array
    reach_success: jax.Array
    ik_converged: jax.Array
    ik_residual: jax.Array
    plan_usable: jax.Array
    contact_count: jax.Array
    contact_spread: jax.Array
    normal_sum_norm: jax.Array
    normal_sum_norm_force: jax.Array
    grasp_valid: jax.Array
    perturbation_passed: jax.Array
    max_displacement: jax.Array
    lift_passed: jax.Array
    object_rise: jax.Array
    diverged: jax.Array
    first_valid_step: jax.Array
    q1: jax.Array
    fingertip_error: jax.Array
    fingertip_error_xyz: jax.Array
    total_movement: jax.Array
    movement_efficiency: jax.Array
    failure: jax.Array
    hold_contacts: jax.Array
    verdict_margin: Optional[jax.Array] = None  # set by with_margins (outside the compiled rollout)
    fragile: Optional[jax.Array] = None
    force_margin: Optional[jax.Array] = None
    wrench_test_passed: Optional[jax.Array] = None
    trajectory: Optional[jax.Array] = None
    overflow: Optional[jax.Array] = None
    peak_contacts: Optional[jax.Array] = None
    peak_rows: Optional[jax.Array] = None

    def to_numpy(self) -> dict:
        """The fields as a dict of numpy arrays (trajectory omitted when not recorded)."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if v is not None:
                out[f.name] = np.asarray(v)
        return out


MJMINMU = 1e-5  # MuJoCo's smallest friction coefficient (mjMINMU in engine_core_constraint)

_FLOAT_FIELDS = ("ik_residual", "contact_spread", "normal_sum_norm", "normal_sum_norm_force",
                 "max_displacement", "object_rise", "q1", "fingertip_error", "fingertip_error_xyz",
                 "total_movement", "movement_efficiency", "force_margin")


def contact_friction(cfg: GraspConfig) -> np.ndarray:
    """(3,) the traced friction input of the simulation stage: sliding, torsional, rolling;
    -1 for a coefficient that scales with the sliding one (cfg's None)."""
    t, r = cfg.torsional_friction, cfg.rolling_friction
    return np.array([cfg.friction, -1.0 if t is None else t, -1.0 if r is None else r])


def _with_friction(scene: Scene, m, friction):
    """Friction of every hand geom and the object: `friction` is the sliding coefficient, or
    (3,) sliding, torsional (m), rolling (m) with -1 where a coefficient scales with the
    sliding one, keeping the MJCF's ratio (at friction 0 the contact is then frictionless: a
    cone with zero sliding but nonzero torsional friction is not a physical contact)."""
    c = jnp.reshape(jnp.asarray(friction), (-1,))
    slide = c[0]
    hand = np.array(friction_geoms(scene))
    base = m.geom_friction[hand]
    b0 = base[:, :1]
    scaled = base * (slide / jnp.where(b0 > 0, b0, 1.0))
    scaled = jnp.where(b0 > 0, scaled, base.at[:, 0].set(slide))
    for k in range(1, min(3, c.shape[0])):  # absolute torsional / rolling coefficients
        scaled = scaled.at[:, k].set(jnp.where(c[k] >= 0, c[k], scaled[:, k]))
    # MuJoCo C clamps contact friction to mjMINMU; MJX's elliptic cones divide by it (NaN at 0)
    scaled = jnp.maximum(scaled, MJMINMU)
    return m.replace(geom_friction=m.geom_friction.at[hand].set(scaled))


def friction_geoms(scene: Scene) -> list[int]:
    """Geoms whose friction GraspConfig.friction sets: every hand geom and the object."""
    return np.flatnonzero(scene.geom_finger >= 0).tolist() + [scene.object_geom]


# Fields that enter the compiled function as traced values, not as part of its static key,
# so that studies over friction and mass reuse one compilation.
_DYNAMIC_FIELDS = ("friction", "torsional_friction", "rolling_friction", "object_mass",
                   "record_trajectory")

# The only fields the grasp plan and its IK read (planner.plan_grasp, rollout.plan_and_solve):
# the planning stage is compiled per these alone, so configs that differ in protocol, phases,
# force test or thresholds share it.
PLAN_FIELDS = ("squeeze", "max_overshoot", "pregrasp_clearance", "ik_iterations", "ik_tolerance",
               "grasp_strategy")


def plan_config(cfg: GraspConfig) -> GraspConfig:
    """The default config with cfg's PLAN_FIELDS: the static key of the planning stage."""
    return GraspConfig().replace(**{f: getattr(cfg, f) for f in PLAN_FIELDS})


@functools.lru_cache(maxsize=32)
def _compiled_plan(scene: Scene, pcfg: GraspConfig, mesh=None):
    """jit of size (n, 3) -> rollout.plan_and_solve of every world (plan, path, IK summary).

    The plan and the IK are the larger part of the rollout's compile time and do not depend on
    the physics settings, so they are compiled apart from the simulation. The hand's kinematics
    do not depend on the object's size or mass: the unbatched model serves every world."""

    def run(size):
        return jax.vmap(lambda s: plan_and_solve(scene, scene.mjx_model, s, pcfg))(size)

    return jax.jit(run if mesh is None else shard_rows(run, mesh, n_batched=1, n_replicated=0))


@functools.lru_cache(maxsize=8)
def jax_model(scene: Scene, physics: str = "paper"):
    """The scene's MJX-JAX model under physics profile `physics` (scene.mjx_model for "paper")."""
    if physics == "paper":
        return scene.mjx_model
    with jax.ensure_compile_time_eval():
        return mjx_model_of(physics_mj_model(scene, physics), scene.object_geom)[0]


def _world_models(scene: Scene, cfg: GraspConfig, size, friction, mass):
    """Every world's model (MJX-JAX or MJX-Warp as cfg.impl says) with its object size, mass
    and the contact friction; returns (models, in_axes) as batch_models does."""
    model = jax_model(scene, cfg.physics) if cfg.impl == "jax" else warp_model(scene, cfg.physics)
    return batch_models(scene, size, mass, cfg.mass_policy,
                        m=_with_friction(scene, model, friction))


def _sim(scene: Scene, cfg: GraspConfig, n: int):
    """None under impl="jax"; under "warp" a function of the world index that gives that
    world's WarpSim (one MJX-Warp call over the n worlds of this device)."""
    if cfg.impl == "jax":
        return None
    cap = capacity(scene, n, cfg.warp_contacts, cfg.warp_njmax)
    return lambda w: WarpSim(w, cap)


@functools.lru_cache(maxsize=32)
def _compiled(scene: Scene, cfg: GraspConfig, record_controls: bool = False, mesh=None):
    """jit of the simulation stage: (size, seed, planned, friction, mass) -> (GraspResult without
    the force test's fields, final states[, replay]). cfg.force_test is not part of it."""
    if cfg.impl == "warp":
        require_warp("GraspConfig.impl")

    def run(size, seed, planned, friction, mass):
        # The plan and IK came from the planning stage (MJX-JAX). Under impl="warp" every step
        # runs on an MJX-Warp model with the same friction and object fields; under shard_map,
        # size holds this device's worlds: one warp call (its own contact buffer) per device.
        n = size.shape[0]
        m, in_axes = _world_models(scene, cfg, size, friction, mass)
        sim = _sim(scene, cfg, n)

        def one(mw, s, k, p, w):
            return rollout(scene, mw, s, k, cfg, record_controls, planned=p,
                           sim=None if sim is None else sim(w))

        out = jax.vmap(one, in_axes=(in_axes, 0, 0, 0, 0))(
            m, size, seed, planned, jnp.arange(n, dtype=jnp.int32))
        out.pop("judge_contacts")
        state = out.pop("final_state")
        if record_controls:
            replay = {k: out.pop(k) for k in ("qpos0", "ctrl", "force", "object_pos")}
        for f in _FLOAT_FIELDS:  # nothing non-finite leaks out of a diverged world
            if f in out:
                out[f] = jnp.where(jnp.isfinite(out[f]), out[f], 0.0)
        res = GraspResult(**out)
        return (res, state, replay) if record_controls else (res, state)

    return jax.jit(run if mesh is None else shard_rows(run, mesh, n_batched=3, n_replicated=2))


@functools.lru_cache(maxsize=32)
def _compiled_force(scene: Scene, cfg: GraspConfig, mesh=None):
    """jit of the force test stage: (size, final states, lift_passed, diverged, friction, mass)
    -> dict(force_margin (n, 6), wrench_test_passed (n,)[, force_overflow (n,)])."""

    def run(size, state, lift_passed, diverged, friction, mass):
        n = size.shape[0]
        m, in_axes = _world_models(scene, cfg, size, friction, mass)
        sim = _sim(scene, cfg, n)

        def one(mw, st, lp, dv, w):
            return force_test_stage(scene, cfg, mw, st, lp, dv,
                                    None if sim is None else sim(w))

        def test():
            return jax.vmap(one, in_axes=(in_axes, 0, 0, 0, 0))(
                m, state, lift_passed, diverged, jnp.arange(n, dtype=jnp.int32))

        if cfg.impl == "jax":
            # A world that is not holding its object gets margins 0 and a failed test without
            # stepping (force_test_stage); when no world of the batch holds one, skip the
            # stepping (on the CPU the test costs about twice the whole rollout).
            none = lambda: jax.tree_util.tree_map(  # noqa: E731
                lambda x: jnp.zeros(x.shape, x.dtype), jax.eval_shape(test))
            out = jax.lax.cond(jnp.any(holds_object(cfg, lift_passed, diverged)), test, none)
        else:
            out = test()
        out["force_margin"] = jnp.where(jnp.isfinite(out["force_margin"]), out["force_margin"], 0.0)
        return out

    return jax.jit(run if mesh is None else shard_rows(run, mesh, n_batched=4, n_replicated=2))


def _plan(scene: Scene, size: np.ndarray, cfg: GraspConfig, mesh):
    """plan_and_solve of every row of size (n, 3) (n a multiple of the device count), in calls
    of at most _plan_chunk() worlds per device so that one compiled shape serves every larger
    batch. Each call takes the next rows of every device's block, so the result keeps the
    block layout that the simulation stage is split by."""
    fn = _compiled_plan(scene, plan_config(cfg), mesh)
    n_dev = mesh_size(mesh)
    per = size.shape[0] // n_dev
    c = _plan_chunk()
    if per <= c or per % c:
        return fn(place(size, mesh, True))
    blocks = np.arange(size.shape[0]).reshape(n_dev, per)
    idx = [blocks[:, i:i + c].ravel() for i in range(0, per, c)]
    outs = [fn(place(size[ix], mesh, True)) for ix in idx]
    order = np.argsort(np.concatenate(idx))
    return jax.tree_util.tree_map(lambda *xs: jnp.concatenate(xs)[order], *outs)


def _plan_chunk() -> int:
    """Worlds per device in one call of the planning stage: 4096 (8 on the CPU backend)."""
    return 8 if jax.default_backend() == "cpu" else 4096


def _run(scene: Scene, size: np.ndarray, seed: np.ndarray, cfg: GraspConfig, n: int,
         record_controls: bool = False):
    """The compiled rollout on n >= B worlds (the B real ones, then repeats), spread over the
    local devices; returns the outputs of the B real worlds."""
    mesh = local_mesh()
    n_dev = mesh_size(mesh)
    chunk = _cpu_chunk() * n_dev
    if chunk and jax.default_backend() == "cpu" and n > chunk:
        outs = [_run(scene, size[i:i + chunk], seed[i:i + chunk], cfg, chunk, record_controls)
                for i in range(0, size.shape[0], chunk)]
        return jax.tree_util.tree_map(lambda *xs: jnp.concatenate(xs), *outs)
    dtype = np.dtype(jnp.zeros(()).dtype)
    b = size.shape[0]
    pad = pad_index(b, n)  # padding repeats real rows; it is dropped below
    size_n = size[pad].astype(dtype)
    out = _simulate(scene, size_n, seed[pad], _plan(scene, size_n, cfg, mesh), cfg, mesh,
                    record_controls)
    return jax.tree_util.tree_map(lambda x: x[:b], out) if n != b else out


def _simulate(scene: Scene, size: np.ndarray, seed: np.ndarray, planned, cfg: GraspConfig,
              mesh, record_controls: bool = False):
    """The compiled simulation stage on every row of size (n, 3) with its plan (_plan), then
    (cfg.force_test) the compiled force test stage from the final states."""
    dtype = np.dtype(jnp.zeros(()).dtype)
    static = resolve_impl(cfg).replace(**{f: getattr(GraspConfig, f) for f in _DYNAMIC_FIELDS})
    size = place(np.asarray(size, dtype), mesh, True)
    friction = place(contact_friction(cfg).astype(dtype), mesh, False)
    mass = place(np.asarray(cfg.object_mass, dtype), mesh, False)
    # On the CPU one program serves evaluate_grasp and record_rollouts: the recording costs
    # nothing next to a step there, and a second compile of the rollout costs minutes.
    record = record_controls or jax.default_backend() == "cpu"
    out = _compiled(scene, static.replace(force_test=False), record, mesh)(
        size, place(np.asarray(seed).astype(np.uint32), mesh, True), planned, friction, mass)
    res, state = out[:2]
    if cfg.force_test:
        force = _compiled_force(scene, static, mesh)(size, state, res.lift_passed, res.diverged,
                                                     friction, mass)
        res = _with_force_test(res, force)
    return (res, out[2]) if record_controls else res


def _with_force_test(res: GraspResult, force: dict) -> GraspResult:
    """res with the force test's fields; under impl="warp" a world whose test overflowed a
    buffer gets every verdict a diverged world gets (rollout.fold_force_overflow)."""
    fields = dict(force_margin=force["force_margin"], wrench_test_passed=force["wrench_test_passed"])
    if "force_overflow" not in force:
        return dataclasses.replace(res, **fields)
    out = {f.name: getattr(res, f.name) for f in dataclasses.fields(res)} | fields
    return GraspResult(**fold_force_overflow(out, force["force_overflow"]))


def _cpu_chunk() -> int:
    """Worlds per device and call on the CPU backend (MJXGRASP_CPU_CHUNK, default 8; 0: no limit).

    With jax 0.10.2 on a 2-core CPU, executing the compiled rollout for 16 or more worlds per
    call hung for good right after the compile (every thread in a futex wait; single-threaded
    Eigen did not help), while 8 worlds never did; so larger CPU batches run as several calls
    of 8, which costs nothing on a CPU (the worlds run one after another anyway)."""
    return int(os.environ.get("MJXGRASP_CPU_CHUNK", "8"))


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


def evaluate_grasp(scene: Scene, object_size, seeds, cfg: GraspConfig | None = None) -> GraspResult:
    """Simulate one grasp attempt per (object size, seed) pair, all worlds in one MJX call.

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
    Returns:
      GraspResult with leading dimension B.
    """
    res, _ = _evaluate(scene, object_size, seeds, cfg)
    return res


def _evaluate(scene: Scene, object_size, seeds, cfg: GraspConfig | None,
              record_controls: bool = False):
    """evaluate_grasp's checks and run, with (record_controls) the recording for a C replay:
    (GraspResult with margins, replay dict of arrays or None)."""
    cfg = GraspConfig() if cfg is None else cfg
    if not isinstance(cfg, GraspConfig):
        raise ConfigError(f"cfg must be a GraspConfig, got {type(cfg).__name__}")
    cfg = resolve_impl(cfg)
    checks_of(cfg)  # ConfigError for an unregistered check, before anything compiles
    if cfg.impl == "jax" and not scene.jax_contacts:
        raise BackendError(
            f"cfg.impl: MJX-JAX cannot collide the scene's {scene.object_shape} object with "
            "every hand geom (no cylinder-box function: the palm is a box); run it with "
            "impl='warp' (MuJoCo Warp, the `warp` extra; CPU or GPU), or grasp a capsule")
    size = validate_sizes(object_size, shape=scene.shape)
    seed = validate_seeds(seeds, size.shape[0])
    scene = strategy_scene(scene, cfg.grasp_strategy)  # the hand mounted for the strategy
    out = _run(scene, size, seed, cfg, bucket_size(size.shape[0], mesh_size(local_mesh())),
               record_controls)
    res, replay = out if record_controls else (out, None)
    if not cfg.record_trajectory:
        res = dataclasses.replace(res, trajectory=None)
    _warn_overflow(res, cfg)
    return with_margins(res, cfg), replay


def with_margins(res: GraspResult, cfg: GraspConfig) -> GraspResult:
    """res with verdict_margin and fragile filled in (mjxgrasp.margin; cheap, not compiled)."""
    margin = verdict_margin(res, cfg)
    return dataclasses.replace(res, verdict_margin=margin, fragile=fragile(res, cfg, margin))


def _warn_overflow(res: GraspResult, cfg: GraspConfig) -> None:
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
            RuntimeWarning, stacklevel=3)


def bucket_size(b: int, n_devices: int = 1) -> int:
    """Batch size actually compiled for b worlds split evenly over n_devices: each device gets
    a power of two >= 8 worlds, or a multiple of 4096.

    Padding to a few bucket sizes keeps recompilation rare when callers vary B. Bucketing per
    device keeps each device's program one that a single device also runs: a world's result
    depends on its (size, seed) and on that per-device batch shape (XLA's float rounding), not on
    how many devices there are.
    """
    per = -(-b // n_devices)
    per = max(8, 1 << (per - 1).bit_length()) if per <= 4096 else round_up(per, 4096)
    return per * n_devices


def record_rollouts(scene: Scene, object_size, seeds, cfg: GraspConfig | None = None, *,
                    force_test: bool = False):
    """evaluate_grasp plus what a MuJoCo C replay needs (benchmarks, cross-checks, pictures).

    Returns (GraspResult, dict(qpos0 (B, nq), ctrl (B, T, nu), force (B, T, 3), object_pos
    (B, T, 3))): the initial state, the control applied at each of the T steps, the force on the
    object's centre of mass (xfrc_applied of the object body) and the object's position after
    each step, as numpy arrays. The force test is not part of the recording; it runs (its own
    compiled stage, after the recorded rollout) only with force_test=True and cfg.force_test,
    so that the result is evaluate_grasp's whole result (the sweep records this way when it
    draws pictures: one compile serves both).
    """
    cfg = GraspConfig() if cfg is None else cfg
    if isinstance(cfg, GraspConfig) and not force_test:
        cfg = cfg.replace(force_test=False)
    res, replay = _evaluate(scene, object_size, seeds, cfg, record_controls=True)
    return res, {k: np.asarray(v) for k, v in replay.items()}
