"""The six-axis force test's definition: its directions, its force profile and its phases. The
test itself steps physics and lives in sim (sim/force_test.py's force_test: six parallel copies;
sim/force_sequential.py: the directions one after another in the rollout's loop).

How much force along +-x, +-y, +-z a grasp holds before the object slips.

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

import jax.numpy as jnp

from mjxgrasp import directions

# the sweep's order: directions.py's table (its force_margin_<label> columns)
FORCE_DIRECTIONS = directions.NAMES
DIRECTION_VECTORS = directions.vectors(FORCE_DIRECTIONS)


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
