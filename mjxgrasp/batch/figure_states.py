"""The states a phase strip draws, for viz/ (which imports no sim module): phase_steps and
phase_at, a planned rollout's phases (sim/phases.Timeline) as steps of its replayed trajectory;
replay_phases, a brought grasp's states at each phase's end replayed in MuJoCo C as the C engine
runs it (sim/c_worlds.py's reset, approach and hold)."""

from __future__ import annotations

import mujoco
import numpy as np

from mjxgrasp.batch.poses import prepare
from mjxgrasp.config import GraspConfig
from mjxgrasp.grasp import schedule
from mjxgrasp.metrics import fc
from mjxgrasp.sim import c_worlds
from mjxgrasp.sim.phases import Timeline


def phase_steps(cfg: GraspConfig) -> dict[str, int]:
    """{phase name: index into a replayed trajectory (T + 1 states)}, in time order."""
    tl = Timeline.of(cfg)
    steps = {"pre-grasp": tl.close0,
             "contact": tl.overshoot0,
             "grasp held": tl.judge - 1,  # MJX judges the state its judge step starts from
             "lifted": tl.pert0 - 1,
             "after perturbation": tl.total}
    if cfg.protocol != "lift":  # nothing is lifted: the perturbation follows the judged grasp
        del steps["lifted"]
    return steps


def phase_at(cfg: GraspConfig, t: int) -> str:
    """Name of the phase that step t (0-based) belongs to (rollout.py's phases)."""
    tl = Timeline.of(cfg)
    ends = (("approach", tl.close0), ("close", tl.close0 + cfg.close_steps), ("settle", tl.judge),
            ("lift", tl.lift1), ("hold", tl.pert0), ("perturbation", tl.total))
    return next((name for name, end in ends if t < end), "done")


def replay_phases(scene, grasp, cfg, direction: int) -> list[tuple[str, np.ndarray]]:
    """[(phase label, qpos (nq,))] of one grasp (a GraspSet of one row, seed 0) on PoseScene
    `scene` under PoseConfig `cfg`, replayed in MuJoCo C as the C engine runs it: the reset
    (pregrasp), each approach stage's end (grasp, squeeze, and lifted under protocol lift),
    and the end of the hold of direction index `direction` (its first failed check)."""
    g = prepare(grasp, scene)
    s = schedule.build(scene, g, np.array([0]), root_offset=np.asarray(cfg.root_offset),
                       noise_pos=cfg.noise_pos, noise_deg=cfg.noise_deg)
    m = scene.mj_model
    d = mujoco.MjData(m)
    x = c_worlds.world_inputs(s, 0)
    c_worlds.reset(m, d, x)
    states = [("pregrasp", d.qpos.copy())]
    u = schedule.UPDATES
    stages = ("grasp", "squeeze", "lifted")[:s.ctrl.shape[1] // u]
    for k, name in enumerate(stages):
        part = {**x, **{f: x[f][k * u:(k + 1) * u] for f in ("ctrl", "hand_pos", "hand_quat")}}
        c_worlds.approach(m, d, part, s.inner, scene.hand_mocap)
        states.append((name, d.qpos.copy()))
    sl = slice(scene.obj_qpos, scene.obj_qpos + 7)
    ref = s.qpos[0, sl] + np.r_[s.ref_offset, 0, 0, 0, 0]
    checks = np.zeros((s.n_checks, 7))
    c_worlds.hold(m, d, x["force"][direction], c_worlds.group_constants(scene, s, True), ref,
                  lambda r, p: bool(fc.holds(r, p, cfg.max_translation, cfg.max_rotation)),
                  checks)
    name = schedule.DIRECTION_NAMES[direction] if s.force.shape[1] == 6 else "lift"
    states.append((f"end of hold ({name})", d.qpos.copy()))
    return states
