"""One grasp attempt in MJX, written for a single world; evaluate.py vmaps it over worlds.

Phases (steps at 240 Hz, lengths from GraspConfig):
  approach  fingers open to the pre-grasp pose, then the wrist descends onto its pre-grasp pose
  close     fingertips follow straight lines to their squeeze targets (IK waypoints); a finger
            that got there without touching the object keeps going inward, up to max_overshoot
  settle    the squeeze is held; at its end the grasp is judged (Algorithm 1, metrics)
  lift      ("lift" protocol) the wrist rises lift_height, then holds
  perturb   Algorithm 2: a force U(-F, F)^3 on the object each step
Everything runs in one lax.scan; the phase is a function of the step index. With
cfg.force_test the six-axis force test (wrench.py, `force_test_stage`, compiled apart by
evaluate.py) then starts from the final state.
Under impl="warp" the IK and plan use the MJX-JAX model and the steps an MJX-Warp one
(warp_backend.py: contacts of all worlds in one buffer, overflow reporting).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from mjxgrasp import planner
from mjxgrasp.checks import validate_grasp
from mjxgrasp.config import GraspConfig
from mjxgrasp.constants import FINGER_JOINT_SLICES, FINGERS
from mjxgrasp.contacts import finger_touching, hand_contacts
from mjxgrasp.failures import FAILURE_CODES, judge
from mjxgrasp.finger_kinematics import tip_kinematics
from mjxgrasp.ik import solve_fingertips
from mjxgrasp.quality import ferrari_canny
from mjxgrasp.scene import BATCHED_FIELDS, Scene, resting_object_qpos
from mjxgrasp.warp_backend import (STATE_FIELDS, WarpSim, buffer_overflow, empty_data,
                                   freeze_state, tile_fields, world_contacts_rows, world_usage)
from mjxgrasp.wrench import DIRECTION_VECTORS, force_test

N_WAYPOINTS = 6  # IK points along each fingertip's straight path (pre-grasp -> contact)
CLOSE_FRACTION = 0.75  # share of close_steps spent on the straight paths; the rest overshoots
MAX_SPEED = 50.0  # m/s or rad/s: a larger |qvel| counts as a diverged simulation


@dataclasses.dataclass(frozen=True)
class Timeline:
    """Step indices of the phases (static)."""

    close0: int
    judge: int  # the grasp is judged after this many steps
    lift0: int
    lift1: int
    pert0: int
    total: int

    @staticmethod
    def of(cfg: GraspConfig) -> "Timeline":
        close0 = cfg.approach_steps
        judge = close0 + cfg.close_steps + cfg.settle_steps
        if cfg.protocol == "lift":
            lift1 = judge + cfg.lift_steps
            pert0 = lift1 + cfg.hold_steps
        else:
            lift1 = pert0 = judge
        return Timeline(close0, judge, judge, lift1, pert0, pert0 + cfg.perturb_steps)


def _smooth(x):
    """Smoothstep on [0, 1] (zero velocity at both ends)."""
    x = jnp.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def _finger_mask(values):  # (5,) per finger -> (21,) per joint
    return jnp.concatenate([jnp.broadcast_to(values[k], (s.stop - s.start,))
                            for k, s in enumerate(FINGER_JOINT_SLICES[f] for f in FINGERS)])


def plan_and_solve(scene: Scene, m: mjx.Model, size, cfg: GraspConfig):
    """The grasp plan and its joint-space path: (plan dict, path (K+2, 21), IK summary).

    The path runs through IK solutions along each fingertip's straight line from its pre-grasp
    to its contact target, then to the squeeze pose: the joint offset whose position servos
    press the fingertip along the inward normal only (dq = K^-1 J^T n f, with f such that the
    commanded tip displacement along n is cfg.squeeze), so the squeeze neither slides nor rolls
    the pad along the surface. The overshoot pose extends that offset by max_overshoot.
    Tip positions and Jacobians come from the fingers' own chains (finger_kinematics.py): `m`
    is not read, the hand's kinematics being the same in every world's model.
    """
    del m
    scene = planner.strategy_scene(scene, cfg.grasp_strategy)
    dt = size.dtype

    def qbase_of(wrist):
        qbase = jnp.asarray(scene.home_qpos, dt)
        qbase = qbase.at[scene.wrist_qpos].set(wrist)
        return qbase.at[scene.object_qpos:scene.object_qpos + 7].set(resting_object_qpos(size))

    # thumb_over: one wrist for every thumb depth; opposition: the wrist follows the depth
    fixed = (qbase_of(planner.plan_grasp(scene, size, cfg)["wrist"])
             if cfg.grasp_strategy == "thumb_over" else None)

    def attempt(depth):
        plan = planner.plan_grasp(scene, size, cfg, depth)
        qbase = qbase_of(plan["wrist"]) if fixed is None else fixed

        def ik(targets, q0):
            return solve_fingertips(scene, qbase, targets, q0, cfg.ik_iterations,
                                    cfg.ik_tolerance)

        pre = ik(plan["pregrasp"], plan["q_open"])
        s = jnp.linspace(0.0, 1.0, N_WAYPOINTS + 1, dtype=dt)[1:]  # pre-grasp -> contact
        line = plan["pregrasp"][None] + s[:, None, None] * (plan["contact"] - plan["pregrasp"])[None]
        return plan, pre, jax.vmap(ik, in_axes=(0, None))(line, pre.q)

    # every candidate depth at once; keep the first that the IK solves, else the closest
    plans, pres, solss = jax.vmap(attempt)(jnp.asarray(planner.plan_depths(cfg), dt))
    ok = pres.converged & solss.converged[:, -1]
    err = jnp.maximum(pres.residual, solss.residual[:, -1])
    pick = jnp.where(jnp.any(ok), jnp.argmax(ok), jnp.argmin(err))
    plan, pre, sols = jax.tree_util.tree_map(lambda x: x[pick], (plans, pres, solss))
    qbase = qbase_of(plan["wrist"]) if fixed is None else fixed
    q_contact = sols.q[-1]

    J = tip_kinematics(scene, qbase, q_contact)[1]  # (5, 3, 21)
    kp = jnp.asarray(scene.mj_model.actuator_gainprm[scene.finger_act, 0], dt)  # (21,) N m/rad
    lo = jnp.asarray(scene.finger_lower, dt)
    hi = jnp.asarray(scene.finger_upper, dt)
    dq = []
    for k, sl in enumerate(FINGER_JOINT_SLICES[f] for f in FINGERS):
        Jk, n = J[k][:, sl], plan["inward"][k]
        u = (Jk.T @ n) / kp[sl]  # joint offset per newton along n
        dq.append(u * cfg.squeeze / jnp.maximum(n @ Jk @ u, 1e-9))
    dq = jnp.concatenate(dq)
    q_squeeze = jnp.clip(q_contact + dq, lo, hi)
    extend = (cfg.squeeze + cfg.max_overshoot) / max(cfg.squeeze, 1e-6)
    path = jnp.concatenate([pre.q[None], sols.q, q_squeeze[None]])  # (K+2, 21)
    summary = dict(
        converged=pre.converged & sols.converged[-1],
        residual=jnp.maximum(pre.residual, sols.residual[-1]),
        # usable: every contact target within a pad radius of where the IK put its tip (the
        # pad then still presses on the planned face, whatever the tolerance)
        usable=jnp.all(sols.tip_error[-1] <= jnp.asarray(scene.pad_radius, dt)),
        q_overshoot=jnp.clip(q_contact + dq * extend, lo, hi),
    )
    return plan, path, summary


def _path_point(path, s):
    """Joint angles at fraction s in [0, 1] of a piecewise-linear path (K+1, 21)."""
    k = path.shape[0] - 1
    x = jnp.clip(s, 0.0, 1.0) * k
    i = jnp.minimum(jnp.floor(x).astype(jnp.int32), k - 1)
    f = x - i
    return path[i] * (1 - f) + path[i + 1] * f


def rollout(scene: Scene, m: mjx.Model, size: jax.Array, seed: jax.Array, cfg: GraspConfig,
            record_controls: bool = False, planned=None, sim: WarpSim | None = None):
    """Run one grasp attempt; returns a dict of per-world results (see evaluate.GraspResult).

    `planned` is plan_and_solve's output for this world when it was computed beforehand
    (evaluate.py does, in a separately compiled stage); None computes it here.
    With `sim` (impl="warp") `m` is this world's MJX-Warp model and `planned` is required (the
    planning stage computes it); the dict then also holds `overflow` () bool:
    a contact or constraint buffer overflowed (see warp_backend); such a world is diverged.
    `final_state` (a dict of the Data fields qpos, qvel, act, qacc_warmstart, time, ctrl) is
    where the force test (force_test_stage) starts; cfg.force_test is not read here.

    With record_controls (static) the dict also holds what a replay in MuJoCo C needs:
    `qpos0` (nq,), `ctrl` (T, nu) and `force` (T, 3), the force on the object at each step, and
    `object_pos` (T, 3), the object's position after each step (for comparing trajectories).
    """
    if sim is not None and planned is None:
        raise ValueError("rollout: sim (impl='warp') needs `planned` (plan_and_solve on the "
                         "MJX-JAX model)")
    scene = planner.strategy_scene(scene, cfg.grasp_strategy)
    tl = Timeline.of(cfg)
    dt = size.dtype
    plan, path, ik = plan_and_solve(scene, m, size, cfg) if planned is None else planned
    q_open, q_pre, q_sq = plan["q_open"], path[0], path[-1]
    q_over = ik["q_overshoot"]
    wrist_start, wrist = plan["wrist_start"], plan["wrist"]
    key = jax.random.PRNGKey(seed)
    obj_q = scene.object_qpos
    obj_b = scene.object_body
    n_close = max(1, int(round(CLOSE_FRACTION * cfg.close_steps)))
    n_overshoot = max(1, cfg.close_steps - n_close)

    qpos0 = jnp.asarray(scene.home_qpos, dt)
    qpos0 = qpos0.at[scene.wrist_qpos].set(wrist_start)
    qpos0 = qpos0.at[scene.finger_qpos].set(q_open)
    qpos0 = qpos0.at[obj_q:obj_q + 7].set(resting_object_qpos(size))
    d0 = mjx.make_data(m) if sim is None else empty_data(scene, sim.cap.naconmax, sim.cap.njmax)
    d0 = d0.replace(qpos=qpos0, ctrl=d0.ctrl.at[scene.wrist_act].set(wrist_start)
                    .at[scene.finger_act].set(q_open))
    d0 = mjx.forward(m, d0)
    tips0 = d0.site_xpos[scene.tip_site]

    zeros5 = jnp.zeros(5, dt)
    n_con = d0._impl.contact.dist.shape[0] if sim is None else sim.cap.hand_slots
    warp_carry = {} if sim is None else dict(overflow=jnp.array(False),
                                             peak_contacts=jnp.array(0, jnp.int32),
                                             peak_rows=jnp.array(0, jnp.int32))
    carry0 = dict(**warp_carry,
        d=d0, alpha=zeros5, diverged=jnp.array(False), first_valid=jnp.array(-1, jnp.int32),
        tip_prev=tips0, tip_start=tips0, path_len=zeros5, tip_judge=tips0,
        judge_pos=jnp.zeros((n_con, 3), dt), judge_normal=jnp.zeros((n_con, 3), dt),
        judge_mask=jnp.zeros(n_con, bool), judge_force=jnp.zeros(n_con, dt),
        judge_center=jnp.zeros(3, dt),
        z_lift0=jnp.zeros((), dt), rise=jnp.zeros((), dt), ref=jnp.zeros(3, dt),
        max_disp=jnp.zeros((), dt), hold_contacts=jnp.array(n_con, jnp.int32),
    )

    def controls(t, alpha):
        a = t / cfg.approach_steps
        q_app = q_open + (q_pre - q_open) * _smooth(a / 0.3)
        q_close = _path_point(path, (t - tl.close0 + 1) / n_close)
        q_hold = q_sq + _finger_mask(alpha) * (q_over - q_sq)
        q = jnp.where(t < tl.close0, q_app,
                      jnp.where(t < tl.close0 + n_close, q_close, q_hold))
        z = wrist_start[2] + (wrist[2] - wrist_start[2]) * _smooth((a - 0.3) / 0.4)
        z = jnp.where(t < tl.close0, z, wrist[2])
        z = z + cfg.lift_height * _smooth((t - tl.lift0 + 1) / max(cfg.lift_steps, 1)) * (
            cfg.protocol == "lift")
        return q, jnp.stack([wrist[0], wrist[1], z])

    def step(carry, t):
        d = carry["d"]
        q_cmd, w_cmd = controls(t, carry["alpha"])
        ctrl = d.ctrl.at[scene.finger_act].set(q_cmd).at[scene.wrist_act].set(w_cmd)
        force = jax.random.uniform(jax.random.fold_in(key, t), (3,), dt,
                                   -cfg.perturb_force, cfg.perturb_force)
        force = jnp.where(t >= tl.pert0, force, 0.0)
        d_new = mjx.step(m, d.replace(ctrl=ctrl, xfrc_applied=d.xfrc_applied.at[obj_b, :3]
                                      .set(force)))
        ok = (jnp.all(jnp.isfinite(d_new.qpos)) & jnp.all(jnp.isfinite(d_new.qvel))
              & (jnp.max(jnp.abs(d_new.qvel)) < MAX_SPEED))
        warp_new, slots = {}, None
        if sim is not None:
            wc = world_contacts_rows(scene, d_new, sim.cap)
            slots = wc.slots
            warp_new["overflow"] = carry["overflow"] | buffer_overflow(d_new) | wc.truncated
            ok = ok & ~warp_new["overflow"]  # dropped contacts: nothing after is trusted
            n_con, n_rows = world_usage(d_new, sim.cap)
            warp_new["peak_contacts"] = jnp.maximum(carry["peak_contacts"], n_con)
            warp_new["peak_rows"] = jnp.maximum(carry["peak_rows"], n_rows)
        diverged = carry["diverged"] | ~ok
        # a diverged world is frozen at its last finite state so nothing non-finite spreads.
        # MJX-Warp: only the state fields (the rest is recomputed from them at the next step;
        # the shared contact buffer must keep no per-world dimension); MJX-JAX: all of Data.
        d_new = d_new.where(diverged, d) if sim is None else freeze_state(d_new, d, diverged)

        con = hand_contacts(scene, d_new, slots)
        touching = finger_touching(con)
        tips = d_new.site_xpos[scene.tip_site]
        overshooting = t >= tl.close0 + n_close
        alpha = jnp.where(overshooting & ~touching & (t < tl.judge),
                          jnp.minimum(carry["alpha"] + 1.0 / n_overshoot, 1.0), carry["alpha"])

        valid = validate_grasp(con.pos, con.normal, con.mask, cfg).valid
        first_valid = jnp.where((carry["first_valid"] < 0) & valid & (t >= tl.close0),
                                t + 1, carry["first_valid"])
        closing = (t >= tl.close0) & (t < tl.judge)
        step_len = jnp.linalg.norm(tips - carry["tip_prev"], axis=-1)
        at_judge = t == tl.judge - 1
        obj_pos = d_new.xpos[obj_b]
        hand_pos = d_new.qpos[scene.wrist_qpos]
        rel = obj_pos - hand_pos if cfg.protocol == "lift" else obj_pos
        at_pert = t == tl.pert0 - 1
        ref = jnp.where(at_pert, rel, carry["ref"])
        in_pert = t >= tl.pert0
        disp = jnp.where(in_pert, jnp.linalg.norm(rel - ref), 0.0)

        new = dict(
            **warp_new, d=d_new, alpha=alpha, diverged=diverged, first_valid=first_valid,
            tip_prev=tips,
            tip_start=jnp.where(t == tl.close0 - 1, tips, carry["tip_start"]),
            path_len=carry["path_len"] + jnp.where(closing, step_len, 0.0),
            tip_judge=jnp.where(at_judge, tips, carry["tip_judge"]),
            judge_pos=jnp.where(at_judge, con.pos, carry["judge_pos"]),
            judge_normal=jnp.where(at_judge, con.normal, carry["judge_normal"]),
            judge_mask=jnp.where(at_judge, con.mask, carry["judge_mask"]),
            judge_force=jnp.where(at_judge, con.force, carry["judge_force"]),
            judge_center=jnp.where(at_judge, d_new.xipos[obj_b], carry["judge_center"]),
            z_lift0=jnp.where(at_judge, obj_pos[2], carry["z_lift0"]),
            rise=jnp.where(at_pert, obj_pos[2] - carry["z_lift0"], carry["rise"]),
            ref=ref,
            max_disp=jnp.maximum(carry["max_disp"], disp),
            # fewest hand-object contacts after the judged grasp (lift, hold, perturbation):
            # 0 means the object was let go and caught again, a grip the engines may not share
            hold_contacts=jnp.where(t >= tl.lift0,
                                    jnp.minimum(carry["hold_contacts"],
                                                jnp.sum(con.mask, dtype=jnp.int32)),
                                    carry["hold_contacts"]),
        )
        obj_now = d_new.qpos[obj_q:obj_q + 3]
        return new, (tips, ctrl, force, obj_now) if record_controls else tips

    carry, ys = jax.lax.scan(step, carry0, jnp.arange(tl.total, dtype=jnp.int32))
    out = _verdicts(scene, cfg, tl, plan, ik, carry, ys[0] if record_controls else ys, m, size)
    if sim is not None:
        out.update(overflow=carry["overflow"], peak_contacts=carry["peak_contacts"],
                   peak_rows=carry["peak_rows"])
    # what the force test (force_test, compiled apart) starts from; ctrl stays as last applied
    out["final_state"] = {f: getattr(carry["d"], f) for f in (*STATE_FIELDS, "ctrl")}
    if record_controls:
        out.update(qpos0=qpos0, ctrl=ys[1], force=ys[2], object_pos=ys[3])
    return out


def holds_object(cfg: GraspConfig, lift_passed: jax.Array, diverged: jax.Array) -> jax.Array:
    """Whether the force test applies to a world (any shape): under "lift" the object must be
    in the hand after the lift; under "paper" it rests on the table. A diverged world never."""
    return ~diverged & (lift_passed if cfg.protocol == "lift" else True)


def force_test_stage(scene: Scene, cfg: GraspConfig, m: mjx.Model, state: dict,
                     lift_passed: jax.Array, diverged: jax.Array, sim: WarpSim | None = None):
    """The six-axis force test (wrench.py) of one world from its rollout's final state.

    `state` is rollout's `final_state` (qpos, qvel, act, qacc_warmstart, time, ctrl): everything
    MuJoCo computes a step from, so the test starts where the rollout ended; it is compiled
    apart from the rollout, and a config without the test shares the rollout's compile.
    Under "lift" an object that is not in the hand (lift failed) holds nothing: margins 0, test
    failed; under "paper" the object is on the table, which takes part (a push down always holds).

    Under impl="warp" (`sim`) the six copies of a world are six MJX-Warp worlds: they step in
    Data with 6 x naconmax contact slots, each with its own copy of the world's object fields.
    Returns dict(force_margin (6,) N, wrench_test_passed () bool[, force_overflow () bool: a
    copy overflowed a buffer, under warp]).
    """
    obj_q = scene.object_qpos
    wrist = np.asarray(scene.wrist_qpos)

    def rel(q):  # the object relative to the hand under "lift", to the world on the table
        p = q[obj_q:obj_q + 3]
        return p - q[wrist] if cfg.protocol == "lift" else p

    weight = m.body_mass[scene.object_body] * jnp.linalg.norm(m.opt.gravity)
    args = (scene.object_body, rel, cfg.force_required * weight, cfg.force_cap * weight,
            cfg.force_steps, cfg.force_slip, MAX_SPEED)
    ok = holds_object(cfg, lift_passed, diverged)
    if sim is None:
        margin, passed = force_test(m, mjx.make_data(m).replace(**state), *args)
        extra = {}
    else:
        n = len(DIRECTION_VECTORS)
        d = empty_data(scene, n * sim.cap.naconmax, sim.cap.njmax).replace(**state)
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


def _verdicts(scene, cfg, tl, plan, ik, c, traj, m, size):
    unit = validate_grasp(c["judge_pos"], c["judge_normal"], c["judge_mask"], cfg)
    weighted = validate_grasp(c["judge_pos"], c["judge_normal"], c["judge_mask"], cfg,
                              weights=c["judge_force"])
    grasp_valid = weighted.valid if cfg.normal_weighting == "force" else unit.valid
    diverged = c["diverged"]
    perturbation_passed = (c["max_disp"] <= cfg.max_displacement) & ~diverged
    err_xyz = c["tip_judge"] - plan["contact"]
    err = jnp.linalg.norm(err_xyz, axis=-1)
    moved = jnp.linalg.norm(c["tip_judge"] - c["tip_start"], axis=-1)
    if cfg.protocol == "lift":
        lift_passed = (c["rise"] >= cfg.lift_height - cfg.max_lift_slip) & ~diverged
    else:
        lift_passed = jnp.array(False)
    # Ferrari-Canny Q1 of the judged contacts at the configured friction; torques are scaled
    # by the object's circumscribed radius so Q1 is comparable across object sizes.
    radius = jnp.linalg.norm(size) / 2 if scene.object_shape == "box" else scene.shape.rbound(size)
    q1 = ferrari_canny(c["judge_pos"], c["judge_normal"], c["judge_mask"],
                       friction=m.geom_friction[scene.object_geom, 0], center=c["judge_center"],
                       radius=radius)
    out = dict(
        reach_success=err < cfg.reach_threshold,
        ik_converged=ik["converged"],
        ik_residual=ik["residual"],
        plan_usable=ik["usable"],
        contact_count=unit.count,
        contact_spread=unit.spread,
        normal_sum_norm=unit.normal_sum_norm,
        normal_sum_norm_force=weighted.normal_sum_norm,
        grasp_valid=grasp_valid,
        perturbation_passed=perturbation_passed,
        max_displacement=c["max_disp"],
        lift_passed=lift_passed,
        object_rise=c["rise"],
        diverged=diverged,
        first_valid_step=c["first_valid"],
        q1=jnp.where(diverged, 0.0, q1),
        hold_contacts=c["hold_contacts"],
        fingertip_error=err,
        fingertip_error_xyz=err_xyz,
        total_movement=c["path_len"],
        movement_efficiency=moved / (c["path_len"] + 1e-6),
        judge_contacts=(c["judge_pos"], c["judge_normal"], c["judge_mask"]),
    )
    out["success"], out["failure"] = judge(out, cfg)  # failures.py: the checks of cfg
    # Recorded always (evaluate_grasp drops it unless asked) so that one compiled function
    # serves both settings of record_trajectory.
    out["trajectory"] = traj[tl.close0:tl.judge]
    return out
