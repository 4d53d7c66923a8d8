"""Batched fingertip inverse kinematics in JAX (damped least squares, Levenberg-Marquardt).

Each finger is its own kinematic chain (the wrist is held fixed), so the five 3-D problems are
solved side by side: per finger, a damped step dq = J^T (J J^T + lambda I)^-1 e with lambda
halved after an improving step and quadrupled after a rejected one. Joint limits are hard
bounds: joints at a limit whose step points outward are dropped from the step (an active set),
then the step is projected onto the box. Several starts run in parallel (the given q0 and the
middle of the joint ranges) and each finger keeps its best one. Jacobians are exact, by
forward-mode differentiation through MJX kinematics (tests compare them with mj_jacSite).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from mjxgrasp.config import GraspConfig
from mjxgrasp.constants import FINGER_JOINT_SLICES, FINGERS
from mjxgrasp.scene import Scene

_LAMBDA0 = 1e-4  # m^2, initial damping (J J^T is ~1e-2 m^2 for a 0.1 m finger)
_LAMBDA_MIN, _LAMBDA_MAX = 1e-9, 1e2


class IKResult(NamedTuple):
    """Fingertip IK solution; leading dims (...) are the batch."""

    q: jax.Array  # (..., 21) finger joint angles within the limits, rad
    residual: jax.Array  # (...) largest fingertip position error at q, m
    iterations: jax.Array  # (...) int32, iterations until every fingertip met the tolerance
    converged: jax.Array  # (...) bool, residual <= tolerance
    tip_error: jax.Array  # (..., 5) per-fingertip position error at q, m


def fingertip_fn(scene: Scene, m: mjx.Model, qpos_base: jax.Array):
    """f(q (21,)) -> (5, 3) world positions of the tip sites, other joints at qpos_base (nq,)."""
    d0 = mjx.make_data(m)
    fq, tips = scene.finger_qpos, scene.tip_site

    def f(q):
        d = d0.replace(qpos=qpos_base.at[fq].set(q))
        return mjx.kinematics(m, d).site_xpos[tips]

    return f


def _finger_step(J, e, lam, q, lo, hi):
    """One bounded damped step for one finger: J (3, n), e (3,), q/lo/hi (n,) -> dq (n,)."""
    n = J.shape[1]

    def solve(Jm):
        A = Jm @ Jm.T + lam * jnp.eye(3, dtype=J.dtype)
        return Jm.T @ jnp.linalg.solve(A, e)

    dq = solve(J)
    blocked = ((q <= lo + 1e-9) & (dq < 0)) | ((q >= hi - 1e-9) & (dq > 0))
    dq = solve(J * (~blocked)[None, :].astype(J.dtype))
    del n
    return jnp.clip(q + dq, lo, hi) - q


def solve_fingertips(scene: Scene, m: mjx.Model, qpos_base: jax.Array, targets: jax.Array,
                     q0: jax.Array, iterations: int, tolerance: float) -> IKResult:
    """Solve one problem: targets (5, 3) world tip positions from q0 (21,); pure JAX."""
    tips = fingertip_fn(scene, m, qpos_base)
    lo = jnp.asarray(scene.finger_lower, targets.dtype)
    hi = jnp.asarray(scene.finger_upper, targets.dtype)
    q0 = jnp.clip(q0.astype(targets.dtype), lo, hi)
    starts = jnp.stack([q0, (lo + hi) / 2])  # (S, 21)
    slices = [FINGER_JOINT_SLICES[f] for f in FINGERS]

    def evaluate(q):  # (21,) -> tip errors (5, 3), Jacobian (5, 3, 21)
        p, J = tips(q), jax.jacfwd(tips)(q)
        return targets - p, J

    eval_s = jax.vmap(evaluate)

    def norms(e):
        return jnp.linalg.norm(e, axis=-1)  # (..., 5)

    e0, J0 = eval_s(starts)
    S = starts.shape[0]
    state0 = (0, starts, e0, J0, jnp.full((S, 5), _LAMBDA0, targets.dtype),
              jnp.full((), iterations, jnp.int32))

    def done(err):  # (S, 5) -> every finger solved by some start
        return jnp.all(jnp.any(err <= tolerance, axis=0))

    def cond(state):
        it, _, e, *_ = state
        return (it < iterations) & ~done(norms(e))

    def body(state):
        it, q, e, J, lam, first = state
        dq = []
        for k, sl in enumerate(slices):
            step = jax.vmap(_finger_step)(J[:, k, :, sl], e[:, k], lam[:, k], q[:, sl],
                                          jnp.broadcast_to(lo[sl], q[:, sl].shape),
                                          jnp.broadcast_to(hi[sl], q[:, sl].shape))
            dq.append(step)
        q_try = q + jnp.concatenate(dq, axis=1)
        e_try, J_try = eval_s(q_try)
        better = norms(e_try) < norms(e)  # (S, 5)
        better_q = jnp.concatenate(
            [jnp.broadcast_to(better[:, k:k + 1], (S, sl.stop - sl.start))
             for k, sl in enumerate(slices)], axis=1)
        q = jnp.where(better_q, q_try, q)
        e = jnp.where(better[..., None], e_try, e)
        J = jnp.where(better[..., None, None], J_try, J)
        lam = jnp.clip(jnp.where(better, lam * 0.5, lam * 4.0), _LAMBDA_MIN, _LAMBDA_MAX)
        first = jnp.where(done(norms(e)) & (first == iterations), it + 1, first)
        return it + 1, q, e, J, lam, first

    _, q, e, _, _, first = jax.lax.while_loop(cond, body, state0)
    err = norms(e)  # (S, 5)
    best = jnp.argmin(err, axis=0)  # (5,) best start per finger
    q_best = jnp.concatenate(
        [q[best[k], sl] for k, sl in enumerate(slices)])
    tip_err = jnp.take_along_axis(err, best[None], axis=0)[0]
    residual = jnp.max(tip_err)
    return IKResult(q=q_best, residual=residual, iterations=first,
                    converged=residual <= tolerance, tip_error=tip_err)


def _check_array(x, name: str, shape_tail: tuple[int, ...]) -> np.ndarray:
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name} must be a float array of shape (B, {', '.join(map(str, shape_tail))})") from e
    if a.ndim != 1 + len(shape_tail) or a.shape[1:] != shape_tail or a.shape[0] < 1:
        raise ValueError(f"{name} must have shape (B, {', '.join(map(str, shape_tail))}), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return a


@functools.lru_cache(maxsize=16)
def _compiled_solve_ik(scene: Scene, iterations: int, tolerance: float):
    m = scene.mjx_model
    qbase = jnp.asarray(scene.home_qpos)

    def one(targets, q0):
        return solve_fingertips(scene, m, qbase.astype(targets.dtype), targets, q0,
                                iterations, tolerance)

    return jax.jit(jax.vmap(one))


def solve_ik(scene: Scene, targets, q0=None, cfg: GraspConfig | None = None) -> IKResult:
    """Batched fingertip IK with every non-finger joint at the `home` keyframe.

    Args:
      scene: from load_scene().
      targets: (B, 5, 3) world positions for the tip sites (FINGERS order), m.
      q0: (B, 21) start (FINGER_JOINTS order), rad; default the home finger pose.
      cfg: uses cfg.ik_iterations (cap) and cfg.ik_tolerance (m).
    Returns:
      IKResult with q (B, 21), residual (B,), iterations (B,), converged (B,), tip_error (B, 5).
    """
    cfg = GraspConfig() if cfg is None else cfg
    t = _check_array(targets, "targets", (5, 3))
    if q0 is None:
        q = np.broadcast_to(scene.home_fingers, (t.shape[0], 21))
    else:
        q = _check_array(q0, "q0", (21,))
        if q.shape[0] != t.shape[0]:
            raise ValueError(f"q0 must have the batch size of targets ({t.shape[0]}), got {q.shape[0]}")
    fn = _compiled_solve_ik(scene, cfg.ik_iterations, cfg.ik_tolerance)
    dtype = jnp.zeros(()).dtype
    return fn(jnp.asarray(t, dtype), jnp.asarray(q, dtype))
