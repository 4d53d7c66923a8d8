"""Six-axis force test: how much force along +-x, +-y, +-z a grasp holds before the object slips.

DexGraspBench applies a fixed force along six axes and reports one bit; this ramps the force so
each direction gets a margin in newtons. From the final state of a rollout, six copies of the
world (vmapped) each push the object's centre of mass along one axis with a piecewise-linear
force profile (`force_profile`): a rise to the required force, a hold at it, then a ramp to the
cap. The object has slipped once its position relative to a reference (the wrist under the lift
protocol) has moved more than `slip` from where the test started.

A finite ramp rate overestimates the force at slip onset: after onset the object needs time to
move `slip`. With excess force growing at r N/s the bias is at most about
(6 m slip)^(1/3) r^(2/3) (object mass m); the hold phase makes the pass/fail bit sharper than
the margin.
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from mjxgrasp.metrics.thresholds import state_ok

FORCE_DIRECTIONS = ("+x", "-x", "+y", "-y", "+z", "-z")
DIRECTION_VECTORS = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]],
                             dtype=np.float64)


def phase_steps(steps: int) -> tuple[int, int, int]:
    """(rise, hold, ramp) step counts of a force test of `steps` steps in total."""
    rise = max(1, steps // 10)
    hold = max(1, (3 * steps) // 10)
    return rise, hold, max(1, steps - rise - hold)


def force_profile(k, steps: int, required, cap):
    """Force magnitude (N) applied at step k (0-based) of the test: linear rise to `required`
    over the rise steps, held there, then linear to `cap` by the last step."""
    rise, hold, ramp = phase_steps(steps)
    k = jnp.asarray(k)
    up = required * jnp.minimum((k + 1) / rise, 1.0)
    over = required + (cap - required) * jnp.clip((k + 1 - rise - hold) / ramp, 0.0, 1.0)
    return jnp.where(k < rise + hold, up, over)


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
