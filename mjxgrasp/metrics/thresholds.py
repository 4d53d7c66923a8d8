"""The thresholds of the protocol's verdicts, each defined once.

Every engine reads these: the MJX rollout (sim/rollout.py, its force test in sim/force_sequential.py
and metrics/wrench.py), the MuJoCo C rollout of impl="c" (sim/c_world.py, whose carry is judged
by rollout.verdicts), the MuJoCo C replay (replay/crosscheck.py), the checks (failures.py) and
the verdict margins (margin.py). So the engines can only disagree through their physics.

The functions take jax or numpy arrays (numpy in, numpy out) and use only the operations each
copy used before, so the compiled programs are unchanged. Importing this module imports no JAX.
"""

from __future__ import annotations

import sys

import numpy as np

from mjxgrasp.config import GraspConfig

MAX_SPEED = 50.0  # m/s or rad/s: a larger |qvel| counts as a diverged simulation


def _xp(*arrays):
    # JAX is not imported here, so that MuJoCo C's worker processes (sim/c_worker.py) read
    # these rules without it: an array can be a jax.Array only once JAX is imported
    jax = sys.modules.get("jax")
    if jax is not None and any(isinstance(a, jax.Array) for a in arrays):
        return jax.numpy
    return np


def state_ok(qpos, qvel):
    """() bool: a state to trust: qpos (nq,) and qvel (nv,) finite and no |qvel| above
    MAX_SPEED (a NaN velocity fails the comparison too)."""
    xp = _xp(qpos, qvel)
    return (xp.all(xp.isfinite(qpos)) & xp.all(xp.isfinite(qvel))
            & (xp.max(xp.abs(qvel)) < MAX_SPEED))


def states_ok(qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """(T,) bool: state_ok of each row of qpos (T, nq) and qvel (T, nv) (numpy)."""
    return (np.isfinite(qpos).all(axis=-1) & np.isfinite(qvel).all(axis=-1)
            & (np.abs(qvel).max(axis=-1) < MAX_SPEED))


def lift_floor(cfg: GraspConfig) -> float:
    """m: the least object rise over the lift that holds it (lift_height less max_lift_slip)."""
    return cfg.lift_height - cfg.max_lift_slip


def lift_passed(cfg: GraspConfig, rise, diverged):
    """bool, the shape of rise and diverged: the object rose by at least lift_floor(cfg) (m)
    and nothing diverged; False under protocol "paper"."""
    xp = _xp(rise, diverged)
    if cfg.protocol != "lift":
        return xp.zeros(np.broadcast_shapes(np.shape(rise), np.shape(diverged)), bool)
    return (rise >= lift_floor(cfg)) & ~diverged


def displacement_limit(cfg: GraspConfig) -> float:
    """m: the largest object displacement the perturbation may cause (Algorithm 2)."""
    return cfg.max_displacement


def perturbation_passed(cfg: GraspConfig, max_disp, diverged):
    """bool: Algorithm 2 held (max_disp m within displacement_limit(cfg)) and nothing diverged."""
    return (max_disp <= displacement_limit(cfg)) & ~diverged


def let_go(cfg: GraspConfig, lost_steps):
    """bool: the hand lost every contact with the object for let_go_steps consecutive steps
    after the grasp was judged (lost_steps: the longest such run)."""
    return lost_steps >= cfg.let_go_steps
