"""The six-axis force test (metrics/wrench.py's directions and profile) of one world, started
from its rollout's final state, its six directions as six parallel copies of the world;
evaluate.py compiles it apart from the rollout (force_layout="parallel"; force_sequential.py
runs the same test as steps of the rollout's own loop)."""

from __future__ import annotations

import functools
from typing import Callable

import jax
import jax.numpy as jnp
from mujoco import mjx

from mjxgrasp.config import GraspConfig
from mjxgrasp.metrics.failures import FAILURE_CODES
from mjxgrasp.metrics.thresholds import state_ok
from mjxgrasp.metrics.wrench import DIRECTION_VECTORS, force_profile, phase_steps
from mjxgrasp.model.scene import BATCHED_FIELDS, Scene
from mjxgrasp.sim.force_sequential import holds_object, slip_point
from mjxgrasp.sim.warp_backend import (
    WarpSim,
    buffer_overflow,
    empty_data,
    freeze_state,
    tile_fields,
)


def force_test(m: mjx.Model, d: mjx.Data, body: int, rel_fn: Callable[[jax.Array], jax.Array],
               required, cap, steps: int, slip: float,
               model_axes=None, overflow_fn: Callable[[mjx.Data], jax.Array] | None = None,
               freeze_fn: Callable[[mjx.Data, mjx.Data, jax.Array], mjx.Data] | None = None):
    """Ramp a force on `body` along each of the six DIRECTION_VECTORS, from state `d`.

    Args:
      m, d: the model and the state to start from (one world; controls are held at d.ctrl).
      body: id of the pushed body; the force acts at its centre of mass (xfrc_applied).
      rel_fn: qpos (nq,) -> (3,) the position whose change counts as slip (m).
      required: force (N) the grasp must hold through the hold phase to pass.
      cap: largest force (N) applied; a direction that never slips has margin = cap.
      steps: static length of the test per direction (all six run in parallel).
      slip: displacement (m) of rel_fn from its start that counts as slipping (a state that
        thresholds.state_ok rejects ends a direction too).
      model_axes: None: `m` is shared by the six copies. Else `m` already holds six copies
        along axis 0 of the fields marked 0 in this in_axes tree (MJX-Warp:
        warp_backend.tile_fields).
      overflow_fn: Data after a step -> () bool, a buffer overflow (MJX-Warp); with it a third
        output (6,) bool says whether each copy overflowed before it stopped.
      freeze_fn: (new, old, frozen) -> Data, how a stopped copy keeps its state; default
        new.where(frozen, old) (MJX-Warp: warp_backend.freeze_state).
    Returns:
      margin (6,) N: the largest force applied before the object slipped (or the simulation
      diverged) in each direction; passed (6,) bool: no slip through the hold at `required`;
      (with overflow_fn) overflow (6,) bool.
    """
    dt = d.qpos.dtype
    rise, hold, _ = phase_steps(steps)
    ref = rel_fn(d.qpos)
    dirs = jnp.asarray(DIRECTION_VECTORS, dt)

    def one(m, u):
        def step(c, k):
            dk, margin, slipped = c[:3]
            f = force_profile(k, steps, required, cap).astype(dt)
            d_new = mjx.step(m, dk.replace(xfrc_applied=dk.xfrc_applied.at[body, :3].set(f * u)))
            ok = state_ok(d_new.qpos, d_new.qvel)
            moved = jnp.linalg.norm(rel_fn(d_new.qpos) - ref)
            slip_now = slipped | ~ok | ~(moved <= slip)
            margin = jnp.where(slip_now, margin, f)
            # a slipped or diverged copy stops changing: its answer is in, and nothing
            # non-finite can leak out of it (Data.where: MJX-Warp's shared contact buffer
            # keeps no per-copy dimension)
            extra = () if overflow_fn is None else (c[3] | (~slipped & overflow_fn(d_new)),)
            d_new = (d_new.where(slip_now, dk) if freeze_fn is None
                     else freeze_fn(d_new, dk, slip_now))
            return (d_new, margin, slip_now, *extra), slip_now

        c0 = (d, jnp.zeros((), dt), jnp.array(False))
        c0 += () if overflow_fn is None else (jnp.array(False),)
        c, slipped = jax.lax.scan(step, c0, jnp.arange(steps))
        return (c[1], ~slipped[rise + hold - 1], *c[3:])

    return jax.vmap(one, in_axes=(model_axes, 0))(m, dirs)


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
