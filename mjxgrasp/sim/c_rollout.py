"""impl="c": the closed-loop grasp rollout stepped by MuJoCo C, the worlds on a thread pool.

The plan stage (planner and IK) stays the batched JAX one; its open-loop inputs (the controls
of every step with no overshoot and the perturbation forces, both rollout.py's own functions)
are computed for all worlds in one small compiled call. Each world then runs in MuJoCo C
(float64, one MjModel per distinct object size, mass and friction, model.c_model) through
the same phases as the MJX rollout, with the same closed-loop input (each finger's overshoot
progress, from its contacts after every step) and the same per-step bookkeeping, followed by
the six-axis force test as steps of the same world. The carry it accumulates is rollout.py's
SimState, and the verdicts come from rollout.verdicts, so the engines can only disagree
through their physics.

MuJoCo releases the GIL in mj_step, so a pool of threads steps worlds in parallel (or, with
GraspConfig.c_processes, of processes: sim/c_pool.py); each world is one task and its result
depends on nothing but its own inputs, so results depend neither on the worker count nor on the
pool. A world whose state turns non-finite, too fast (thresholds.MAX_SPEED) or whose
accelerations MuJoCo rejected (its mjWARN_BADQACC reset) is diverged and stops there.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import functools
import os

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.batching import bucket_size
from mjxgrasp.config import GraspConfig
from mjxgrasp.model.scene import Scene, object_mass, resting_object_qpos
from mjxgrasp.sim import rollout as ro
from mjxgrasp.sim.c_pool import stepper
from mjxgrasp.xla import jit

N_SLOTS = 16  # hand-object contact slots of the judged grasp (more are kept: rounded up by 16)


def resolve_threads(cfg: GraspConfig) -> int:
    """Worker threads of impl="c": cfg.c_threads, or (0) every CPU this process may run on."""
    if cfg.c_threads:
        return cfg.c_threads
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return os.cpu_count() or 1


def static_config(cfg: GraspConfig) -> GraspConfig:
    """cfg with the fields that do not enter the compiled pieces (config.DYNAMIC_FIELDS)
    at their defaults: the key of their compiles (GraspConfig.static, as every engine's)."""
    return cfg.static()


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

    # not the stages' options (fusion emitters kept): the controls (float32) stay those that
    # every impl c result so far was stepped with
    return jit(jax.vmap(one), stage=False)


def world_inputs(scene: Scene, cfg: GraspConfig, size: np.ndarray, seed: np.ndarray,
                 planned) -> list[dict]:
    """Each world's inputs of World: the plan's arrays and the open-loop controls and forces."""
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
    else:  # as MJX computes it (scene.object_mass), every world in one call
        mass = np.asarray(jax.vmap(lambda s: object_mass(
            s, cfg.object_mass, cfg.mass_policy, scene.nominal_size, scene.shape))(
            jnp.asarray(size, jnp.float32)), np.float64)
    return [(tuple(float(v) for v in s), float(mm)) for s, mm in zip(size, mass)]


def warm_up(scene: Scene, cfg: GraspConfig, plan_shapes, n: int, rows: int | None = None
            ) -> tuple:
    """Compile (by calling them on zeros) the open-loop inputs of `rows` worlds (a call of
    the plan stage; None: n) and the verdicts of n worlds, each on a thread of its own, while
    the caller compiles and runs the plan stage: XLA's compiles release the GIL. plan_shapes:
    jax.eval_shape of the plan stage, or its output (any leading size).
    Returns (inputs, verdicts) futures for simulate's `warm`."""
    rows = n if rows is None else rows

    def zeros(k):
        return jax.tree_util.tree_map(lambda a: np.zeros((k,) + a.shape[1:], a.dtype),
                                      plan_shapes)

    F, tl = scene.hand.n_fingers, ro.Timeline.of(cfg)
    scfg = static_config(cfg)

    def inputs():
        world_inputs(scene, scfg, np.full((rows, 3), 0.05), np.zeros(rows, np.int64),
                     zeros(rows))

    def verdicts():
        empty = _verdict_args(scene, zeros(n), [_empty_state(F)] * n,
                              [np.zeros((tl.judge - tl.close0, F, 3))] * n, np.ones(n),
                              np.full((n, 3), 0.05), N_SLOTS)
        jax.block_until_ready(_verdicts_fn(scene, scfg)(*empty))

    pool = concurrent.futures.ThreadPoolExecutor(2)
    futures = (pool.submit(inputs), pool.submit(verdicts))
    pool.shutdown(wait=False)
    return futures


def simulate(scene: Scene, cfg: GraspConfig, size: np.ndarray, seed: np.ndarray, n: int,
             plans, record: bool = False, warm: tuple | None = None
             ) -> tuple[dict, dict | None]:
    """The first n worlds of size (m, 3), seed (m,) (m >= n: the rows after n repeat real
    ones, so every call of the plan stage has its compiled shape), stepped by MuJoCo C on
    resolve_threads(cfg) threads (or processes: sim/c_pool.py). plans: (rows (k,),
    plan_and_solve of those rows as numpy) for every row, in chunks of the open-loop inputs'
    compiled shape (batch.plans.WorldPlans: each distinct grasp planned once); each is asked for
    while the worlds of the ones before it run, so the plan stage and MuJoCo C work at the same
    time. warm: warm_up's futures (started before the plan), each waited for where its compile
    is needed; None: started here.

    Returns (GraspResult's fields {name: (n, ...) numpy}, replay dict as record_rollouts
    gives it (qpos0, ctrl, force, object_pos) or None)."""
    keys = world_model_keys(scene, cfg, size[:n])
    inputs, runs, parts = [None] * n, [None] * n, []
    pool = stepper(scene, cfg, min(resolve_threads(cfg), n))
    failed = True
    try:
        for ix, planned in plans:
            if warm is None:  # the verdicts' compile (Q1 dominates it) overlaps the physics
                warm = warm_up(scene, cfg, planned, n, len(ix))
            warm[0].result()
            parts.append((ix, planned))
            for row, x in zip(ix, world_inputs(scene, cfg, size[ix], seed[ix], planned)):
                if row < n:
                    inputs[row] = x
                    runs[row] = pool.submit(keys[row], x, record)
        runs = [r.result() for r in runs]
        failed = False
    finally:
        pool.close(failed)
    order = np.argsort(np.concatenate([ix for ix, _ in parts]))[:n]
    planned = jax.tree_util.tree_map(lambda *xs: np.concatenate(xs)[order],
                                     *[p for _, p in parts])
    friction = np.asarray([r["friction"] for r in runs])
    warm[1].result()
    fields = _results(scene, cfg, planned, runs, friction, size[:n])
    replay = None
    if record:
        replay = dict(qpos0=np.stack([x["qpos0"] for x in inputs]),
                      ctrl=np.stack([r["record"]["ctrl"] for r in runs]),
                      force=np.stack([r["record"]["force"] for r in runs]),
                      object_pos=np.stack([r["record"]["object_pos"] for r in runs]))
    return fields, replay


def _verdict_args(scene: Scene, planned, states: list, trajs: list, friction: np.ndarray,
                  size: np.ndarray, slots: int) -> tuple:
    """rollout.verdicts' inputs for the worlds' carries `states` (World.run's) and fingertip
    paths, with `slots` judged-contact slots, padded to a bucket size (batching.bucket_size,
    repeats of real rows): one compile serves many batches."""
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
    pad = np.arange(bucket_size(n)) % n
    return jax.tree_util.tree_map(
        lambda a: (a.astype(dtype) if a.dtype == np.float64 else a)[pad],
        (plan, ik, carry, np.stack(trajs), np.asarray(friction, np.float64),
         np.asarray(size, np.float64)))


def _empty_state(F: int) -> dict:
    """A carry of World.run's form holding zeros (the verdicts' compile ahead of the physics)."""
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

    return jit(jax.vmap(one))
