"""The six-axis force test (metrics/wrench.py) as steps of the rollout's own loop.

Under GraspConfig.force_layout="sequential" each world runs the six directions one after
another from its rollout's final state, through the rollout's own `mjx.step`: the physics is
traced and compiled once per stage instead of twice (docs/performance.md has what that saves),
and a direction ends as soon as the object slips.
sim.force_test.force_test runs the same test as six parallel copies of the world (the layout
for GPUs and MJX-Warp: sim/force_test.py). Both start each direction from the same state with
the same force profile, slip rule and pass rule, so their margins agree (tests/test_force_steps.py).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from mjxgrasp.config import GraspConfig
from mjxgrasp.metrics.thresholds import state_ok
from mjxgrasp.metrics.wrench import DIRECTION_VECTORS, force_profile, phase_steps
from mjxgrasp.model.scene import Scene
from mjxgrasp.sim.state import START_FIELDS

N_DIRECTIONS = len(DIRECTION_VECTORS)


def holds_object(cfg: GraspConfig, lift_passed: jax.Array, diverged: jax.Array) -> jax.Array:
    """Whether the force test applies to a world (any shape): under "lift" the object must be
    in the hand after the lift; under "paper" it rests on the table. A diverged world never."""
    return ~diverged & (lift_passed if cfg.protocol == "lift" else True)


def slip_point(scene: Scene, cfg: GraspConfig, q: jax.Array) -> jax.Array:
    """(3,) m: the position whose change from a direction's start counts as slip, from qpos q:
    the object relative to the wrist under "lift", to the world under "paper" (on the table)."""
    p = q[scene.object_qpos:scene.object_qpos + 3]
    return p - q[np.asarray(scene.wrist_qpos)] if cfg.protocol == "lift" else p


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class ForceState:
    """The force test's part of the loop's carry for one world."""

    start: dict  # START_FIELDS of the rollout's final state: where every direction starts
    ref: jax.Array  # (3,) m: slip_point at the start
    margin: jax.Array  # (6,) N: the largest force held so far in each direction
    passed: jax.Array  # (6,) bool: held through the hold at the required force

    replace = dataclasses.replace


def force_start(scene: Scene, cfg: GraspConfig, d: mjx.Data) -> ForceState:
    """The force test's state before its first step, starting from Data d."""
    dt = d.qpos.dtype
    return ForceState(start={f: getattr(d, f) for f in START_FIELDS},
                      ref=slip_point(scene, cfg, d.qpos), margin=jnp.zeros(N_DIRECTIONS, dt),
                      passed=jnp.zeros(N_DIRECTIONS, bool))


def force_index(t: jax.Array, t0: int, steps: int) -> tuple[jax.Array, jax.Array]:
    """(direction j, step k within it) of loop step t >= t0 (the first force step); clipped
    into range before t0."""
    r = jnp.maximum(t - t0, 0)
    j = jnp.minimum(r // steps, N_DIRECTIONS - 1)
    return j, r - j * steps


def force_input(scene: Scene, cfg: GraspConfig, m: mjx.Model, fs: ForceState, d: mjx.Data,
                j: jax.Array, k: jax.Array) -> tuple[mjx.Data, jax.Array]:
    """(Data to step, force magnitude f N) of step k of direction j: a direction's first step
    starts from fs.start (controls held at its ctrl); the push f along the direction acts at
    the object's centre of mass, nothing else on any body."""
    d = d.replace(**{f: jnp.where(k == 0, fs.start[f], getattr(d, f)) for f in START_FIELDS})
    weight = m.body_mass[scene.object_body] * jnp.linalg.norm(m.opt.gravity)
    f = force_profile(k, cfg.force_steps, cfg.force_required * weight,
                      cfg.force_cap * weight).astype(d.qpos.dtype)
    u = jnp.asarray(DIRECTION_VECTORS, d.qpos.dtype)[j]
    xfrc = jnp.zeros_like(d.xfrc_applied).at[scene.object_body, :3].set(f * u)
    return d.replace(xfrc_applied=xfrc), f


def force_update(scene: Scene, cfg: GraspConfig, fs: ForceState, d_in: mjx.Data,
                 d_new: mjx.Data, j: jax.Array, k: jax.Array, f: jax.Array):
    """After step k of direction j (d_in stepped to d_new under push f): (ForceState, Data to
    carry, slipped () bool). A slip (or a non-finite or too fast state) ends the direction: its
    margin is the last force held, and it passed if it held through the hold (force_test's
    rules); the carried Data is then d_in, so nothing non-finite is kept."""
    ok = state_ok(d_new.qpos, d_new.qvel)
    moved = jnp.linalg.norm(slip_point(scene, cfg, d_new.qpos) - fs.ref)
    slipped = ~ok | ~(moved <= cfg.force_slip)
    rise, hold, _ = phase_steps(cfg.force_steps)
    margin = fs.margin.at[j].set(jnp.where(slipped, fs.margin[j], f))
    passed = fs.passed.at[j].set(jnp.where(k == rise + hold - 1, ~slipped, fs.passed[j]))
    return fs.replace(margin=margin, passed=passed), d_new.where(slipped, d_in), slipped


def force_next(t: jax.Array, t0: int, steps: int, j: jax.Array, slipped: jax.Array):
    """The loop step after force step t: the next direction's first after a slip, else t + 1."""
    return jnp.where(slipped, t0 + (j + 1) * steps, t + 1)


def with_force_test(scene: Scene, cfg: GraspConfig, m: mjx.Model, t0: int, state0, inputs,
                     after, held, force_on: jax.Array):
    """One world's loop: the rollout's t0 steps, then, where force_on and held(carry), the six
    directions of the force test through the same `mjx.step` (a slipped direction ends at
    once). The rollout's own pieces: inputs(carry, t) -> (Data to step, ctrl, force) and
    after(carry, t, stepped Data, ctrl, force) -> (carry, per-step outputs); the carry has a
    Data field `d` and `replace`. Returns (carry as the rollout left it, ForceState,
    per-step outputs (t0, ...) as lax.scan would stack them)."""
    n = cfg.force_steps
    y0 = jax.eval_shape(lambda: after(state0, jnp.int32(0), state0.d, *inputs(state0, 0)[1:])[1])
    bufs0 = jax.tree.map(lambda a: jnp.zeros((t0,) + a.shape, a.dtype), y0)
    fs0 = force_start(scene, cfg, state0.d)

    def running(c):
        s, _, t, _ = c
        return (t < t0) | (force_on & held(s) & (t < t0 + N_DIRECTIONS * n))

    def body(c):
        s, fs, t, bufs = c
        testing = t >= t0
        j, k = force_index(t, t0, n)
        d_roll, ctrl, force = inputs(s, jnp.minimum(t, t0 - 1))
        d_push, f = force_input(scene, cfg, m, fs, s.d, j, k)
        d_in = d_roll.where(testing, d_push)
        d_new = mjx.step(m, d_in)
        s_roll, y = after(s, t, d_new, ctrl, force)
        fs_push, d_kept, slipped = force_update(scene, cfg, fs, d_in, d_new, j, k, f)
        s_next = jax.tree.map(lambda a, b: jnp.where(testing, a, b), s.replace(d=d_kept), s_roll)
        fs_next = jax.tree.map(lambda a, b: jnp.where(testing, a, b), fs_push, fs)
        fs_next = jax.tree.map(lambda a, b: jnp.where(t == t0 - 1, a, b),
                               force_start(scene, cfg, s_roll.d), fs_next)
        bufs = jax.tree.map(lambda b, v: b.at[t].set(v, mode="drop"), bufs, y)
        t_next = jnp.where(testing, force_next(t, t0, n, j, slipped), t + 1)
        return s_next, fs_next, t_next, bufs

    s, fs, _, ys = jax.lax.while_loop(running, body, (state0, fs0, jnp.int32(0), bufs0))
    return s, fs, ys
