"""impl="c": the closed-loop grasp rollout stepped by MuJoCo C, the worlds on a thread pool.

The plan stage (planner and IK) stays the batched JAX one; its open-loop inputs (the controls
of every step with no overshoot and the perturbation forces, both rollout.py's own functions)
are computed for all worlds in one small compiled call. Each world then runs in MuJoCo C
(float64, one MjModel per distinct object size, mass and friction, crosscheck.c_model) through
the same phases as the MJX rollout, with the same closed-loop input (each finger's overshoot
progress, from its contacts after every step) and the same per-step bookkeeping, followed by
the six-axis force test as steps of the same world. The carry it accumulates is rollout.py's
SimState, and the verdicts come from rollout.verdicts, so the engines can only disagree
through their physics.

MuJoCo releases the GIL in mj_step, so a pool of threads steps worlds in parallel; each world
is one task and its result depends on nothing but its own inputs, so results do not depend on
the thread count. A world whose state turns non-finite, too fast (rollout.MAX_SPEED) or whose
accelerations MuJoCo rejected (its mjWARN_BADQACC reset) is diverged and stops there.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import functools
import os

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from mjxgrasp.config import GraspConfig
from mjxgrasp.metrics.checks import validate_grasp
from mjxgrasp.metrics.wrench import DIRECTION_VECTORS, force_profile, phase_steps
from mjxgrasp.model.scene import Scene, object_mass, resting_object_qpos
from mjxgrasp.sim import rollout as ro
from mjxgrasp.sim.force_steps import holds_object, slip_point

N_SLOTS = 16  # hand-object contact slots of the judged grasp (more are kept: rounded up by 16)


def resolve_threads(cfg: GraspConfig) -> int:
    """Worker threads of impl="c": cfg.c_threads, or (0) every CPU this process may run on."""
    if cfg.c_threads:
        return cfg.c_threads
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return os.cpu_count() or 1


def static_config(cfg: GraspConfig) -> GraspConfig:
    """cfg with the fields that do not enter the compiled pieces (batch.stages.DYNAMIC_FIELDS)
    at their defaults: the key of their compiles."""
    from mjxgrasp.batch.stages import DYNAMIC_FIELDS  # noqa: PLC0415

    return cfg.replace(**{f: getattr(GraspConfig, f) for f in DYNAMIC_FIELDS})


@functools.lru_cache(maxsize=16)
def _open_loop(scene: Scene, cfg: GraspConfig):
    """jit of (plan, path, ik, seed (n,)) -> (finger targets (n, T, J) rad with no overshoot,
    wrist targets (n, T, 3) m, object force (n, T, 3) N): rollout.controls and
    rollout.perturbation at every step t < T of the rollout."""
    tl = ro.Timeline.of(cfg)
    f = jnp.zeros(scene.hand.n_fingers)

    def one(plan, path, ik, seed):
        key = jax.random.PRNGKey(seed)
        t = jnp.arange(tl.total, dtype=jnp.int32)
        q, w = jax.vmap(lambda t: ro.controls(cfg, scene.hand, plan, path, ik, t,
                                              f.astype(path.dtype)))(t)
        force = jax.vmap(lambda t: ro.perturbation(cfg, key, t, path.dtype))(t)
        return q, w, force

    return jax.jit(jax.vmap(one))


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


class _World:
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
            if not (np.isfinite(qpos).all() and np.abs(qvel).max() < ro.MAX_SPEED
                    and warn.number == 0):  # a NaN velocity fails the comparison too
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
        state["lift_passed"] = bool(ro.lift_passed(cfg, np.float64(rise), np.bool_(diverged)))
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
        """(margin (6,) N, passed (6,) bool) of the six-axis force test (force_steps.py's rules)
        from the rollout's final state in d; zeros where it does not apply."""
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
                if not (np.isfinite(qpos).all() and np.abs(qvel).max() < ro.MAX_SPEED
                        and warn.number == 0):  # a NaN velocity fails the comparison too
                    break
                dx = slip_point(scene, cfg, qpos) - ref
                if not dx @ dx <= slip2:
                    break
                margin[j] = prof[k]
                if k == rise + hold - 1:
                    passed[j] = True
        return margin, passed


def world_inputs(scene: Scene, cfg: GraspConfig, size: np.ndarray, seed: np.ndarray,
                 planned) -> list[dict]:
    """Each world's inputs of _World: the plan's arrays and the open-loop controls and forces."""
    plan, path, ik = planned
    q, w, force = (np.asarray(a, np.float64) for a in _open_loop(scene, static_config(cfg))(
        plan, path, ik, jnp.asarray(seed, jnp.uint32)))
    plan = {k: np.asarray(v, np.float64) for k, v in plan.items()}
    path = np.asarray(path, np.float64)
    q_over = np.asarray(ik["q_overshoot"], np.float64)
    rest = np.asarray(jax.vmap(resting_object_qpos)(jnp.asarray(size, jnp.float32)), np.float64)
    out = []
    for i in range(size.shape[0]):
        qpos0 = np.asarray(scene.home_qpos, np.float64).copy()
        qpos0[np.asarray(scene.wrist_qpos)] = plan["wrist_start"][i]
        qpos0[scene.finger_qpos] = plan["q_open"][i]
        oq = scene.object_qpos
        qpos0[oq:oq + 7] = rest[i]
        qpos0[oq + 2] = size[i, 2] / 2  # exact in float64
        out.append(dict(qpos0=qpos0, q=q[i], wrist=w[i], force=force[i],
                        wrist_start=plan["wrist_start"][i], q_open=plan["q_open"][i],
                        q_squeeze=path[i, -1], q_overshoot=q_over[i]))
    return out


def world_model_keys(scene: Scene, cfg: GraspConfig, size: np.ndarray) -> list[tuple]:
    """Per world: (size (3,) tuple, mass kg) of its MuJoCo C model under cfg's mass policy."""
    if cfg.mass_policy == "fixed":
        mass = np.full(size.shape[0], cfg.object_mass)
    else:  # as MJX computes it (scene.object_mass), per world
        mass = np.asarray([object_mass(jnp.asarray(s), cfg.object_mass, cfg.mass_policy,
                                       scene.nominal_size, scene.shape) for s in size])
    return [(tuple(float(v) for v in s), float(mm)) for s, mm in zip(size, mass)]


def simulate(scene: Scene, cfg: GraspConfig, size: np.ndarray, seed: np.ndarray, planned,
             record: bool = False) -> tuple[dict, dict | None]:
    """Every world of size (n, 3), seed (n,) with its plan (batch.evaluate._plan's output for
    these rows), stepped by MuJoCo C on resolve_threads(cfg) threads.

    Returns (GraspResult's fields {name: (n, ...) numpy}, replay dict as record_rollouts
    gives it (qpos0, ctrl, force, object_pos) or None)."""
    from mjxgrasp.replay.crosscheck import c_model  # noqa: PLC0415 (replay imports batch)

    n = size.shape[0]
    inputs = world_inputs(scene, cfg, size, seed, planned)
    keys = world_model_keys(scene, cfg, size)
    models = {}
    for k in dict.fromkeys(keys):
        models[k] = c_model(scene, np.array(k[0]), k[1], cfg.friction, cfg.physics,
                            cfg.torsional_friction, cfg.rolling_friction)
    worlds = [_World(scene, cfg, models[k], x, record) for k, x in zip(keys, inputs)]
    friction = np.asarray([models[k].geom_friction[scene.object_geom, 0] for k in keys])
    threads = min(resolve_threads(cfg), n)
    # the verdicts' first compile (Ferrari-Canny Q1 dominates it) runs on its own thread while
    # MuJoCo C steps the worlds: XLA's compile and mj_step both release the GIL
    F, tl = scene.hand.n_fingers, ro.Timeline.of(cfg)
    empty = _verdict_args(scene, planned, [_empty_state(F)] * n,
                          [np.zeros((tl.judge - tl.close0, F, 3))] * n, friction, size, N_SLOTS)
    with concurrent.futures.ThreadPoolExecutor(1) as compiler:
        warm = compiler.submit(lambda: jax.block_until_ready(
            _verdicts_fn(scene, static_config(cfg))(*empty)))
        if threads == 1:
            runs = [w.run() for w in worlds]
        else:
            with concurrent.futures.ThreadPoolExecutor(threads) as pool:
                runs = list(pool.map(_World.run, worlds))
        warm.result()
    fields = _results(scene, cfg, planned, runs, friction, size)
    replay = None
    if record:
        replay = dict(qpos0=np.stack([x["qpos0"] for x in inputs]),
                      ctrl=np.stack([r["record"]["ctrl"] for r in runs]),
                      force=np.stack([r["record"]["force"] for r in runs]),
                      object_pos=np.stack([r["record"]["object_pos"] for r in runs]))
    return fields, replay


def _verdict_args(scene: Scene, planned, states: list, trajs: list, friction: np.ndarray,
                  size: np.ndarray, slots: int) -> tuple:
    """rollout.verdicts' inputs for the worlds' carries `states` (_World.run's) and fingertip
    paths, with `slots` judged-contact slots, padded to a few batch sizes (repeats of real
    rows): one compile serves many batches."""
    n = len(states)
    jp, jn = np.zeros((n, slots, 3)), np.zeros((n, slots, 3))
    jm, jf = np.zeros((n, slots), bool), np.zeros((n, slots))
    for i, s in enumerate(states):
        c = s["judge"]
        if c is not None:
            k = len(c[0])
            jp[i, :k], jn[i, :k], jm[i, :k], jf[i, :k] = c[0], c[1], True, c[3]

    def col(name, dtype=np.float64):
        return np.asarray([s[name] for s in states], dtype)

    hold = np.asarray([slots if s["hold_contacts"] is None else s["hold_contacts"]
                       for s in states], np.int32)
    carry = dict(diverged=col("diverged", bool), first_valid=col("first_valid", np.int32),
                 tip_start=col("tip_start"), path_len=col("path_len"), tip_judge=col("tip_judge"),
                 judge_pos=jp, judge_normal=jn, judge_mask=jm, judge_force=jf,
                 judge_center=col("judge_center"), rise=col("rise"), max_disp=col("max_disp"),
                 hold_contacts=hold, lost_steps=col("lost_steps", np.int32))
    dtype = np.dtype(jnp.zeros(()).dtype)
    plan, _, ik = planned
    pad = np.arange(max(8, 1 << (n - 1).bit_length())) % n
    return jax.tree_util.tree_map(
        lambda a: (a.astype(dtype) if a.dtype == np.float64 else a)[pad],
        (plan, ik, carry, np.stack(trajs), np.asarray(friction, np.float64),
         np.asarray(size, np.float64)))


def _empty_state(F: int) -> dict:
    """A carry of _World.run's form holding zeros (the verdicts' compile ahead of the physics)."""
    z3 = np.zeros((F, 3))
    return dict(diverged=False, first_valid=-1, tip_start=z3, path_len=np.zeros(F),
                tip_judge=z3, judge=None, judge_center=np.zeros(3), rise=0.0, max_disp=0.0,
                hold_contacts=None, lost_steps=0)


def _results(scene: Scene, cfg: GraspConfig, planned, runs: list, friction: np.ndarray,
             size: np.ndarray) -> dict:
    """GraspResult's fields from the worlds' runs, through rollout.verdicts (vmapped)."""
    n = len(runs)
    k_max = max([len(r["state"]["judge"][0]) for r in runs if r["state"]["judge"] is not None],
                default=0)
    slots = N_SLOTS * max(1, -(-k_max // N_SLOTS))
    args = _verdict_args(scene, planned, [r["state"] for r in runs], [r["traj"] for r in runs],
                         friction, size, slots)
    out = _verdicts_fn(scene, static_config(cfg))(*args)
    out = {k: np.asarray(v)[:n] for k, v in out.items() if k != "judge_contacts"}
    if cfg.force_test:
        dtype = np.dtype(jnp.zeros(()).dtype)
        out["force_margin"] = np.stack([r["force"][0] for r in runs]).astype(dtype)
        out["wrench_test_passed"] = np.asarray([bool(np.all(r["force"][1])) for r in runs])
    return out


@functools.lru_cache(maxsize=16)
def _verdicts_fn(scene: Scene, cfg: GraspConfig):
    """jit of rollout.verdicts over worlds, from the C carry's fields."""

    names = [f.name for f in dataclasses.fields(ro.SimState)]

    def one(plan, ik, carry, traj, friction, size):
        c = ro.SimState(**{k: carry.get(k) for k in names})
        return ro.verdicts(scene, cfg, plan, ik, c, traj, friction, size)

    return jax.jit(jax.vmap(one))
