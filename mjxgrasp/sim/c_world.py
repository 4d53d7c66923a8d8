"""One world's grasp rollout in MuJoCo C (impl="c"): the phases of sim/rollout.py, its closed
loop and per-step bookkeeping, then the six-axis force test (force_sequential.py's rules).

The open-loop stretches (approach and straight close; lift, hold and perturbation; each force
direction) run in `mujoco.rollout`, which steps in C without the GIL and returns every step's
state and sensors; only the overshoot, whose finger targets follow each step's contacts, steps
one mj_step at a time from Python. What the bookkeeping reads per step comes from sensors the
world's model carries (add_sensors): the fingertip sites, the object's frame and centre of
mass, and the hand-object contacts (position, normal into the object, normal force, depth) per
finger and the palm (readings: bookkeeping.Readings). The bookkeeping is then computed over all
steps at once by sim/bookkeeping.py's trajectory forms (carry_over), the rules the MJX scan
applies per step. sim/c_rollout.py prepares the inputs and runs the worlds on a pool."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from mjxgrasp.config import GraspConfig
from mjxgrasp.metrics.thresholds import lift_passed, states_ok
from mjxgrasp.metrics.wrench import DIRECTION_VECTORS, force_profile, phase_steps
from mjxgrasp.model.scene import Scene
from mjxgrasp.sim import bookkeeping as bk
from mjxgrasp.sim import rollout as ro
from mjxgrasp.sim.contacts import HandContacts, active
from mjxgrasp.sim.force_sequential import holds_object, slip_point

_FIELDS = mujoco.mjtConDataField
# per contact slot: found (1), force in the contact frame (3), dist (1), pos (3), normal (3)
_CONTACT_DATA = sum(1 << int(f) for f in (_FIELDS.mjCONDATA_FOUND, _FIELDS.mjCONDATA_FORCE,
                                           _FIELDS.mjCONDATA_DIST, _FIELDS.mjCONDATA_POS,
                                           _FIELDS.mjCONDATA_NORMAL))
_SLOT = 11
FIRST_SLOTS = 8  # contacts a contact sensor reports at first; a world that fills one reruns
_CONTROL = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_XFRC_APPLIED
_STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS  # mujoco.rollout's state: time, qpos, qvel, ...
assert (int(mujoco.mjtState.mjSTATE_TIME), int(mujoco.mjtState.mjSTATE_QPOS),
        int(mujoco.mjtState.mjSTATE_QVEL)) == (1, 2, 4)  # the state's first fields, in order


def add_sensors(scene: Scene, slots: int):
    """An MjSpec edit (c_model's `edit`) adding the sensors World reads: contact sensors of
    up to `slots` contacts between the object geom and each finger's subtree and the palm
    body, framepos of each fingertip site, of the object's frame and its centre of mass."""
    hand = scene.hand
    obj = mujoco.mj_id2name(scene.mj_model, mujoco.mjtObj.mjOBJ_BODY, scene.object_body)
    contact = mujoco.mjtSensor.mjSENS_CONTACT
    O = mujoco.mjtObj

    def edit(spec):
        for k, root in enumerate(hand.roots):
            spec.add_sensor(name=f"mjxgrasp_contact_{k}", type=contact, objtype=O.mjOBJ_XBODY,
                            objname=root, reftype=O.mjOBJ_GEOM, refname="object",
                            intprm=[_CONTACT_DATA, 0, slots])
        spec.add_sensor(name="mjxgrasp_contact_palm", type=contact, objtype=O.mjOBJ_BODY,
                        objname=hand.palm, reftype=O.mjOBJ_GEOM, refname="object",
                        intprm=[_CONTACT_DATA, 0, slots])
        for k, tip in enumerate(hand.tips):
            spec.add_sensor(name=f"mjxgrasp_tip_{k}", type=mujoco.mjtSensor.mjSENS_FRAMEPOS,
                            objtype=O.mjOBJ_SITE, objname=tip)
        for kind, name in ((O.mjOBJ_XBODY, "mjxgrasp_object_frame"),
                           (O.mjOBJ_BODY, "mjxgrasp_object_com")):
            spec.add_sensor(name=name, type=mujoco.mjtSensor.mjSENS_FRAMEPOS, objtype=kind,
                            objname=obj)

    return edit


def readings(layout: "Layout", sd: np.ndarray, hand: np.ndarray
             ) -> tuple[bk.Readings, np.ndarray]:
    """(bookkeeping.Readings of T steps, full (T,) bool: a contact sensor was filled, contacts
    may have been left out) from sensordata rows sd (T, nsensordata) of a model built with
    add_sensors and the wrist's qpos after each step hand (T, 3). The contacts: S slots, each
    finger's sensor then the palm's; a slot holds a contact where it was found and it
    penetrates; its normal points into the object (the sensor's, from the hand to the object)."""
    T, F = len(sd), layout.n_fingers
    c = layout.contacts(sd)
    found = c[:, :, :1, 0]  # min(matched, slots), in every filled slot
    S = len(layout.finger)
    finger = np.broadcast_to(layout.finger, (T, S))
    mask = (np.arange(layout.slots) < found).reshape(T, S) & active(finger,
                                                                    c[..., 4].reshape(T, S))
    con = HandContacts(pos=c[..., 5:8].reshape(T, S, 3), normal=c[..., 8:11].reshape(T, S, 3),
                       mask=mask, finger=finger, force=c[..., 1].reshape(T, S))
    return (bk.Readings(con=con, tips=sd[:, layout.tips].reshape(T, F, 3),
                        frame=sd[:, layout.frame], com=sd[:, layout.com], hand=hand),
            (found[..., 0] >= layout.slots).any(axis=1))


@dataclasses.dataclass(frozen=True)
class Layout:
    """Where add_sensors' readings lie in a model's sensordata."""

    n_fingers: int
    slots: int  # contacts a contact sensor reports
    block: slice  # the contact sensors: fingers, then the palm, (F + 1) * slots * _SLOT values
    tips: np.ndarray  # (3 F,) indices
    frame: np.ndarray  # (3,)
    com: np.ndarray  # (3,)
    finger: np.ndarray  # (S,) each contact slot's finger (hand.palm_index the palm's)
    found: np.ndarray  # (F, 1) each finger sensor's found count (in its first slot)
    dist: np.ndarray  # (F, slots) each finger contact's distance
    slot: np.ndarray  # (slots,) 0, 1, ...

    @staticmethod
    def of(scene: Scene, m: mujoco.MjModel) -> "Layout":
        hand = scene.hand
        F = hand.n_fingers

        def sensor(name):
            return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, name)

        first = sensor("mjxgrasp_contact_0")
        slots = int(m.sensor_dim[first]) // _SLOT
        c0 = int(m.sensor_adr[first])
        found = c0 + _SLOT * slots * np.arange(F)[:, None]
        t0 = int(m.sensor_adr[sensor("mjxgrasp_tip_0")])
        return Layout(
            n_fingers=F, slots=slots, block=slice(c0, c0 + (F + 1) * slots * _SLOT),
            tips=t0 + np.arange(3 * F),
            frame=int(m.sensor_adr[sensor("mjxgrasp_object_frame")]) + np.arange(3),
            com=int(m.sensor_adr[sensor("mjxgrasp_object_com")]) + np.arange(3),
            finger=np.repeat(np.append(np.arange(F), hand.palm_index), slots),
            found=found, dist=found + _SLOT * np.arange(slots) + 4, slot=np.arange(slots))

    def contacts(self, sd: np.ndarray) -> np.ndarray:
        """(T, F + 1, slots, _SLOT): the contact sensors' values of sensordata rows sd."""
        return sd[:, self.block].reshape(len(sd), self.n_fingers + 1, self.slots, _SLOT)

    def touching(self, row: np.ndarray) -> np.ndarray:
        """(F,) bool: each finger has a penetrating contact with the object in one step's
        sensordata row (readings' mask, for one row and the fingers alone)."""
        return ((self.slot < row[self.found]) & (row[self.dist] < 0)).any(axis=1)


class SlotsFull(Exception):
    """A contact sensor was filled: run the world again with more slots."""


def _diverged(qpos: np.ndarray, qvel: np.ndarray, time: np.ndarray, t_start: float,
              reset: bool) -> int:
    """The first diverged step of a stretch (len(qpos) if none): a non-finite state, a speed
    of thresholds.MAX_SPEED or more, or MuJoCo's BADQACC reset (`reset`: its warning count rose;
    the step is where the time went back)."""
    bad = ~states_ok(qpos, qvel)
    if reset:
        back = np.diff(time, prepend=t_start) <= 0
        bad |= back if back.any() else np.arange(len(time)) == 0
    hit = np.flatnonzero(bad)
    return int(hit[0]) if hit.size else len(qpos)


def _stretch(m: mujoco.MjModel, state: np.ndarray, t_start: float, reset: bool) -> tuple:
    """(qpos (T, nq), the steps before the first diverged one) of mujoco.rollout's states
    (T, nstate) of a stretch that started at time t_start (reset: as _diverged)."""
    qpos, qvel = state[:, 1:1 + m.nq], state[:, 1 + m.nq:1 + m.nq + m.nv]
    return qpos, _diverged(qpos, qvel, state[:, 0], t_start, reset)


class World:
    """One world's MuJoCo C rollout: what rollout.rollout computes for it, as numpy arrays.
    model(slots): its MjModel with add_sensors(scene, slots)."""

    def __init__(self, scene: Scene, cfg: GraspConfig, model, inputs: dict, record: bool):
        self.scene, self.cfg, self.model, self.x, self.record = scene, cfg, model, inputs, record
        self.tl = ro.Timeline.of(cfg)

    def run(self, slots: int | None = None) -> dict:
        """Step the world through the protocol (and the force test); returns dict(state: the
        carry's fields rollout.verdicts reads, traj: fingertips over close and settle, record:
        the replay's inputs or None, force: (margin, passed) under cfg.force_test). slots:
        contacts per contact sensor (None: FIRST_SLOTS), doubled until none is filled."""
        slots = slots or FIRST_SLOTS
        while True:
            try:
                return self._run(self.model(slots))
            except SlotsFull:
                slots *= 2

    def _run(self, m: mujoco.MjModel) -> dict:
        scene, cfg, x, tl = self.scene, self.cfg, self.x, self.tl
        self.m, self.layout = m, Layout.of(scene, m)
        d = mujoco.MjData(m)
        d.qpos[:] = x["qpos0"]
        d.ctrl[scene.wrist_act] = x["wrist_start"]
        d.ctrl[scene.finger_act] = x["q_open"]
        mujoco.mj_forward(m, d)
        tips0 = d.site_xpos[scene.tip_site].copy()
        joint_finger = np.concatenate([np.full(sl.stop - sl.start, k)
                                       for k, sl in enumerate(scene.hand.slices)])
        q_sq, dq = x["q_squeeze"], x["q_overshoot"] - x["q_squeeze"]

        ctrl = np.tile(d.ctrl, (tl.total, 1))
        ctrl[:, scene.finger_act] = x["q"]
        ctrl[:, scene.wrist_act] = x["wrist"]
        xfrc = np.zeros((tl.total, m.nbody, 6))
        xfrc[:, scene.object_body, :3] = x["force"]
        xfrc = xfrc.reshape(tl.total, -1)

        parts = [self._roll(d, ctrl[:tl.overshoot0], xfrc[:tl.overshoot0])]
        alpha = np.zeros(scene.hand.n_fingers)
        if parts[0][2] == tl.overshoot0:
            closed = self._closed_loop(d, ctrl, xfrc, q_sq, dq, joint_finger, alpha)
            parts.append(closed[0])
            alpha = closed[1]
            if closed[0][2] == tl.judge - tl.overshoot0:
                ctrl[tl.judge:, scene.finger_act] = q_sq + alpha[joint_finger] * dq
                parts.append(self._roll(d, ctrl[tl.judge:], xfrc[tl.judge:]))
        qpos = np.concatenate([p[0] for p in parts])
        sd = np.concatenate([p[1] for p in parts])
        t_stop = sum(p[2] for p in parts)
        diverged = t_stop < tl.total
        r, full = readings(self.layout, sd[:t_stop],
                           qpos[:t_stop, np.asarray(scene.wrist_qpos)])
        if full.any():
            raise SlotsFull
        state, traj = bk.carry_over(cfg, tl, r, tips0), bk.close_path(tl, r.tips)
        state["diverged"] = diverged
        state["lift_passed"] = bool(lift_passed(cfg, np.float64(state["rise"]),
                                                   np.bool_(diverged)))
        rec = None
        if self.record:
            ctrl[t_stop + 1:] = 0.0
            pos = np.zeros((tl.total, 3))
            oq = scene.object_qpos
            pos[:t_stop] = qpos[:t_stop, oq:oq + 3]
            rec = dict(ctrl=ctrl, force=x["force"], object_pos=pos)
        out = dict(state=state, traj=traj, record=rec)
        if cfg.force_test:
            out["force"] = self._force_test(d, state)
        return out

    def _roll(self, d: mujoco.MjData, ctrl: np.ndarray, xfrc: np.ndarray) -> tuple:
        """Step d open loop through the controls ctrl (T, nu) and object forces xfrc
        (T, nbody * 6) in mujoco.rollout. Returns (qpos (T, nq), sensordata (T, n), the steps
        before the first diverged one); d holds the last step's state."""
        m = self.m
        start = np.empty(mujoco.mj_stateSize(m, _STATE))
        mujoco.mj_getState(m, d, start, _STATE)
        warn = d.warning[mujoco.mjtWarning.mjWARN_BADQACC]
        warn0 = warn.number
        state, sd = mj_rollout.rollout(
            m, d, start[None], np.concatenate([ctrl, xfrc], axis=1)[None], control_spec=_CONTROL,
            initial_warmstart=d.qacc_warmstart[None].copy())
        qpos, good = _stretch(m, state[0], start[0], warn.number > warn0)
        d.ctrl[:] = ctrl[-1]
        return qpos, sd[0], good

    def _closed_loop(self, d, ctrl, xfrc, q_sq, dq, joint_finger, alpha) -> tuple:
        """The overshoot, one mj_step at a time: each finger's progress toward its overshoot
        target after each step is bookkeeping.overshoot of that step's contacts. Returns (the _roll tuple
        of its steps, alpha (F,) at the judge). The states are checked (thresholds.states_ok)
        once at the end, all steps at once: what follows a diverged step is dropped."""
        scene, m, tl, layout = self.scene, self.m, self.tl, self.layout
        n = tl.judge - tl.overshoot0
        qpos, qvel = np.zeros((n, m.nq)), np.zeros((n, m.nv))
        sd = np.zeros((n, m.nsensordata))
        warn = d.warning[mujoco.mjtWarning.mjWARN_BADQACC]
        warn0, body, fa = warn.number, d.xfrc_applied.reshape(-1), scene.finger_act
        done = n
        for i, t in enumerate(range(tl.overshoot0, tl.judge)):
            ctrl[t, fa] = q_sq + alpha[joint_finger] * dq
            d.ctrl[:] = ctrl[t]
            body[:] = xfrc[t]
            mujoco.mj_step(m, d)
            qpos[i], qvel[i], sd[i] = d.qpos, d.qvel, d.sensordata
            if warn.number > warn0:  # MuJoCo reset the state: this step is the diverged one
                done = i
                break
            alpha = bk.overshoot(self.cfg, tl, t, alpha, layout.touching(sd[i]))
        bad = np.flatnonzero(~states_ok(qpos[:done], qvel[:done]))
        good = int(bad[0]) if bad.size else done
        return (qpos[:good + 1], sd[:good + 1], good), alpha

    def _force_test(self, d: mujoco.MjData, s: dict) -> tuple[np.ndarray, np.ndarray]:
        """(margin (6,) N, passed (6,) bool) of the six-axis force test (force_sequential.py's rules)
        from the rollout's final state in d; zeros where it does not apply. The six directions
        run from the same start in one mujoco.rollout."""
        scene, cfg, m = self.scene, self.cfg, self.m
        n = len(DIRECTION_VECTORS)
        margin, passed = np.zeros(n), np.zeros(n, bool)
        if not holds_object(cfg, np.bool_(s["lift_passed"]), np.bool_(s["diverged"])):
            return margin, passed
        start = np.empty(mujoco.mj_stateSize(m, _STATE))
        mujoco.mj_getState(m, d, start, _STATE)
        ref = slip_point(scene, cfg, d.qpos.copy())
        weight = m.body_mass[scene.object_body] * np.linalg.norm(m.opt.gravity)
        K = cfg.force_steps
        prof = np.asarray(force_profile(np.arange(K), K, cfg.force_required * weight,
                                        cfg.force_cap * weight))
        rise, hold, _ = phase_steps(K)
        control = np.zeros((n, K, m.nu + 6 * m.nbody))
        control[:, :, :m.nu] = d.ctrl
        xfrc = control[:, :, m.nu:].reshape(n, K, m.nbody, 6)
        xfrc[:, :, scene.object_body, :3] = prof[None, :, None] * np.asarray(DIRECTION_VECTORS)[
            :, None, :]
        warn = d.warning[mujoco.mjtWarning.mjWARN_BADQACC]
        warmstart = np.tile(d.qacc_warmstart, (n, 1))
        slip2 = cfg.force_slip ** 2  # |moved| <= slip, without the square root
        for j in range(n):  # one direction a call: a BADQACC reset is then its own
            warn0 = warn.number
            state, _ = mj_rollout.rollout(m, d, start[None], control[j:j + 1],
                                          control_spec=_CONTROL, initial_warmstart=warmstart[j:j + 1])
            qpos, good = _stretch(m, state[0], start[0], warn.number > warn0)
            dx = slip_point(scene, cfg, qpos[:good].T).T - ref
            ok = np.flatnonzero(~(np.einsum("ki,ki->k", dx, dx) <= slip2))
            f = int(ok[0]) if ok.size else good
            if f > 0:
                margin[j] = prof[f - 1]
            passed[j] = f > rise + hold - 1
        return margin, passed
