"""One world of a pose schedule in MuJoCo C (float64): the reset, the approach once, then every
direction from a copy of its end state (mj_copyData: warmstart included, so the same bits as a
restart from the pregrasp), each direction stopped at its first failed check, as the field's
evaluator stops. Used by impl c's threads (sim/engines/c.py) and its worker processes
(sim/c_worker.py), so both run the same code: this module imports MuJoCo, numpy and the
protocol's rules (metrics/thresholds.py), no JAX.

A world's inputs are a dict of numpy arrays (world_inputs: one row of a Schedule), its group's
constants another (group_constants), so they cross a process boundary as plain pickles.
"""

from __future__ import annotations

import mujoco
import numpy as np

from mjxgrasp.metrics.thresholds import state_ok

BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)
ROW_FIELDS = ("qpos", "ctrl0", "mocap_pos0", "mocap_quat0", "ctrl", "hand_pos", "hand_quat",
              "force")


def reset(m: mujoco.MjModel, d: mujoco.MjData, x: dict) -> None:
    """d at a world's reset: qpos, zero velocity and warmstart, inputs at the pregrasp."""
    mujoco.mj_resetData(m, d)
    d.qpos[:] = x["qpos"]
    d.ctrl[:] = x["ctrl0"]
    d.mocap_pos[:] = x["mocap_pos0"]
    d.mocap_quat[:] = x["mocap_quat0"]
    mujoco.mj_forward(m, d)


def approach(m, d, x: dict, inner: int, hand_mocap: int) -> None:
    """The U target updates of a world (x["ctrl"] (U, nu) ...), each followed by inner steps."""
    for u in range(x["ctrl"].shape[0]):
        d.mocap_pos[hand_mocap] = x["hand_pos"][u]
        d.mocap_quat[hand_mocap] = x["hand_quat"][u]
        d.ctrl[:] = x["ctrl"][u]
        mujoco.mj_forward(m, d)  # as the field's evaluator does (changes no state)
        mujoco.mj_step(m, d, nstep=inner)


def hold(m, d, wrench, g: dict, ref, holds, out: np.ndarray) -> bool:
    """One direction from d (modified): `wrench` (6,) on the object, checks into out (C, 7)
    until the first failed one. Returns diverged."""
    sl = slice(g["obj_qpos"], g["obj_qpos"] + 7)
    d.xfrc_applied[g["obj_body"]] = wrench
    for c in range(g["n_checks"]):
        mujoco.mj_step(m, d, nstep=g["check_every"])
        out[c] = d.qpos[sl]
        bad = d.warning[BADQACC].number > 0 or not state_ok(d.qpos, d.qvel)
        if bad or not holds(ref, out[c]):
            out[c + 1:] = out[c]
            return bool(bad)
    return False


def group_constants(scene, s, all_directions: bool) -> dict:
    """What every world of one (scene, schedule) shares, as plain values."""
    return dict(inner=int(s.inner), check_every=int(s.check_every), n_checks=int(s.n_checks),
                hand_mocap=int(scene.hand_mocap), obj_body=int(scene.obj_body),
                obj_qpos=int(scene.obj_qpos), ref_offset=np.asarray(s.ref_offset, float),
                all_directions=bool(all_directions))


def world_inputs(s, w: int) -> dict:
    """World w's rows of Schedule s."""
    return {k: getattr(s, k)[w] for k in ROW_FIELDS}


def run_world(m, d, e, x: dict, g: dict, holds) -> dict:
    """World x of group g on model m with scratch MjData d, e: checks (D, C, 7), diverged (D,),
    ran (D,) bool, approach_qpos (nq,), approach_qvel (nv,). holds(ref (7,), pose (7,)) ->
    bool: the check (metrics/fc.py's holds with the call's limits)."""
    D, C = x["force"].shape[0], g["n_checks"]
    o = g["obj_qpos"]
    ref = x["qpos"][o:o + 7] + np.r_[g["ref_offset"], 0, 0, 0, 0]
    checks = np.zeros((D, C, 7))
    diverged, ran = np.zeros(D, bool), np.ones(D, bool)
    reset(m, d, x)
    approach(m, d, x, g["inner"], g["hand_mocap"])
    out = dict(checks=checks, diverged=diverged, ran=ran, approach_qpos=d.qpos.copy(),
               approach_qvel=d.qvel.copy())
    for k in range(D):
        mujoco.mj_copyData(e, m, d)
        diverged[k] = hold(m, e, x["force"][k], g, ref, holds, checks[k])
        if not g["all_directions"] and (diverged[k] or not holds(ref, checks[k, -1])):
            ran[k + 1:] = False
            checks[k + 1:] = checks[k]
            break
    return out
