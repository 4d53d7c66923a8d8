"""The grasp stage: the planner's contact targets and their IK, as one joint-space path per world.

`plan_and_solve(scene, m, size, cfg)` is what the rollout follows (evaluate.py compiles it as its
own stage); it reads only the hand's kinematics and the object's size, not the physics.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from mjxgrasp.config import GraspConfig
from mjxgrasp.grasp import planner
from mjxgrasp.grasp.params import as_dict
from mjxgrasp.grasp.ik import solve_fingertips
from mjxgrasp.grasp.finger_kinematics import tip_kinematics
from mjxgrasp.model.scene import Scene, resting_object_qpos

N_WAYPOINTS = 6  # IK points along each fingertip's straight path (pre-grasp -> contact)


def plan_and_solve(scene: Scene, m: mjx.Model, size, cfg: GraspConfig, params=None):
    """The grasp plan and its joint-space path: (plan dict, path (K+2, J), IK summary).

    The path runs through IK solutions along each fingertip's straight line from its pre-grasp
    to its contact target, then to the squeeze pose: the joint offset whose position servos
    press the fingertip along the inward normal only (dq = K^-1 J^T n f, with f such that the
    commanded tip displacement along n is cfg.squeeze), so the squeeze neither slides nor rolls
    the pad along the surface. The overshoot pose extends that offset by max_overshoot.
    Tip positions and Jacobians come from the fingers' own chains (finger_kinematics.py): `m`
    is not read, the hand's kinematics being the same in every world's model.
    `params` (P,) is this world's row of mjxgrasp.grasp.params (traced); None: today's grasp.
    """
    del m
    scene = planner.strategy_scene(scene, cfg.grasp_strategy)
    dt = size.dtype
    p = None if params is None else as_dict(jnp.asarray(params, dt))
    squeeze = cfg.squeeze if p is None else p["squeeze"]
    overshoot = cfg.max_overshoot if p is None else p["overshoot"]

    def qbase_of(wrist):
        qbase = jnp.asarray(scene.home_qpos, dt)
        qbase = qbase.at[scene.wrist_qpos].set(wrist)
        return qbase.at[scene.object_qpos:scene.object_qpos + 7].set(resting_object_qpos(size))

    # thumb_over: one wrist for every thumb depth; opposition: the wrist follows the depth
    fixed = (qbase_of(planner.plan_grasp(scene, size, cfg, params=p)["wrist"])
             if cfg.grasp_strategy == "thumb_over" else None)

    depths = jnp.asarray(planner.plan_depths(scene, cfg), dt)
    plan, pre, sols = _solve_path(scene, cfg, size, p, depths, qbase_of, fixed)
    qbase = qbase_of(plan["wrist"]) if fixed is None else fixed
    q_contact = sols.q[-1]

    J = tip_kinematics(scene, qbase, q_contact)[1]  # (F, 3, J)
    kp = jnp.asarray(scene.mj_model.actuator_gainprm[scene.finger_act, 0], dt)  # (J,) N m/rad
    lo = jnp.asarray(scene.finger_lower, dt)
    hi = jnp.asarray(scene.finger_upper, dt)
    dq = []
    for k, sl in enumerate(scene.hand.slices):
        Jk, n = J[k][:, sl], plan["inward"][k]
        u = (Jk.T @ n) / kp[sl]  # joint offset per newton along n
        dq.append(u * squeeze / jnp.maximum(n @ Jk @ u, 1e-9))
    dq = jnp.concatenate(dq)
    q_squeeze = jnp.clip(q_contact + dq, lo, hi)
    extend = ((squeeze + overshoot) / max(squeeze, 1e-6) if p is None
              else (squeeze + overshoot) / jnp.maximum(squeeze, 1e-6))
    path = jnp.concatenate([pre.q[None], sols.q, q_squeeze[None]])  # (K+2, J)
    summary = dict(
        converged=pre.converged & sols.converged[-1],
        residual=jnp.maximum(pre.residual, sols.residual[-1]),
        # usable: every contact target within a pad radius of where the IK put its tip (the
        # pad then still presses on the planned face, whatever the tolerance)
        usable=jnp.all(sols.tip_error[-1] <= jnp.asarray(scene.pad_radius, dt)),
        q_overshoot=jnp.clip(q_contact + dq * extend, lo, hi),
    )
    return plan, path, summary


def _solve_path(scene: Scene, cfg: GraspConfig, size, p, depths, qbase_of, fixed):
    """The plan at the first of `depths` that the IK solves (at the pre-grasp and at the
    contact), else at the one of the smallest error: (plan, pre-grasp IKResult, IKResult of
    the line's points (N_WAYPOINTS, ...))."""
    dt = size.dtype
    if depths.shape[0] > 1:
        plans = jax.vmap(lambda d: planner.plan_grasp(scene, size, cfg, d, p))(depths)
        qbases = (jax.vmap(qbase_of)(plans["wrist"]) if fixed is None
                  else jnp.broadcast_to(fixed, (depths.shape[0],) + fixed.shape))
        return _choose_depth(scene, cfg, plans, qbases, jax.vmap(lambda pl: _line(pl, dt))(plans))

    def attempt(depth):  # one depth: its whole line at once
        plan = planner.plan_grasp(scene, size, cfg, depth, p)
        qbase = qbase_of(plan["wrist"]) if fixed is None else fixed
        pre = _ik(scene, cfg, qbase, plan["pregrasp"], plan["q_open"])
        return plan, pre, jax.vmap(lambda t: _ik(scene, cfg, qbase, t, pre.q))(_line(plan, dt))

    # the one depth as a batch of one and "picked" like several: XLA's fusions, and with them
    # the rounding of the squeeze's small products, follow the whole program
    plans, pres, sols = jax.vmap(attempt)(depths)
    pick = _pick(pres, jax.tree_util.tree_map(lambda x: x[:, -1], sols), 1)
    return jax.tree_util.tree_map(lambda x: x[pick], (plans, pres, sols))


def _choose_depth(scene: Scene, cfg: GraspConfig, plans, qbases, lines):
    """_solve_path's choice among several depths, in three rounds of one batch of IK problems:
    every depth's pre-grasp, then every depth's contact (from its pre-grasp's answer), then the
    line's other points at the chosen depth alone (from its pre-grasp's answer).

    Each IK problem is its own (batched, it stops at its own tolerance), so the answers are
    those of solving every depth's whole line at once, for about half the problems; the rounds
    share one compiled loop (its trip count read from the data, so that it is not unrolled)."""
    D, W = lines.shape[0], N_WAYPOINTS - 1
    K = max(D, W)  # problems a round
    rows, points = np.arange(K) % D, np.arange(K) % W

    def body(c):
        r, problem, outs = c
        out = jax.vmap(lambda qb, t, q0: _ik(scene, cfg, qb, t, q0))(*problem)
        outs = jax.tree_util.tree_map(lambda a, o: a.at[r].set(o), outs, out)
        k = _pick(jax.tree_util.tree_map(lambda a: a[0], outs), out, D)
        contact = (qbases[rows], lines[rows, -1], out.q)  # after round 0
        rest = (jnp.broadcast_to(qbases[k], (K,) + qbases.shape[1:]), lines[k][points],
                jnp.broadcast_to(outs.q[0, k], (K,) + outs.q.shape[2:]))  # after round 1
        return r + 1, jax.tree_util.tree_map(lambda a, b: jnp.where(r == 0, a, b), contact,
                                             rest), outs

    first = (qbases[rows], plans["pregrasp"][rows], plans["q_open"][rows])
    shapes = jax.eval_shape(jax.vmap(lambda qb, t, q0: _ik(scene, cfg, qb, t, q0)), *first)
    outs = jax.tree_util.tree_map(lambda s: jnp.zeros((3,) + s.shape, s.dtype), shapes)
    # 3 rounds (a non-finite plan runs a 4th, whose answers are dropped): a trip count that XLA
    # cannot read off the program, which it would otherwise rewrite (compiling longer)
    rounds = jnp.where(jnp.isfinite(lines[0, 0, 0, 0]), 3, 4)
    outs = jax.lax.while_loop(lambda c: c[0] < rounds, body, (jnp.int32(0), first, outs))[2]
    pres, ends, inner = (jax.tree_util.tree_map(lambda a: a[i], outs) for i in range(3))
    k = _pick(pres, ends, D)
    sols = jax.tree_util.tree_map(lambda i, e: jnp.concatenate([i[:W], e[k][None]]), inner, ends)
    return jax.tree_util.tree_map(lambda x: x[k], (plans, pres)) + (sols,)


def _pick(pres, ends, D: int):
    """The first of the D depths whose pre-grasp and contact IK (IKResults, leading dim >= D)
    both converged, else the one of the smallest larger residual."""
    ok = pres.converged[:D] & ends.converged[:D]
    err = jnp.maximum(pres.residual[:D], ends.residual[:D])
    return jnp.where(jnp.any(ok), jnp.argmax(ok), jnp.argmin(err))


def _ik(scene: Scene, cfg: GraspConfig, qbase, targets, q0):
    """solve_fingertips of targets (F, 3) from q0 (J,), every other joint at qbase (nq,)."""
    return solve_fingertips(scene, qbase, targets, q0, cfg.ik_iterations, cfg.ik_tolerance)


def _line(plan: dict, dt) -> jax.Array:
    """(N_WAYPOINTS, F, 3) the IK points along each fingertip's straight line from its
    pre-grasp to its contact target (the last one on the target), m."""
    s = jnp.linspace(0.0, 1.0, N_WAYPOINTS + 1, dtype=dt)[1:]
    return plan["pregrasp"][None] + s[:, None, None] * (plan["contact"] - plan["pregrasp"])[None]
