"""MuJoCo C (float64) on a thread pool: each thread steps its worlds with mj_step (which
releases the GIL), the approach once per world, then every direction from a copy of its end
state (mj_copyData: warmstart included, so the same bits as a restart from the pregrasp), each
direction stopped at its first failed check, as the field's evaluator stops."""

from __future__ import annotations

import concurrent.futures
import dataclasses
import os
import threading

import mujoco
import numpy as np

from mjxgrasp.metrics.thresholds import state_ok
from mjxgrasp.sim.engines.base import Trace

BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)


def reset(m: mujoco.MjModel, d: mujoco.MjData, s, w: int) -> None:
    """d at world w's reset: qpos, zero velocity and warmstart, inputs at the pregrasp."""
    mujoco.mj_resetData(m, d)
    d.qpos[:] = s.qpos[w]
    d.ctrl[:] = s.ctrl0[w]
    d.mocap_pos[:] = s.mocap_pos0[w]
    d.mocap_quat[:] = s.mocap_quat0[w]
    mujoco.mj_forward(m, d)


def approach(m, d, s, w: int, hand_mocap: int) -> None:
    """The U target updates of world w, each followed by s.inner steps."""
    for u in range(s.ctrl.shape[1]):
        d.mocap_pos[hand_mocap] = s.hand_pos[w, u]
        d.mocap_quat[hand_mocap] = s.hand_quat[w, u]
        d.ctrl[:] = s.ctrl[w, u]
        mujoco.mj_forward(m, d)  # as the field's evaluator does (changes no state)
        mujoco.mj_step(m, d, nstep=s.inner)


def hold(m, d, s, w: int, k: int, body: int, sl: slice, ref, holds, out: np.ndarray) -> bool:
    """Direction k of world w from d (modified): its wrench on `body`, checks into out (C, 7)
    until the first failed one. Returns diverged."""
    d.xfrc_applied[body] = s.force[w, k]
    for c in range(s.n_checks):
        mujoco.mj_step(m, d, nstep=s.check_every)
        out[c] = d.qpos[sl]
        bad = d.warning[BADQACC].number > 0 or not state_ok(d.qpos, d.qvel)
        if bad or not holds(ref, out[c]):
            out[c + 1:] = out[c]
            return bool(bad)
    return False


@dataclasses.dataclass
class CEngine:
    """threads: MuJoCo C threads (None: every CPU). all_directions: False stops a grasp at its
    first failed direction, as the field's evaluator does (the rest are not run)."""

    threads: int | None = None
    all_directions: bool = True
    name: str = "c"

    @staticmethod
    def of(cfg) -> "CEngine":
        """The engine of a PoseConfig (impl "c")."""
        return CEngine(threads=cfg.threads, all_directions=cfg.all_directions)

    def require(self) -> None:
        return None

    def check(self, scene) -> None:
        return None

    def device(self, info: dict | None) -> str:
        """What ran, for summary.json: the CPU and the threads."""
        return f"CPU (MuJoCo C, {self.threads or os.cpu_count() or 1} threads)"

    def run(self, scene, s, holds) -> Trace:
        m = scene.mj_model
        W, D, C = s.n_worlds, s.force.shape[1], s.n_checks
        sl = slice(scene.obj_qpos, scene.obj_qpos + 7)
        start = s.qpos[:, sl].copy()
        ref = start + np.r_[s.ref_offset, 0, 0, 0, 0]
        checks = np.zeros((W, D, C, 7))
        diverged = np.zeros((W, D), bool)
        ran = np.ones((W, D), bool)
        aq, av = np.zeros((W, m.nq)), np.zeros((W, m.nv))
        local = threading.local()

        def world(w: int) -> None:
            if not hasattr(local, "d"):
                local.d, local.e = mujoco.MjData(m), mujoco.MjData(m)
            d, e = local.d, local.e
            reset(m, d, s, w)
            approach(m, d, s, w, scene.hand_mocap)
            aq[w], av[w] = d.qpos, d.qvel
            for k in range(D):
                mujoco.mj_copyData(e, m, d)
                diverged[w, k] = hold(m, e, s, w, k, scene.obj_body, sl, ref[w], holds,
                                      checks[w, k])
                if not self.all_directions and (diverged[w, k] or not holds(ref[w],
                                                                           checks[w, k, -1])):
                    ran[w, k + 1:] = False
                    checks[w, k + 1:] = checks[w, k]
                    break

        n = self.threads or os.cpu_count() or 1
        with concurrent.futures.ThreadPoolExecutor(n) as pool:
            list(pool.map(world, range(W)))
        steps = W * s.approach_steps + int(np.sum(_steps_taken(checks, s) * ran))
        return Trace(start=start, checks=checks, diverged=diverged, approach_qpos=aq,
                     approach_qvel=av, steps=steps, ran=ran)


def _steps_taken(checks: np.ndarray, s) -> np.ndarray:
    """(W, D) hold steps each direction ran: up to its last distinct check."""
    same = np.all(checks[:, :, 1:] == checks[:, :, :-1], axis=-1)
    ran = checks.shape[2] - np.cumprod(same[:, :, ::-1], axis=-1).sum(axis=-1)
    return ran * s.check_every
