"""Batched fingertip inverse kinematics in JAX (damped least squares, Levenberg-Marquardt).

Each finger is its own kinematic chain (the wrist is held fixed), so the five 3-D problems are
solved side by side: per finger, a damped step dq = J^T (J J^T + lambda I)^-1 e with lambda
halved after an improving step and quadrupled after a rejected one. Joint limits are hard
bounds: joints at a limit whose step points outward are dropped from the step (an active set),
then the step is projected onto the box. Several starts run in parallel (the given q0 and the
middle of the joint ranges); a finger whose steps keep being rejected before it meets the
tolerance (a local minimum, typically against two limits) restarts from a random configuration
inside the limits. Each finger keeps the first start that meets the tolerance, else the best
point of the descents from q0 and mid-range. Tip positions and Jacobians come from each
finger's own chain (finger_kinematics.py, analytic; tests compare them with mj_kinematics and
mj_jacSite); fingertip_fn, MJX kinematics of the whole model, is kept as the reference.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from mjxgrasp.config import GraspConfig
from mjxgrasp.errors import InputError
from mjxgrasp.model.finger_kinematics import tip_kinematics
from mjxgrasp.model.scene import Scene

_LAMBDA0 = 1e-4  # m^2, initial damping (J J^T is ~1e-2 m^2 for a 0.1 m finger)
_LAMBDA_MIN, _LAMBDA_MAX = 1e-9, 1e2
_STALL = 5  # consecutive rejected steps after which an unsolved finger restarts
_RESTART_SEED = 0


class IKResult(NamedTuple):
    """Fingertip IK solution; leading dims (...) are the batch."""

    q: jax.Array  # (..., J) finger joint angles within the limits, rad (J: the hand's joints)
    residual: jax.Array  # (...) largest fingertip position error at q, m
    iterations: jax.Array  # (...) int32, iterations until every fingertip met the tolerance
    converged: jax.Array  # (...) bool, residual <= tolerance
    tip_error: jax.Array  # (..., F) per-fingertip position error at q, m (F: the hand's fingers)


def fingertip_fn(scene: Scene, m: mjx.Model, qpos_base: jax.Array):
    """f(q (J,)) -> (F, 3) world positions of the tip sites, other joints at qpos_base (nq,)."""
    d0 = mjx.make_data(m)
    fq, tips = scene.finger_qpos, scene.tip_site

    def f(q):
        d = d0.replace(qpos=qpos_base.at[fq].set(q))
        return mjx.kinematics(m, d).site_xpos[tips]

    return f


def _finger_step(J, e, lam, q, lo, hi):
    """One bounded damped step for one finger: J (3, n), e (3,), q/lo/hi (n,) -> dq (n,)."""

    def solve(Jm):
        A = jnp.matmul(Jm, Jm.T, precision=jax.lax.Precision.HIGHEST) + lam * jnp.eye(3, dtype=J.dtype)
        return jnp.matmul(Jm.T, jnp.linalg.solve(A, e), precision=jax.lax.Precision.HIGHEST)

    dq = solve(J)
    blocked = ((q <= lo + 1e-9) & (dq < 0)) | ((q >= hi - 1e-9) & (dq > 0))
    dq = solve(J * (~blocked)[None, :].astype(J.dtype))
    return jnp.clip(q + dq, lo, hi) - q


def _limits(scene: Scene, dtype) -> tuple[jax.Array, jax.Array]:
    """Joint limits (J,) in `dtype`, rounded inward: float32(1.309) > 1.309, and a q clipped to
    it would sit just outside the model's (float64) range."""
    dtype = np.dtype(dtype)
    lo, hi = np.asarray(scene.finger_lower), np.asarray(scene.finger_upper)
    lo_d, hi_d = lo.astype(dtype), hi.astype(dtype)
    lo_d = np.where(lo_d < lo, np.nextafter(lo_d, dtype.type(np.inf)), lo_d)
    hi_d = np.where(hi_d > hi, np.nextafter(hi_d, dtype.type(-np.inf)), hi_d)
    return jnp.asarray(lo_d), jnp.asarray(hi_d)


def solve_fingertips(scene: Scene, qpos_base: jax.Array, targets: jax.Array, q0: jax.Array,
                     iterations: int, tolerance: float) -> IKResult:
    """Solve one problem: targets (F, 3) world tip positions from q0 (J,), every other joint
    at qpos_base (nq,); pure JAX."""
    lo, hi = _limits(scene, targets.dtype)
    q0 = jnp.clip(q0.astype(targets.dtype), lo, hi)
    starts = jnp.stack([q0, (lo + hi) / 2])  # (S, J)
    S = starts.shape[0]
    slices = scene.hand.slices
    F, n_q = len(slices), q0.shape[-1]

    def evaluate(q):  # (J,) -> tip errors (F, 3), Jacobian (F, 3, J)
        p, J = tip_kinematics(scene, qpos_base, q)
        return targets - p, J

    eval_s = jax.vmap(evaluate)

    def norms(e):
        return jnp.linalg.norm(e, axis=-1)  # (..., F)

    def per_joint(mask):  # (S, F) finger mask -> (S, J) joint mask
        return jnp.concatenate([jnp.broadcast_to(mask[:, k:k + 1], (S, sl.stop - sl.start))
                                for k, sl in enumerate(slices)], axis=1)

    def solved(err):  # (S, F) -> (F,) finger solved by some start
        return jnp.any(err <= tolerance, axis=0)

    def record(err, q, err_rec, q_rec):  # keep each finger's best point of the first descents
        best = jnp.argmin(err, axis=0)  # (F,); err (S, F) is inf where a start was restarted
        cand_err = jnp.take_along_axis(err, best[None], axis=0)[0]
        cand_q = jnp.concatenate([q[best[k], sl] for k, sl in enumerate(slices)])
        take = cand_err < err_rec
        q_rec = jnp.where(per_joint(take[None])[0], cand_q, q_rec)
        return jnp.minimum(cand_err, err_rec), q_rec

    e0, J0 = eval_s(starts)
    err0 = norms(e0)
    rec0 = record(err0, starts, jnp.full(F, jnp.inf, targets.dtype), starts[0])
    # iterations until solved: 0 when a start already meets the tolerance, the cap if never
    first0 = jnp.where(jnp.all(solved(err0)), 0, iterations).astype(jnp.int32)
    zeros = jnp.zeros((S, F), jnp.int32)
    fresh = jnp.ones((S, F), bool)  # (start, finger) still on its first descent from its start
    state0 = (0, starts, e0, J0, jnp.full((S, F), _LAMBDA0, targets.dtype), zeros, fresh, rec0,
              first0)
    key = jax.random.PRNGKey(_RESTART_SEED)

    def cond(state):
        it, _, e, *_ = state
        return (it < iterations) & ~jnp.all(solved(norms(e)))

    def body(state):
        it, q, e, J, lam, rejected, fresh, rec, first = state
        err = norms(e)
        dq = []
        for k, sl in enumerate(slices):
            step = jax.vmap(_finger_step)(J[:, k, :, sl], e[:, k], lam[:, k], q[:, sl],
                                          jnp.broadcast_to(lo[sl], q[:, sl].shape),
                                          jnp.broadcast_to(hi[sl], q[:, sl].shape))
            dq.append(step)
        # a finger stuck in a local minimum (often against two limits) restarts from a random
        # configuration; the same draws for every problem, so a result does not depend on the batch
        restart = (rejected >= _STALL) & ~solved(err)[None, :]  # (S, F)
        u = jax.random.uniform(jax.random.fold_in(key, it), (S, n_q), targets.dtype)
        q_try = jnp.where(per_joint(restart), lo + u * (hi - lo), q + jnp.concatenate(dq, axis=1))
        q_try = jnp.clip(q_try, lo, hi)  # again: q + (clip(q + dq) - q) can round past a limit
        e_try, J_try = eval_s(q_try)
        better = norms(e_try) < err  # (S, F)
        accept = better | restart
        q = jnp.where(per_joint(accept), q_try, q)
        e = jnp.where(accept[..., None], e_try, e)
        J = jnp.where(accept[..., None, None], J_try, J)
        lam = jnp.where(restart, _LAMBDA0, jnp.where(better, lam * 0.5, lam * 4.0))
        lam = jnp.clip(lam, _LAMBDA_MIN, _LAMBDA_MAX)
        rejected = jnp.where(accept, 0, rejected + 1)
        fresh = fresh & ~restart
        err = norms(e)
        rec = record(jnp.where(fresh, err, jnp.inf), q, *rec)
        first = jnp.where(jnp.all(solved(err)) & (first == iterations), it + 1, first)
        return it + 1, q, e, J, lam, rejected, fresh, rec, first

    _, q, e, _, _, _, _, (err_rec, q_rec), first = jax.lax.while_loop(cond, body, state0)
    err = norms(e)  # (S, F)
    # a solved finger takes the first start (q0 before mid-range) that meets the tolerance: the
    # answer stays near q0 and does not hinge on float noise between two solved starts. An
    # unsolved one (unreachable target) takes the best point of the descents from q0 and
    # mid-range, not of the random restarts, so nearby targets get nearby answers
    ok = err <= tolerance
    pick = jnp.argmax(ok, axis=0)  # (F,)
    q_ok = jnp.concatenate([q[pick[k], sl] for k, sl in enumerate(slices)])
    ok_f = jnp.any(ok, axis=0)
    q_best = jnp.where(per_joint(ok_f[None])[0], q_ok, q_rec)
    tip_err = jnp.where(ok_f, jnp.take_along_axis(err, pick[None], axis=0)[0], err_rec)
    residual = jnp.max(tip_err)
    return IKResult(q=q_best, residual=residual, iterations=first,
                    converged=residual <= tolerance, tip_error=tip_err)


def _check_array(x, name: str, shape_tail: tuple[int, ...]) -> np.ndarray:
    shape = f"(B, {', '.join(map(str, shape_tail))})"
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise InputError(f"{name} must be a float array of shape {shape}") from e
    if a.ndim != 1 + len(shape_tail) or a.shape[1:] != shape_tail or a.shape[0] < 1:
        raise InputError(f"{name} must have shape {shape} with B >= 1, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} must be finite (no NaN or inf)")
    return a


@functools.lru_cache(maxsize=16)
def _compiled_solve_ik(scene: Scene, iterations: int, tolerance: float):
    qbase = jnp.asarray(scene.home_qpos)

    def one(targets, q0):
        return solve_fingertips(scene, qbase.astype(targets.dtype), targets, q0, iterations,
                                tolerance)

    return jax.jit(jax.vmap(one))


def solve_ik(scene: Scene, targets, q0=None, cfg: GraspConfig | None = None) -> IKResult:
    """Batched fingertip IK with every non-finger joint at the `home` keyframe.

    Args:
      scene: from load_scene().
      targets: (B, F, 3) world positions for the tip sites (scene.hand.fingers order), m: F = 5
        on the DexHand.
      q0: (B, J) start (scene.hand.joint_names order), rad; default the home finger pose (J = 21
        on the DexHand).
      cfg: uses cfg.ik_iterations (cap) and cfg.ik_tolerance (m).
    Returns:
      IKResult with q (B, J), residual (B,), iterations (B,), converged (B,), tip_error (B, F).
    """
    cfg = GraspConfig() if cfg is None else cfg
    hand = scene.hand
    t = _check_array(targets, "targets", (hand.n_fingers, 3))
    if q0 is None:
        q = np.broadcast_to(scene.home_fingers, (t.shape[0], hand.n_joints))
    else:
        q = _check_array(q0, "q0", (hand.n_joints,))
        if q.shape[0] != t.shape[0]:
            raise InputError(
                f"q0 must have the batch size of targets ({t.shape[0]}), got {q.shape[0]}")
    fn = _compiled_solve_ik(scene, cfg.ik_iterations, cfg.ik_tolerance)
    dtype = jnp.zeros(()).dtype
    return fn(jnp.asarray(t, dtype), jnp.asarray(q, dtype))
