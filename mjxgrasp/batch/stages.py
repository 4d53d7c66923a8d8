"""The compiled stages of evaluate_grasp: the plan (planner and IK), the simulation (approach,
close, lift, perturbation) and the force test, each jit-compiled apart and cached by the config
fields it reads, so that configs differing only elsewhere share a compile."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from mjxgrasp.batch.result import FLOAT_FIELDS, GraspResult
from mjxgrasp.batch.sharding import shard_rows
from mjxgrasp.config import GraspConfig
from mjxgrasp.grasp.plan import plan_and_solve
from mjxgrasp.model.scene import Scene
from mjxgrasp.sim.force_test import force_test_stage, holds_object
from mjxgrasp.sim.rollout import rollout
from mjxgrasp.sim.warp_backend import require_warp
from mjxgrasp.sim.world import world_models, world_sims

# Fields that enter the compiled function as traced values, not as part of its static key,
# so that studies over friction and mass reuse one compilation.
DYNAMIC_FIELDS = ("friction", "torsional_friction", "rolling_friction", "object_mass",
                   "record_trajectory")


# The only fields the grasp plan and its IK read (planner.plan_grasp, plan.plan_and_solve):
# the planning stage is compiled per these alone, so configs that differ in protocol, phases,
# force test or thresholds share it.
PLAN_FIELDS = ("squeeze", "max_overshoot", "pregrasp_clearance", "ik_iterations", "ik_tolerance",
               "grasp_strategy")


def plan_config(cfg: GraspConfig) -> GraspConfig:
    """The default config with cfg's PLAN_FIELDS: the static key of the planning stage."""
    return GraspConfig().replace(**{f: getattr(cfg, f) for f in PLAN_FIELDS})


@functools.lru_cache(maxsize=32)
def compiled_plan(scene: Scene, pcfg: GraspConfig, mesh=None):
    """jit of size (n, 3) -> rollout.plan_and_solve of every world (plan, path, IK summary).

    The plan and the IK are the larger part of the rollout's compile time and do not depend on
    the physics settings, so they are compiled apart from the simulation. The hand's kinematics
    do not depend on the object's size or mass: the unbatched model serves every world."""

    def run(size):
        return jax.vmap(lambda s: plan_and_solve(scene, scene.mjx_model, s, pcfg))(size)

    return jax.jit(run if mesh is None else shard_rows(run, mesh, n_batched=1, n_replicated=0))


@functools.lru_cache(maxsize=32)
def compiled_simulation(scene: Scene, cfg: GraspConfig, record_controls: bool = False, mesh=None):
    """jit of the simulation stage: (size, seed, planned, friction, mass) -> (GraspResult without
    the force test's fields, final states[, replay]). cfg.force_test is not part of it."""
    if cfg.impl == "warp":
        require_warp("GraspConfig.impl")

    def run(size, seed, planned, friction, mass):
        # The plan and IK came from the planning stage (MJX-JAX). Under impl="warp" every step
        # runs on an MJX-Warp model with the same friction and object fields; under shard_map,
        # size holds this device's worlds: one warp call (its own contact buffer) per device.
        n = size.shape[0]
        m, in_axes = world_models(scene, cfg, size, friction, mass)
        sim = world_sims(scene, cfg, n)

        def one(mw, s, k, p, w):
            return rollout(scene, mw, s, k, cfg, record_controls, planned=p,
                           sim=None if sim is None else sim(w))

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

    return jax.jit(run if mesh is None else shard_rows(run, mesh, n_batched=3, n_replicated=2))


@functools.lru_cache(maxsize=32)
def compiled_force_test(scene: Scene, cfg: GraspConfig, mesh=None):
    """jit of the force test stage: (size, final states, lift_passed, diverged, friction, mass)
    -> dict(force_margin (n, 6), wrench_test_passed (n,)[, force_overflow (n,)])."""

    def run(size, state, lift_passed, diverged, friction, mass):
        n = size.shape[0]
        m, in_axes = world_models(scene, cfg, size, friction, mass)
        sim = world_sims(scene, cfg, n)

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
