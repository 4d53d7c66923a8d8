"""The grasp stage: the planner's contact targets and their IK, as one joint-space path per world.

`plan_and_solve(scene, m, size, cfg)` is what the rollout follows (evaluate.py compiles it as its
own stage); it reads only the hand's kinematics and the object's size, not the physics.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from mujoco import mjx

from mjxgrasp.config import GraspConfig
from mjxgrasp.grasp import planner
from mjxgrasp.grasp.params import as_dict
from mjxgrasp.grasp.ik import solve_fingertips
from mjxgrasp.model.finger_kinematics import tip_kinematics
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

    def attempt(depth):
        plan = planner.plan_grasp(scene, size, cfg, depth, p)
        qbase = qbase_of(plan["wrist"]) if fixed is None else fixed

        def ik(targets, q0):
            return solve_fingertips(scene, qbase, targets, q0, cfg.ik_iterations,
                                    cfg.ik_tolerance)

        pre = ik(plan["pregrasp"], plan["q_open"])
        s = jnp.linspace(0.0, 1.0, N_WAYPOINTS + 1, dtype=dt)[1:]  # pre-grasp -> contact
        line = plan["pregrasp"][None] + s[:, None, None] * (plan["contact"] - plan["pregrasp"])[None]
        return plan, pre, jax.vmap(ik, in_axes=(0, None))(line, pre.q)

    # every candidate depth at once; keep the first that the IK solves, else the closest
    plans, pres, solss = jax.vmap(attempt)(jnp.asarray(planner.plan_depths(scene, cfg), dt))
    ok = pres.converged & solss.converged[:, -1]
    err = jnp.maximum(pres.residual, solss.residual[:, -1])
    pick = jnp.where(jnp.any(ok), jnp.argmax(ok), jnp.argmin(err))
    plan, pre, sols = jax.tree_util.tree_map(lambda x: x[pick], (plans, pres, solss))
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
