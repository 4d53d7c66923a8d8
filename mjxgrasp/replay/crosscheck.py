"""MuJoCo C cross-check: replay MJX rollouts in MuJoCo C and compare the verdicts.

    python -m mjxgrasp.replay.crosscheck --sizes 0.06,0.158,0.21 0.05,0.158,0.21 --seeds 4

For each (size, seed) the MJX rollout is recorded (evaluate.record_rollouts: initial state,
the control at every step and the force on the object), the same model is compiled by MuJoCo C
at that object size, mass and friction, and the recorded inputs are replayed open loop with
mujoco.rollout on every host thread. The protocol's checks are then recomputed from the C
trajectory (contacts at the judged step, the object's rise over the lift, its displacement under
the perturbation) and compared with MJX's. The grasp plan and IK are shared (they are inputs),
so the cross-check tests the physics: collision, the constraint solver and integration.
The force test after the protocol is not replayed.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from collections.abc import Mapping

import mujoco
import mujoco.rollout
import numpy as np

from mjxgrasp.batch.evaluate import record_rollouts
from mjxgrasp.batch.worlds import validate_seeds
from mjxgrasp.config import GraspConfig
from mjxgrasp.constants import CRACKER_BOX_SIZE
from mjxgrasp.grasp.planner import strategy_scene
from mjxgrasp.metrics.checks import validate_grasp
from mjxgrasp.metrics.failures import judge
from mjxgrasp.metrics.thresholds import lift_passed, perturbation_passed, states_ok
from mjxgrasp.model.c_model import c_model
from mjxgrasp.model.options import (
    add_engine_options,
    add_output_options,
    add_physics_options,
    add_scene_options,
    add_sizes_option,
    add_seeds_option,
    config_from_args,
    sizes_of,
)
from mjxgrasp.model.scene import Scene, validate_sizes
from mjxgrasp.report.stats import paired_verdicts
from mjxgrasp.sim import bookkeeping as bk
from mjxgrasp.sim.contacts import HandContacts, active, into_object, pair_finger
from mjxgrasp.sim.rollout import Timeline

STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS
CONTROL = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_XFRC_APPLIED


def replay_inputs(scene: Scene, models, qpos0, ctrl, force):
    """mujoco.rollout's inputs for a replay: initial states (B, nstate) (FULLPHYSICS, after
    mj_forward at qpos0) and controls (B, T, nu + 6 nbody) (ctrl, then xfrc_applied with `force`
    (B, T, 3) on the object)."""
    d = mujoco.MjData(models[0])
    init = []
    for m, q in zip(models, qpos0):
        mujoco.mj_resetData(m, d)
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        s = np.empty(mujoco.mj_stateSize(m, STATE))
        mujoco.mj_getState(m, d, s, STATE)
        init.append(s)
    b, t = ctrl.shape[:2]
    xfrc = np.zeros((b, t, models[0].nbody * 6))
    xfrc[:, :, scene.object_body * 6:scene.object_body * 6 + 3] = force
    return np.array(init), np.concatenate([ctrl, xfrc], axis=2).astype(np.float64)


def replay_states(scene: Scene, models, qpos0, ctrl, force, threads: int | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Open-loop replay in MuJoCo C, and which worlds diverged.

    models: one MjModel per world (c_model); qpos0 (B, nq); ctrl (B, T, nu); force (B, T, 3) on
    the object's centre of mass. Returns (qpos (B, T + 1, nq): the start and the state after
    each step; diverged (B,) bool by the rule every engine uses (metrics/thresholds.states_ok:
    a non-finite state or a speed of MAX_SPEED or more) or MuJoCo's BADQACC reset (the time
    did not advance) at some step).
    """
    m0 = models[0]
    init, control = replay_inputs(scene, models, qpos0, ctrl, force)
    b = control.shape[0]
    nthread = max(1, min(threads or os.cpu_count() or 1, b))
    datas = [mujoco.MjData(m0) for _ in range(nthread)]
    state, _ = mujoco.rollout.rollout(list(models), datas, init, control,
                                      control_spec=CONTROL)
    qpos = state[:, :, 1:1 + m0.nq]  # the state vector starts with time
    qvel = state[:, :, 1 + m0.nq:1 + m0.nq + m0.nv]
    bad = replay_diverged(qpos, qvel)
    bad |= (np.diff(state[:, :, 0], axis=1, prepend=init[:, :1]) <= 0).any(axis=1)
    return np.concatenate([np.asarray(qpos0)[:, None], qpos], axis=1), bad


def replay(scene: Scene, models, qpos0, ctrl, force, threads: int | None = None) -> np.ndarray:
    """qpos (B, T + 1, nq) of replay_states."""
    return replay_states(scene, models, qpos0, ctrl, force, threads)[0]


def c_contacts(scene: Scene, m: mujoco.MjModel, qpos: np.ndarray,
               d: mujoco.MjData | None = None) -> HandContacts:
    """Hand-object contacts of MuJoCo C at configuration qpos (nq,), penetrating ones only
    (mask all True; contacts.py's rules): force NaN (a configuration alone gives no contact
    forces). d: an MjData of m to reuse."""
    d = mujoco.MjData(m) if d is None else d
    d.qpos[:] = qpos
    mujoco.mj_forward(m, d)
    con = d.contact  # every field as an (ncon, ...) array
    g = np.reshape(con.geom, (-1, 2))
    finger = pair_finger(scene.geom_finger, scene.object_geom, g[:, 0], g[:, 1], np)
    keep = active(finger, con.dist)
    nrm = into_object(np.reshape(con.frame, (-1, 9))[:, :3], g[:, 1], scene.object_geom, np)
    return HandContacts(pos=np.reshape(con.pos, (-1, 3))[keep], normal=nrm[keep],
                        mask=np.ones(int(keep.sum()), bool), finger=finger[keep].astype(np.int32),
                        force=np.full(int(keep.sum()), np.nan))


def _contact_hold(scene: Scene, cfg: GraspConfig, m: mujoco.MjModel, qpos: np.ndarray
                  ) -> tuple[int, int]:
    """bookkeeping.hold_over (fewest hand-object contacts after the judgement, longest
    contact-free run) of MuJoCo C over the configurations qpos (T + 1, nq) a replay went
    through (step t's contacts: those of qpos[t])."""
    tl = Timeline.of(cfg)
    d = mujoco.MjData(m)
    t = np.arange(len(qpos) - 1)
    n = np.array([bk.hand_count(c_contacts(scene, m, qpos[k], d)) if bk.holding(tl, k) else 0
                  for k in t], np.int32)
    hold, lost = bk.hold_over(tl, n)
    return (0 if hold is None else hold), lost


def replay_diverged(qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """(B,) bool: a world some of whose replayed states (qpos (B, T, nq), qvel (B, T, nv))
    metrics/thresholds.states_ok does not trust."""
    b, t = qpos.shape[:2]
    return ~states_ok(qpos.reshape(b * t, -1), qvel.reshape(b * t, -1)).reshape(b, t).all(axis=1)


def c_verdicts(scene: Scene, cfg: GraspConfig, models, qpos, mjx, diverged=None,
               qvel=None) -> dict:
    """The protocol's checks (failures.py, those of cfg) recomputed from C trajectories qpos
    (B, T + 1, nq) by sim/bookkeeping.py's rules; diverged (B,) bool: replay_states' (its rule:
    thresholds.states_ok of every state, or MuJoCo's BADQACC reset); or, with diverged None,
    replay_diverged of qpos and the states' velocities qvel (B, T + 1, nv) (positions alone
    cannot say a state was too fast: one of the two is required).

    mjx: MJX's GraspResult fields {field: (B, ...)} (at least plan_usable), or plan_usable (B,)
    bool alone. The plan is an input of the replay: plan_usable and ik_converged (all True when
    not given) are MJX's, and so is every field a check reads that the replay does not recompute
    (it recomputes diverged, contact_count, contact_spread, normal_sum_norm, hold_contacts,
    contact_lost_steps, lift_passed, perturbation_passed, object_rise and max_displacement
    from positions;
    normal_sum_norm_force needs contact forces and stays MJX's). Under "lift" the verdict is
    physical, as MJX's: an unusable plan fails, an IK that merely missed its tolerance does not.

    Step t reads what every engine reads (bookkeeping.Readings): the contacts and the object of
    the state it starts from, qpos[:, t], the wrist after it, qpos[:, t + 1].
    """
    if diverged is None and qvel is None:
        raise ValueError("c_verdicts: pass replay_states' diverged or the states' qvel")
    given = dict(mjx) if isinstance(mjx, Mapping) else {"plan_usable": mjx}
    given["plan_usable"] = np.asarray(given["plan_usable"], bool)
    given.setdefault("ik_converged", np.ones_like(given["plan_usable"]))
    tl = Timeline.of(cfg)
    oq = scene.object_qpos
    frame, hand = qpos[:, :-1, oq:oq + 3], qpos[:, 1:, np.asarray(scene.wrist_qpos)]
    algo1 = []
    for m, q in zip(models, qpos[:, bk.judge_at(tl)]):
        c = c_contacts(scene, m, q)
        n = max(len(c.pos), 1)  # one masked slot where there is none
        v = validate_grasp(np.concatenate([c.pos, np.zeros((n - len(c.pos), 3))]),
                           np.concatenate([c.normal, np.zeros((n - len(c.pos), 3))]),
                           np.arange(n) < len(c.pos), cfg)
        algo1.append((int(v.count), float(v.spread), float(v.normal_sum_norm)))
    count, spread, normal_sum = (np.array(a) for a in zip(*algo1)) if algo1 else (
        np.zeros(0, int), np.zeros(0), np.zeros(0))
    bad = (np.asarray(diverged, bool) if diverged is not None
           else replay_diverged(np.asarray(qpos), np.asarray(qvel)))
    disp = np.array([bk.max_displacement_over(cfg, tl, f, h) for f, h in zip(frame, hand)])
    rise = np.array([bk.rise_over(tl, f[:, 2]) for f in frame])
    chosen = given.get("normal_sum_norm_force", normal_sum) if cfg.normal_weighting == "force" \
        else normal_sum
    held = [_contact_hold(scene, cfg, m, q) if not b else (0, 0)
            for m, q, b in zip(models, qpos, bad)]
    hold, lost = (np.array(a, np.int32).reshape(len(held)) for a in zip(*held)) if held else (
        np.zeros(0, np.int32), np.zeros(0, np.int32))
    out = dict(diverged=bad, contact_count=count, contact_spread=spread,
               normal_sum_norm=normal_sum, hold_contacts=hold, contact_lost_steps=lost,
               grasp_valid=(count >= cfg.min_contacts) & (spread <= cfg.max_spread)
               & (chosen <= cfg.max_normal_sum),
               lift_passed=lift_passed(cfg, rise, bad),
               perturbation_passed=perturbation_passed(cfg, disp, bad),
               object_rise=rise, max_displacement=disp)
    success, failure = judge({**given, **out}, cfg)
    return dict(success=success, failure=failure, **out)


@dataclasses.dataclass(frozen=True)
class CrossCheck:
    """Agreement of MJX and MuJoCo C on the same rollouts.

    n: rollouts compared. agreement: fraction with the same protocol verdict (success).
    field_agreement: {verdict field: fraction equal} (success, grasp_valid, lift_passed,
    perturbation_passed, contact_count). max_object_deviation: largest distance between the
    object's MJX and C positions over all steps and rollouts, m. mjx / c: per-rollout verdicts
    {field: (n,) array} (mjx also holds MJX's fragile, verdict_margin, hold_contacts,
    contact_lost_steps and failure).
    deviation: (n,) largest object distance per rollout, m.
    """

    n: int
    agreement: float
    field_agreement: dict
    max_object_deviation: float
    mjx: dict
    c: dict
    deviation: np.ndarray

    def summary(self) -> dict:
        """JSON-ready summary: agreement, the disagreeing indices, and per rollout both
        engines' success and the largest object distance (m)."""
        bad = np.flatnonzero(self.mjx["success"] != self.c["success"]).tolist()
        return dict(n=self.n, agreement=self.agreement, field_agreement=self.field_agreement,
                    max_object_deviation_m=self.max_object_deviation, disagreeing=bad,
                    mjx_success=np.asarray(self.mjx["success"], bool).tolist(),
                    c_success=np.asarray(self.c["success"], bool).tolist(),
                    deviation_m=np.asarray(self.deviation, float).tolist())


def agreement_summary(size, seed, mjx: dict, c: dict, deviation) -> dict:
    """JSON-ready agreement of MJX and MuJoCo C on replayed rollouts: size (B, 3) m, seed (B,),
    mjx {GraspResult field: (B,)} (with fragile where computed), c (c_verdicts), deviation (B,)
    largest object distance, m. Keys: n, agreement (success), disagreeing [{size, seed,
    mjx_success, c_success, fragile}], fragile (flagged rollouts), agreement_unflagged (None
    when every rollout is flagged), max_object_deviation_m (over the agreeing rollouts),
    mjx_only_held / c_only_held / bias_p_value (report.stats.paired_verdicts: whether the
    disagreements lean one way, i.e. the engines' success rates differ)."""
    ms, cs = np.asarray(mjx["success"], bool), np.asarray(c["success"], bool)
    flag = np.asarray(mjx.get("fragile", np.zeros_like(ms)), bool)
    same = ms == cs
    dev = np.asarray(deviation, float)
    pair = paired_verdicts(ms, cs)
    return dict(
        n=int(len(ms)), agreement=float(same.mean()) if len(ms) else None,
        disagreeing=[dict(size=[float(v) for v in size[i]], seed=int(seed[i]),
                          mjx_success=bool(ms[i]), c_success=bool(cs[i]), fragile=bool(flag[i]))
                     for i in np.flatnonzero(~same)],
        fragile=int(flag.sum()),
        agreement_unflagged=float(same[~flag].mean()) if (~flag).any() else None,
        max_object_deviation_m=float(dev[same].max(initial=0.0)),
        mjx_only_held=pair["a_only"], c_only_held=pair["b_only"], bias_p_value=pair["p_value"])


FIELDS = ("success", "grasp_valid", "lift_passed", "perturbation_passed", "contact_count")


def crosscheck(scene: Scene, object_size, seeds, cfg: GraspConfig | None = None,
               threads: int | None = None) -> CrossCheck:
    """Run the rollouts (object_size (B, 3) m, seeds (B,)) in MJX, replay them in MuJoCo C and
    compare (see the module docstring). Returns a CrossCheck."""

    cfg = GraspConfig() if cfg is None else cfg
    size = validate_sizes(object_size, shape=scene.shape)
    seed = validate_seeds(seeds, size.shape[0])
    res, rec = record_rollouts(scene, size, seed, cfg)  # mounts the hand for the strategy
    return crosscheck_recorded(scene, size, cfg, res.to_numpy(), rec, threads)


def crosscheck_recorded(scene: Scene, size, cfg: GraspConfig, res: dict, rec: dict,
                        threads: int | None = None) -> CrossCheck:
    """crosscheck of rollouts already recorded by evaluate.record_rollouts(scene, size, ...,
    cfg): res its GraspResult.to_numpy(), rec its replay dict; size (B, 3) m as recorded."""
    scene = strategy_scene(scene, cfg.grasp_strategy)
    size = validate_sizes(size, shape=scene.shape)
    vol = scene.shape.volume
    masses = [cfg.object_mass if cfg.mass_policy == "fixed" else
              cfg.object_mass * float(vol(s) / vol(np.asarray(scene.nominal_size))) for s in size]
    models = [c_model(scene, s, mass, cfg.friction, cfg.physics, cfg.torsional_friction,
                      cfg.rolling_friction) for s, mass in zip(size, masses)]
    qpos, diverged = replay_states(scene, models, rec["qpos0"], rec["ctrl"], rec["force"],
                                   threads)
    c = c_verdicts(scene, cfg, models, qpos, res, diverged)
    oq = scene.object_qpos
    dev = np.linalg.norm(qpos[:, 1:, oq:oq + 3] - rec["object_pos"], axis=-1)
    dev = np.where(np.isfinite(dev), dev, np.inf).max(axis=1)
    mjx = {f: res[f] for f in FIELDS + ("fragile", "verdict_margin", "hold_contacts",
                                        "contact_lost_steps", "failure")}
    agree = {f: float(np.mean(mjx[f] == c[f])) for f in FIELDS}
    return CrossCheck(n=len(size), agreement=agree["success"], field_agreement=agree,
                      max_object_deviation=float(dev.max()), mjx=mjx, c=c, deviation=dev)


def main(argv=None) -> int:
    from mjxgrasp.model.scene import load_scene

    p = argparse.ArgumentParser(prog="python -m mjxgrasp.replay.crosscheck", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    add_sizes_option(p, default_note="the cracker box")
    add_seeds_option(p, per="object size", default=8, note="seeds 0..N-1; default 8")
    add_output_options(p, out_help="write the summary as JSON here", out_type=str,
                       out_metavar="FILE", progress=False)
    add_scene_options(p, objects=False)
    add_physics_options(p, protocol_default="lift")
    add_engine_options(p, impl_note="the recorded engine: MJX ('jax', 'warp', 'auto') or "
                       "MuJoCo C's closed loop ('c'); the replay is MuJoCo C's open loop either "
                       "way", x64=True)
    a = p.parse_args(argv)
    if a.x64:
        import jax  # noqa: PLC0415

        jax.config.update("jax_enable_x64", True)  # before any model or array is built
    try:
        sizes = sizes_of(a.sizes, CRACKER_BOX_SIZE)
    except ValueError as e:
        p.error(str(e))
    size = np.repeat(sizes, a.seeds, axis=0)
    seeds = np.tile(np.arange(a.seeds), len(sizes))
    try:
        cfg = config_from_args(a)
    except ValueError as e:
        p.error(str(e))
    r = crosscheck(load_scene(hand=a.hand), size, seeds, cfg)
    s = r.summary()
    print(f"MJX vs MuJoCo C on {r.n} rollouts: verdict agreement {r.agreement:.3f}; "
          + ", ".join(f"{k} {v:.3f}" for k, v in r.field_agreement.items())
          + f"; largest object deviation {1000 * r.max_object_deviation:.2f} mm")
    if a.out:
        with open(a.out, "w") as f:
            json.dump(s, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
