"""The compiled stages of evaluate_grasp: the plan (planner and IK), the simulation (approach,
close, lift, perturbation) and the force test, each jit-compiled apart and cached by the config
fields it reads, so that configs differing only elsewhere share a compile; compile_ahead
compiles a first call's stages while it traces the next. Under force_layout "sequential" (the
CPU's default) the force test runs in the simulation's own loop and has no stage of its own."""

from __future__ import annotations

import concurrent.futures
import functools

import jax
import jax.numpy as jnp

from mjxgrasp.batch.result import FLOAT_FIELDS, GraspResult
from mjxgrasp.batch.sharding import shard_rows
from mjxgrasp.config import GraspConfig
from mjxgrasp.grasp.plan import plan_and_solve
from mjxgrasp.metrics.wrench import DIRECTION_VECTORS
from mjxgrasp.model.scene import Scene
from mjxgrasp.sim.force_test import force_test_stage, holds_object
from mjxgrasp.sim.rollout import rollout
from mjxgrasp.sim.world import world_models
from mjxgrasp.xla import jit as _jit


# The only fields the grasp plan and its IK read (planner.plan_grasp, plan.plan_and_solve):
# the planning stage is compiled per these alone, so configs that differ in protocol, phases,
# force test or thresholds share it.
PLAN_FIELDS = ("squeeze", "max_overshoot", "pregrasp_clearance", "ik_iterations", "ik_tolerance",
               "grasp_strategy")


def plan_config(cfg: GraspConfig) -> GraspConfig:
    """The default config with cfg's PLAN_FIELDS: the static key of the planning stage."""
    return GraspConfig().replace(**{f: getattr(cfg, f) for f in PLAN_FIELDS})


@functools.lru_cache(maxsize=32)
def compiled_plan(scene: Scene, pcfg: GraspConfig, mesh=None, with_params: bool = False):
    """jit of size (n, 3) -> rollout.plan_and_solve of every world (plan, path, IK summary);
    with_params: of (size (n, 3), params (n, P)), each world's row of mjxgrasp.grasp.params
    (its own program: without params the plan reads the constants, as it always has).

    The plan and the IK are the larger part of the rollout's compile time and do not depend on
    the physics settings, so they are compiled apart from the simulation. The hand's kinematics
    do not depend on the object's size or mass: the unbatched model serves every world."""

    def run(size):
        return jax.vmap(lambda s: plan_and_solve(scene, scene.mjx_model, s, pcfg))(size)

    def run_params(size, params):
        return jax.vmap(lambda s, p: plan_and_solve(scene, scene.mjx_model, s, pcfg, p))(
            size, params)

    fn, n = (run_params, 2) if with_params else (run, 1)
    return _jit(fn if mesh is None else shard_rows(fn, mesh, n_batched=n, n_replicated=0))


@functools.lru_cache(maxsize=32)
def compiled_simulation(scene: Scene, cfg: GraspConfig, worlds, record_controls: bool = False,
                        mesh=None):
    """jit of the simulation stage on `worlds` (sim.world.JaxWorlds or WarpWorlds): (size, seed,
    planned, friction, mass, force_on) -> (GraspResult, final states[, replay]). cfg.force_test is not part of it: under
    cfg.force_layout="sequential" the force test runs in the rollout's loop where force_on (a
    traced () bool) says so, and the GraspResult has its fields; under "parallel" force_on is
    not read and compiled_force_test runs it from the final states."""
    sequential = cfg.force_layout == "sequential"

    def run(size, seed, planned, friction, mass, force_on):
        # The plan and IK came from the planning stage (MJX-JAX). Under impl="warp" every step
        # runs on an MJX-Warp model with the same friction and object fields; under shard_map,
        # size holds this device's worlds: one warp call (its own contact buffer) per device.
        n = size.shape[0]
        m, in_axes = world_models(scene, worlds, cfg, size, friction, mass)
        sim = worlds.sims(scene, cfg, n)

        def one(mw, s, k, p, w):
            return rollout(scene, mw, s, k, cfg, record_controls, planned=p, sim=sim(w),
                           force_on=force_on if sequential else None)

        out = jax.vmap(one, in_axes=(in_axes, 0, 0, 0, 0))(
            m, size, seed, planned, jnp.arange(n, dtype=jnp.int32))
        out.pop("judge_contacts")
        state = out.pop("final_state")
        if record_controls:
            replay = {k: out.pop(k) for k in ("qpos0", "ctrl", "force", "object_pos")}
        for f in FLOAT_FIELDS:  # nothing non-finite leaks out of a diverged world
            if f in out:
                out[f] = jnp.where(jnp.isfinite(out[f]), out[f], 0.0)
        res = GraspResult(**out)
        return (res, state, replay) if record_controls else (res, state)

    return _jit(run if mesh is None else shard_rows(run, mesh, n_batched=3, n_replicated=3))


@functools.lru_cache(maxsize=32)
def compiled_force_test(scene: Scene, cfg: GraspConfig, worlds, mesh=None):
    """jit of the force test stage on `worlds` (as compiled_simulation's): (size, final states,
    lift_passed, diverged, friction, mass) -> dict(force_margin (n, 6), wrench_test_passed
    (n,)[, force_overflow (n,)])."""

    def run(size, state, lift_passed, diverged, friction, mass):
        n = size.shape[0]
        m, in_axes = world_models(scene, worlds, cfg, size, friction, mass)
        sim = worlds.sims(scene, cfg, n)

        def one(mw, st, lp, dv, w):
            return force_test_stage(scene, cfg, mw, st, lp, dv, sim(w))

        def test():
            return jax.vmap(one, in_axes=(in_axes, 0, 0, 0, 0))(
                m, state, lift_passed, diverged, jnp.arange(n, dtype=jnp.int32))

        if worlds.skips_idle_force_test:
            # A world that is not holding its object gets margins 0 and a failed test without
            # stepping (force_test_stage); when no world of the batch holds one, skip the
            # stepping (on the CPU the test costs about twice the whole rollout).
            # (its outputs' shapes written out: jax.eval_shape(test) would trace the six-axis
            # stepping a second time)
            none = lambda: dict(  # noqa: E731
                force_margin=jnp.zeros((n, len(DIRECTION_VECTORS)), state["qpos"].dtype),
                wrench_test_passed=jnp.zeros((n,), bool))
            out = jax.lax.cond(jnp.any(holds_object(cfg, lift_passed, diverged)), test, none)
        else:
            out = test()
        out["force_margin"] = jnp.where(jnp.isfinite(out["force_margin"]), out["force_margin"], 0.0)
        return out

    return _jit(run if mesh is None else shard_rows(run, mesh, n_batched=4, n_replicated=2))


class Ahead:
    """Compiles of a call's stages under way (compile_ahead): wait(stage) before calling one."""

    def __init__(self, jobs: dict | None = None):
        self._jobs = dict(jobs or {})

    def wait(self, stage: str) -> None:
        """Block until `stage` ("plan", "simulation", "force_test") is compiled, if it was sent
        off; a compile error is raised here."""
        job = self._jobs.pop(stage, None)
        if job is not None:
            job.result()


_AHEAD_DONE: set = set()


def compile_ahead(scene: Scene, cfg: GraspConfig, static: GraspConfig, worlds, record: bool,
                  plan_size, sim_args: tuple, plan_params=None) -> Ahead:
    """Trace each stage of a first call on this thread while a worker thread compiles the one
    before it, so that tracing (Python) and XLA's compile (which releases the GIL) overlap: on a
    2-core CPU the plan's compile hides the simulation's tracing, the simulation's compile the
    force test's. The compiled programs land in the stages' jit caches, so the calls that follow
    neither trace nor compile again. One worker: XLA:CPU compiles one program at a time.

    cfg: the call's config; static: its static part (DYNAMIC_FIELDS at their defaults), which
    keys the force test and, with force_test off and `record`, the simulation; plan_size:
    ShapeDtypeStruct of the planning stage's argument (one call's rows); sim_args: the
    simulation's (size, seed, friction, mass, force_on), whose planned input is traced from the
    plan's outputs; plan_params: ShapeDtypeStruct of the plan's params rows (n, P), or None
    without params. Single device only (no mesh); a stage sent off before is not sent again."""
    avals = tuple(jax.ShapeDtypeStruct(a.shape, a.dtype) for a in sim_args)
    sim_cfg = static.replace(force_test=False)
    with_params = plan_params is not None
    plan_key = (scene, plan_config(cfg), plan_size) + ((plan_params,) if with_params else ())
    keys = {"plan": plan_key,
            "simulation": (scene, sim_cfg, worlds, record, avals)}
    parallel = static.force_test and static.force_layout == "parallel"
    if parallel:
        keys["force_test"] = (scene, static, worlds, avals)
    if all((stage, key) in _AHEAD_DONE for stage, key in keys.items()):
        return Ahead()
    if len(_AHEAD_DONE) > 256:  # bounded like the stages' caches (it holds their scenes)
        _AHEAD_DONE.clear()
    pool = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="mjxgrasp-compile")
    jobs = {}

    def send(stage, traced):
        if (stage, keys[stage]) not in _AHEAD_DONE:
            _AHEAD_DONE.add((stage, keys[stage]))
            jobs[stage] = pool.submit(traced.lower().compile)

    try:
        size, seed, friction, mass, force_on = sim_args
        plan = compiled_plan(scene, plan_config(cfg), None, with_params).trace(
            plan_size, *((plan_params,) if with_params else ()))
        send("plan", plan)
        n = size.shape[0]  # the plan runs in calls of plan_size's rows, concatenated
        planned = jax.tree_util.tree_map(
            lambda s: jax.ShapeDtypeStruct((n,) + s.shape[1:], s.dtype), plan.out_info)
        sim = compiled_simulation(scene, sim_cfg, worlds, record, None).trace(
            size, seed, planned, friction, mass, force_on)
        send("simulation", sim)
        if parallel:
            res, state = sim.out_info[:2]
            send("force_test", compiled_force_test(scene, static, worlds, None).trace(
                size, state, res.lift_passed, res.diverged, friction, mass))
    finally:
        pool.shutdown(wait=False)
    return Ahead(jobs)
