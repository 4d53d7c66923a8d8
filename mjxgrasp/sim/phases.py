"""The protocol's phases and their open-loop inputs, as functions of the step index: the
timeline, the finger and wrist targets and the perturbation forces. The MJX rollout
(rollout.py) and the MuJoCo C one (c_rollout.py) both read them."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from mjxgrasp.config import GraspConfig
from mjxgrasp.hands.table import HandTable

CLOSE_FRACTION = 0.75  # share of close_steps spent on the straight paths; the rest overshoots


@dataclasses.dataclass(frozen=True)
class Timeline:
    """Step indices of the phases (static)."""

    close0: int
    judge: int  # the grasp is judged after this many steps
    lift0: int
    lift1: int
    pert0: int
    total: int
    overshoot0: int = 0  # the straight paths end here; a finger not touching then overshoots

    @property
    def n_close(self) -> int:
        """Steps of the close spent on the straight paths (CLOSE_FRACTION of close_steps)."""
        return self.overshoot0 - self.close0

    @staticmethod
    def of(cfg: GraspConfig) -> "Timeline":
        close0 = cfg.approach_steps
        judge = close0 + cfg.close_steps + cfg.settle_steps
        if cfg.protocol == "lift":
            lift1 = judge + cfg.lift_steps
            pert0 = lift1 + cfg.hold_steps
        else:
            lift1 = pert0 = judge
        return Timeline(close0, judge, judge, lift1, pert0, pert0 + cfg.perturb_steps,
                        overshoot0=close0 + max(1, int(round(CLOSE_FRACTION * cfg.close_steps))))


def _smooth(x):
    """Smoothstep on [0, 1] (zero velocity at both ends)."""
    x = jnp.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def _path_point(path, s):
    """Joint angles at fraction s in [0, 1] of a piecewise-linear path (K+1, J)."""
    k = path.shape[0] - 1
    x = jnp.clip(s, 0.0, 1.0) * k
    i = jnp.minimum(jnp.floor(x).astype(jnp.int32), k - 1)
    f = x - i
    return path[i] * (1 - f) + path[i + 1] * f



def controls(cfg: GraspConfig, hand: HandTable, plan: dict, path: jax.Array, ik: dict,
             t: jax.Array, alpha: jax.Array) -> tuple[jax.Array, jax.Array]:
    """The position targets at step t: finger joints (J,) rad and wrist (3,) m.

    A pure function of the plan (planner and IK: plan, path (K+2, J), ik), the step index
    and each finger's overshoot progress alpha (F,), the one closed-loop input."""
    tl = Timeline.of(cfg)
    q_open, q_pre, q_sq = plan["q_open"], path[0], path[-1]
    wrist_start, wrist = plan["wrist_start"], plan["wrist"]
    a = t / cfg.approach_steps
    q_app = q_open + (q_pre - q_open) * _smooth(a / 0.3)
    q_close = _path_point(path, (t - tl.close0 + 1) / tl.n_close)
    q_hold = q_sq + hand.per_joint(alpha) * (ik["q_overshoot"] - q_sq)
    q = jnp.where(t < tl.close0, q_app,
                  jnp.where(t < tl.overshoot0, q_close, q_hold))
    z = wrist_start[2] + (wrist[2] - wrist_start[2]) * _smooth((a - 0.3) / 0.4)
    z = jnp.where(t < tl.close0, z, wrist[2])
    z = z + cfg.lift_height * _smooth((t - tl.lift0 + 1) / max(cfg.lift_steps, 1)) * (
        cfg.protocol == "lift")
    return q, jnp.stack([wrist[0], wrist[1], z])


def perturbation(cfg: GraspConfig, key: jax.Array, t: jax.Array, dtype) -> jax.Array:
    """(3,) N: the force on the object at step t, U(-F, F)^3 from the perturbation on, else 0."""
    force = jax.random.uniform(jax.random.fold_in(key, t), (3,), dtype,
                               -cfg.perturb_force, cfg.perturb_force)
    return jnp.where(t >= Timeline.of(cfg).pert0, force, 0.0)
