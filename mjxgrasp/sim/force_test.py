"""The six-axis force test stage (metrics/wrench.py's force_test) of one world, started from its
rollout's final state, its six directions as six parallel copies of the world; evaluate.py
compiles it apart from the rollout (force_layout="parallel"; force_sequential.py runs the same test
as steps of the rollout's own loop)."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
from mujoco import mjx

from mjxgrasp.config import GraspConfig
from mjxgrasp.metrics.failures import FAILURE_CODES
from mjxgrasp.metrics.wrench import DIRECTION_VECTORS, force_test
from mjxgrasp.model.scene import BATCHED_FIELDS, Scene
from mjxgrasp.sim.force_sequential import holds_object, slip_point
from mjxgrasp.sim.warp_backend import (
    WarpSim,
    buffer_overflow,
    empty_data,
    freeze_state,
    tile_fields,
)


def force_test_stage(scene: Scene, cfg: GraspConfig, m: mjx.Model, state: dict,
                     lift_passed: jax.Array, diverged: jax.Array, sim: WarpSim | None = None):
    """The six-axis force test (wrench.py) of one world from its rollout's final state.

    `state` is rollout's `final_state` (qpos, qvel, act, qacc_warmstart, time, ctrl): everything
    MuJoCo computes a step from, so the test starts where the rollout ended; it is compiled
    apart from the rollout, and a config without the test shares the rollout's compile.
    Under "lift" an object that is not in the hand (lift failed) holds nothing: margins 0, test
    failed; under "paper" the object is on the table, which takes part (a push down always holds).

    Under impl="warp" (`sim`) the six copies of a world are six MJX-Warp worlds: they step in
    Data with 6 x Capacity.contact_slots contact slots, each with its own copy of the world's
    object fields.
    Returns dict(force_margin (6,) N, wrench_test_passed () bool[, force_overflow () bool: a
    copy overflowed a buffer, under warp]).
    """
    rel = functools.partial(slip_point, scene, cfg)
    weight = m.body_mass[scene.object_body] * jnp.linalg.norm(m.opt.gravity)
    args = (scene.object_body, rel, cfg.force_required * weight, cfg.force_cap * weight,
            cfg.force_steps, cfg.force_slip)
    ok = holds_object(cfg, lift_passed, diverged)
    if sim is None:
        margin, passed = force_test(m, mjx.make_data(m).replace(**state), *args)
        extra = {}
    else:
        n = len(DIRECTION_VECTORS)
        d = empty_data(scene, n * sim.cap.contact_slots, sim.cap.njmax).replace(**state)
        m6, axes = tile_fields(m, BATCHED_FIELDS, n)
        margin, passed, over = force_test(m6, d, *args, model_axes=axes,
                                          overflow_fn=buffer_overflow, freeze_fn=freeze_state)
        extra = dict(force_overflow=jnp.any(over))
    return dict(force_margin=jnp.where(ok, margin, 0.0),
                wrench_test_passed=ok & jnp.all(passed), **extra)


def fold_force_overflow(out: dict, over) -> dict:
    """Mark worlds whose force test overflowed MJX-Warp's buffers (over (...) bool, out's fields
    of the same leading shape) as overflowed and diverged, with every verdict a diverged world
    gets (the trajectory up to the test is kept)."""
    over = over & ~out["diverged"]
    out = dict(out)
    out["overflow"] = out["overflow"] | over
    out["diverged"] = out["diverged"] | over
    for k in ("success", "perturbation_passed", "lift_passed", "wrench_test_passed"):
        out[k] = out[k] & ~over
    # "diverged" is every config's first check (GraspConfig.checks), so its code is 1
    out["failure"] = jnp.where(over, FAILURE_CODES["diverged"], out["failure"])
    out["q1"] = jnp.where(over, 0.0, out["q1"])
    out["force_margin"] = jnp.where(over[..., None], 0.0, out["force_margin"])  # (..., 6)
    return out
