"""One world's grasp rollout in MuJoCo C (impl="c"): the phases of sim/rollout.py, its closed
loop and per-step bookkeeping on MjData, then the six-axis force test as steps of the same world
(force_sequential.py's rules). sim/c_rollout.py prepares the inputs and runs the worlds on a
pool."""

from __future__ import annotations

import mujoco
import numpy as np

from mjxgrasp.config import GraspConfig
from mjxgrasp.metrics.checks import validate_grasp
from mjxgrasp.metrics.thresholds import lift_passed, state_ok
from mjxgrasp.metrics.wrench import DIRECTION_VECTORS, force_profile, phase_steps
from mjxgrasp.model.scene import Scene
from mjxgrasp.sim import rollout as ro
from mjxgrasp.sim.force_sequential import holds_object, slip_point


def contact_tables(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """(finger (ngeom, ngeom) int: the finger index (hand.palm_index the palm) of a contact
    between those two geoms where one is the object and the other a hand geom, else -1;
    sign (ngeom, ngeom): +1 where the object is the second geom (MuJoCo's normal points from
    geom1 to geom2: into the object), -1 where it is the first)."""
    gf = np.asarray(scene.geom_finger)
    n, o = len(gf), scene.object_geom
    finger = np.full((n, n), -1, np.int64)
    finger[o, gf >= 0] = gf[gf >= 0]
    finger[gf >= 0, o] = gf[gf >= 0]
    sign = np.ones((n, n))
    sign[o, :] = -1.0
    return finger, sign


def _hand_contacts(d: mujoco.MjData, tables, pyramidal: bool):
    """Hand-object contacts of MuJoCo C after a step, as sim/contacts.py reads them from MJX:
    (pos (k, 3), normal into the object (k, 3), finger (k,), normal force (k,)) of the
    penetrating contacts between the object and a hand geom (None: none); a pyramidal cone's
    normal force is the sum of its 2 (dim - 1) edge rows."""
    if d.ncon == 0:
        return None
    c = d.contact
    g = c.geom
    fingers = tables[0][g[:, 0], g[:, 1]]
    keep = (fingers >= 0) & (c.dist < 0)
    if not keep.any():
        return None
    gk = g[keep]
    nrm = c.frame[keep, :3] * tables[1][gk[:, 0], gk[:, 1]][:, None]
    adr = c.efc_address[keep]
    if pyramidal:
        rows = np.maximum(2 * (c.dim[keep] - 1), 1)
        force = np.array([d.efc_force[a:a + r].sum() if a >= 0 else 0.0
                          for a, r in zip(adr, rows)])
    else:
        force = np.where(adr >= 0, d.efc_force[np.maximum(adr, 0)], 0.0)
    return c.pos[keep], nrm, fingers[keep], force


class World:
    """One world's MuJoCo C rollout: what rollout.rollout computes for it, as numpy arrays."""

    def __init__(self, scene: Scene, cfg: GraspConfig, m: mujoco.MjModel, inputs: dict,
                 record: bool):
        self.scene, self.cfg, self.m, self.x, self.record = scene, cfg, m, inputs, record
        self.tl = ro.Timeline.of(cfg)
        self.tables = contact_tables(scene)
        self.pyramidal = m.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL

    def run(self) -> dict:
        """Step the world through the protocol (and the force test); returns dict(state: the
        carry's fields rollout.verdicts reads, traj: fingertips over close and settle, record:
        the replay's inputs or None, force: (margin, passed) under cfg.force_test)."""
        scene, cfg, m, x, tl = self.scene, self.cfg, self.m, self.x, self.tl
        F = scene.hand.n_fingers
        d = mujoco.MjData(m)
        d.qpos[:] = x["qpos0"]
        d.ctrl[scene.wrist_act] = x["wrist_start"]
        d.ctrl[scene.finger_act] = x["q_open"]
        mujoco.mj_forward(m, d)
        qpos, qvel, ctrl, sites = d.qpos, d.qvel, d.ctrl, d.site_xpos
        obj_x, obj_i = d.xpos[scene.object_body], d.xipos[scene.object_body]
        xfrc = d.xfrc_applied[scene.object_body]
        warn = d.warning[mujoco.mjtWarning.mjWARN_BADQACC]
        tip_site, fa, wa = scene.tip_site, scene.finger_act, scene.wrist_act
        wq, oq = np.asarray(scene.wrist_qpos), scene.object_qpos
        lift = cfg.protocol == "lift"
        joint_finger = np.concatenate([np.full(sl.stop - sl.start, k)
                                       for k, sl in enumerate(scene.hand.slices)])
        q_sq, dq = x["q_squeeze"], x["q_overshoot"] - x["q_squeeze"]
        step_alpha = 1.0 / max(1, cfg.close_steps - tl.n_close)

        tips = sites[tip_site].copy()
        alpha = np.zeros(F)
        diverged = False
        tip_start = tip_judge = tips
        path_len = np.zeros(F)
        judge_con, judge_center, z_lift0 = None, np.zeros(3), 0.0
        rise, ref, max_disp = 0.0, np.zeros(3), 0.0
        hold, lost_run, lost_steps = None, 0, 0
        sets = []  # hand-object contacts (pos, normal) of every step from the close on
        traj = np.zeros((tl.judge - tl.close0, F, 3))
        rec = dict(ctrl=np.zeros((tl.total, m.nu)), force=x["force"],
                   object_pos=np.zeros((tl.total, 3))) if self.record else None
        for t in range(tl.total):
            ctrl[fa] = x["q"][t] if t < tl.overshoot0 else q_sq + alpha[joint_finger] * dq
            ctrl[wa] = x["wrist"][t]
            xfrc[:3] = x["force"][t]
            if rec is not None:
                rec["ctrl"][t] = ctrl
            mujoco.mj_step(m, d)
            if not (state_ok(qpos, qvel) and warn.number == 0):
                diverged = True
                break
            if rec is not None:
                rec["object_pos"][t] = qpos[oq:oq + 3]
            if t < tl.close0 - 1:
                continue
            new_tips = sites[tip_site]
            if t == tl.close0 - 1:
                tip_start, tips = new_tips.copy(), new_tips.copy()
                continue
            con = _hand_contacts(d, self.tables, self.pyramidal)
            sets.append(con)
            if t < tl.judge:
                path_len = path_len + np.linalg.norm(new_tips - tips, axis=-1)
                traj[t - tl.close0] = new_tips
                if t >= tl.overshoot0:
                    touching = np.zeros(F, bool)
                    if con is not None:
                        touching[con[2][con[2] < F]] = True
                    alpha = np.where(touching, alpha, np.minimum(alpha + step_alpha, 1.0))
            tips = new_tips.copy()
            if t == tl.judge - 1:
                tip_judge, judge_con = tips, con
                judge_center, z_lift0 = obj_i.copy(), float(obj_x[2])
            if t < tl.lift0:
                continue
            rel = obj_x - qpos[wq] if lift else obj_x.copy()
            if t == tl.pert0 - 1:
                ref, rise = rel, float(obj_x[2]) - z_lift0
            elif t >= tl.pert0:
                max_disp = max(max_disp, float(np.linalg.norm(rel - ref)))
            n_hand = 0 if con is None else len(con[0])
            hold = n_hand if hold is None else min(hold, n_hand)
            lost_run = lost_run + 1 if n_hand == 0 else 0
            lost_steps = max(lost_steps, lost_run)
        state = dict(diverged=diverged, first_valid=self._first_valid(sets), tip_start=tip_start,
                     path_len=path_len, tip_judge=tip_judge, judge=judge_con,
                     judge_center=judge_center, rise=rise, max_disp=max_disp,
                     hold_contacts=hold, lost_steps=lost_steps)
        state["lift_passed"] = bool(lift_passed(cfg, np.float64(rise), np.bool_(diverged)))
        out = dict(state=state, traj=traj, record=rec)
        if cfg.force_test:
            out["force"] = self._force_test(d, state)
        return out

    def _first_valid(self, sets: list) -> int:
        """rollout's first_valid_step from the contact sets of the steps close0, close0 + 1,
        ...: 1 + the first step whose contacts pass Algorithm 1, -1 if none did."""
        k = max([len(c[0]) for c in sets if c is not None], default=0)
        if k < self.cfg.min_contacts:
            return -1
        n = len(sets)
        pos, nrm, mask = np.zeros((n, k, 3)), np.zeros((n, k, 3)), np.zeros((n, k), bool)
        for i, c in enumerate(sets):
            if c is not None:
                j = len(c[0])
                pos[i, :j], nrm[i, :j], mask[i, :j] = c[0], c[1], True
        valid = validate_grasp(pos, nrm, mask, self.cfg).valid
        hit = np.flatnonzero(valid)
        return int(self.tl.close0 + hit[0] + 1) if hit.size else -1

    def _force_test(self, d: mujoco.MjData, s: dict) -> tuple[np.ndarray, np.ndarray]:
        """(margin (6,) N, passed (6,) bool) of the six-axis force test (force_sequential.py's
        rules) from the rollout's final state in d; zeros where it does not apply."""
        scene, cfg, m = self.scene, self.cfg, self.m
        n = len(DIRECTION_VECTORS)
        margin, passed = np.zeros(n), np.zeros(n, bool)
        if not holds_object(cfg, np.bool_(s["lift_passed"]), np.bool_(s["diverged"])):
            return margin, passed
        spec = (mujoco.mjtState.mjSTATE_FULLPHYSICS | mujoco.mjtState.mjSTATE_WARMSTART
                | mujoco.mjtState.mjSTATE_CTRL)
        start = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, d, start, spec)
        ref = slip_point(scene, cfg, d.qpos.copy())
        weight = m.body_mass[scene.object_body] * np.linalg.norm(m.opt.gravity)
        prof = np.asarray(force_profile(np.arange(cfg.force_steps), cfg.force_steps,
                                        cfg.force_required * weight, cfg.force_cap * weight))
        rise, hold, _ = phase_steps(cfg.force_steps)
        warn = d.warning[mujoco.mjtWarning.mjWARN_BADQACC]
        qpos, qvel, xfrc = d.qpos, d.qvel, d.xfrc_applied[scene.object_body]
        slip2 = cfg.force_slip ** 2  # |moved| <= slip, without the square root
        for j, u in enumerate(DIRECTION_VECTORS):
            mujoco.mj_setState(m, d, start, spec)
            d.xfrc_applied[:] = 0.0
            warn.number = 0
            push = prof[:, None] * u
            for k in range(cfg.force_steps):
                xfrc[:3] = push[k]
                mujoco.mj_step(m, d)
                if not (state_ok(qpos, qvel) and warn.number == 0):
                    break
                dx = slip_point(scene, cfg, qpos) - ref
                if not dx @ dx <= slip2:
                    break
                margin[j] = prof[k]
                if k == rise + hold - 1:
                    passed[j] = True
        return margin, passed
