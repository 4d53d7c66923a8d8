"""evaluate_grasp: thousands of grasp attempts through compiled, vmapped stages (the plan of each
distinct grasp once, the simulation, the force test), or MuJoCo C under impl="c"."""

from __future__ import annotations

import dataclasses
import warnings

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.batch.plans import WorldPlans, plan_rows
from mjxgrasp.batch.result import GraspResult
from mjxgrasp.batch.sharding import local_mesh, mesh_size, place
from mjxgrasp.batching import bucket_size, cpu_chunk, pad_index
from mjxgrasp.batch.stages import (
    Ahead,
    compile_ahead,
    compiled_force_test,
    compiled_plan,
    compiled_simulation,
    plan_config,
    resolve_force_layout,
)
from mjxgrasp.config import DYNAMIC_FIELDS, GraspConfig
from mjxgrasp.errors import BackendError, ConfigError, InputError
from mjxgrasp.grasp.params import validate_params
from mjxgrasp.grasp.planner import strategy_scene
from mjxgrasp.metrics.failures import checks_of
from mjxgrasp.metrics.margin import fragile, verdict_margin
from mjxgrasp.model.scene import Scene, validate_sizes
from mjxgrasp.sim.force_test import fold_force_overflow
from mjxgrasp.sim.warp_backend import resolve_impl
from mjxgrasp.sim.world import contact_friction


def _run(scene: Scene, size: np.ndarray, seed: np.ndarray, cfg: GraspConfig, n: int,
         record_controls: bool = False, params: np.ndarray | None = None):
    """The compiled rollout on n >= B worlds (the B real ones, then repeats), spread over the
    local devices, in calls of batching.cpu_chunk worlds on the CPU; each distinct grasp of the
    batch is planned once (plans.WorldPlans). Returns the outputs of the B real worlds. params
    (B, P) or None."""
    mesh = local_mesh()
    dtype = np.dtype(jnp.zeros(()).dtype)
    b = size.shape[0]
    plans = WorldPlans(scene, size.astype(dtype), cfg, mesh, params)
    chunk = cpu_chunk() * mesh_size(mesh)
    if chunk and jax.default_backend() == "cpu" and n > chunk:
        calls = [(np.arange(i, min(i + chunk, b)), chunk) for i in range(0, b, chunk)]
    else:
        calls = [(np.arange(b), n)]
    outs = []
    for rows, k in calls:
        pad = rows[pad_index(rows.size, k)]  # padding repeats real rows; it is dropped below
        out = _stages(scene, size[pad], seed[pad], cfg, mesh, record_controls,
                      plans, pad, None if params is None else params[pad])
        outs.append(jax.tree_util.tree_map(lambda x: x[:rows.size], out) if k != rows.size
                    else out)
    if len(outs) == 1:
        return outs[0]
    return jax.tree_util.tree_map(lambda *xs: jnp.concatenate(xs), *outs)


def _stages(scene: Scene, size: np.ndarray, seed: np.ndarray, cfg: GraspConfig, mesh,
            record_controls: bool, plans: WorldPlans, rows: np.ndarray,
            params: np.ndarray | None = None):
    """The simulation and force test stages on every row of size (n, 3), n a bucket size, with
    the plans of the batch's worlds `rows` (n,); a first call's stages compile while the next
    is traced (stages.compile_ahead)."""
    dtype = np.dtype(jnp.zeros(()).dtype)
    size = size.astype(dtype)
    static, args = stage_inputs(size, seed, cfg, mesh)
    # On the CPU one program serves evaluate_grasp and record_rollouts: the recording costs
    # nothing next to a step there, and a second compile of the rollout costs minutes.
    record = record_controls or jax.default_backend() == "cpu"
    k = plans.call_rows
    ahead = (compile_ahead(scene, cfg, static, record, jax.ShapeDtypeStruct((k, 3), dtype),
                           args, _params_struct(k, params, dtype))
             if mesh is None and static.impl == "jax" else Ahead())
    ahead.wait("plan")
    planned = jax.tree_util.tree_map(lambda a: place(a, mesh, True), plans.of(rows))
    res, replay = _simulate(scene, static, record, args, planned, mesh, ahead)
    return (res, replay) if record_controls else res


def _params_struct(rows: int, params: np.ndarray | None, dtype):
    """ShapeDtypeStruct of one plan call's params rows, or None without params."""
    return None if params is None else jax.ShapeDtypeStruct((rows, params.shape[1]), dtype)


def stage_inputs(size: np.ndarray, seed: np.ndarray, cfg: GraspConfig, mesh=None):
    """(static config, simulation inputs) of a call on size (n, 3), seed (n,): cfg with impl and
    force_layout resolved and DYNAMIC_FIELDS at their defaults (the stages' compile key), and
    (size, seed, friction (3,), mass (), force_on ()) placed on mesh's devices."""
    dtype = np.dtype(jnp.zeros(()).dtype)
    static = resolve_force_layout(resolve_impl(cfg)).replace(
        **{f: getattr(GraspConfig, f) for f in DYNAMIC_FIELDS})
    args = (place(size.astype(dtype), mesh, True), place(seed.astype(np.uint32), mesh, True),
            place(contact_friction(cfg).astype(dtype), mesh, False),
            place(np.asarray(cfg.object_mass, dtype), mesh, False),
            place(np.asarray(static.force_test), mesh, False))
    return static, args


def _simulate(scene: Scene, static: GraspConfig, record: bool, args: tuple, planned, mesh,
              ahead: Ahead | None = None):
    """The compiled simulation stage on every world of args (stage_inputs: size (n, 3), seed
    (n,), friction (3,), mass (), force_on ()) with its plan (_plan), then (static.force_test)
    the compiled force test stage from the final states (force_layout "parallel"; under
    "sequential" the simulation ran it): (GraspResult, replay or None)."""
    size, seed, friction, mass, force_on = args
    ahead = Ahead() if ahead is None else ahead
    ahead.wait("simulation")
    out = compiled_simulation(scene, static.replace(force_test=False), record, mesh)(
        size, seed, planned, friction, mass, force_on)
    res, state = out[:2]
    if static.force_layout == "sequential":
        if not static.force_test:
            res = dataclasses.replace(res, force_margin=None, wrench_test_passed=None)
    elif static.force_test:
        ahead.wait("force_test")
        force = compiled_force_test(scene, static, mesh)(size, state, res.lift_passed, res.diverged,
                                                     friction, mass)
        res = _with_force_test(res, force)
    return res, (out[2] if record else None)


def _run_c(scene: Scene, size: np.ndarray, seed: np.ndarray, cfg: GraspConfig,
           record_controls: bool, params: np.ndarray | None = None):
    """impl="c": the compiled plan stage on the batch (padded to a bucket size, as MJX's), then
    the MuJoCo C rollout of every real world (sim/c_rollout.py): (GraspResult, replay or None)."""
    from mjxgrasp.sim import c_rollout  # noqa: PLC0415 (mujoco's C rollout: only when asked for)

    mesh = local_mesh()
    b = size.shape[0]
    dtype = np.dtype(jnp.zeros(()).dtype)
    pad = pad_index(b, bucket_size(b, mesh_size(mesh)))
    plans = WorldPlans(scene, size[pad].astype(dtype), cfg, mesh,
                       None if params is None else params[pad])
    rows = plan_rows(pad.size, mesh)  # worlds a chunk: the open-loop inputs' compiled shape
    extra = () if params is None else (_params_struct(plans.call_rows, params, dtype),)
    shapes = jax.eval_shape(compiled_plan(scene, plan_config(cfg), mesh, params is not None),
                            jax.ShapeDtypeStruct((plans.call_rows, 3), dtype), *extra)
    warm = c_rollout.warm_up(scene, cfg, shapes, b, rows)  # compiles while the plan does
    calls = ((ix, plans.of(ix)) for ix in np.arange(pad.size).reshape(-1, rows))
    fields, replay = c_rollout.simulate(scene, cfg, size[pad], seed[pad], b, calls,
                                        record_controls, warm)
    if not cfg.force_test:
        fields.update(force_margin=None, wrench_test_passed=None)
    return GraspResult(**fields), replay


def _with_force_test(res: GraspResult, force: dict) -> GraspResult:
    """res with the force test's fields; under impl="warp" a world whose test overflowed a
    buffer gets every verdict a diverged world gets (rollout.fold_force_overflow)."""
    fields = dict(force_margin=force["force_margin"], wrench_test_passed=force["wrench_test_passed"])
    if "force_overflow" not in force:
        return dataclasses.replace(res, **fields)
    out = {f.name: getattr(res, f.name) for f in dataclasses.fields(res)} | fields
    return GraspResult(**fold_force_overflow(out, force["force_overflow"]))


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
    cfg = resolve_force_layout(resolve_impl(cfg))
    checks_of(cfg)  # ConfigError for an unregistered check, before anything compiles
    if cfg.impl == "jax" and not scene.jax_contacts:
        raise BackendError(
            f"cfg.impl: MJX-JAX cannot collide the scene's {scene.object_shape} object with "
            "every hand geom (no cylinder-box function: the palm is a box); run it with "
            "impl='warp' (MuJoCo Warp, the `warp` extra; CPU or GPU), or grasp a capsule")
    size = validate_sizes(object_size, shape=scene.shape)
    seed = validate_seeds(seeds, size.shape[0])
    params = validate_params(params, size.shape[0])
    scene = strategy_scene(scene, cfg.grasp_strategy)  # the hand mounted for the strategy
    if cfg.impl == "c":
        res, replay = _run_c(scene, size, seed, cfg, record_controls, params)
    else:
        out = _run(scene, size, seed, cfg, bucket_size(size.shape[0], mesh_size(local_mesh())),
                   record_controls, params)
        res, replay = out if record_controls else (out, None)
    if not cfg.record_trajectory:
        res = dataclasses.replace(res, trajectory=None)
    _warn_overflow(res, cfg)
    return with_margins(res, cfg), replay


def with_margins(res: GraspResult, cfg: GraspConfig) -> GraspResult:
    """res with verdict_margin and fragile filled in (mjxgrasp.metrics.margin; cheap, not compiled)."""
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
