"""evaluate_poses: judge grasps that a generator made (a GraspSet) on a floating hand.

    grasps = read_grasps("graspdata/")                 # mjxgrasp.grasp.files
    res = mg.evaluate_poses(grasps, "right_hand.xml", mg.PoseConfig(impl="c"))
    res.success, res.cause, res.robust_rate

The data flow: joints put in the hand's order, derived poses filled in; grasps grouped by
(object, scale), one compiled scene each (model/floating.py); every (grasp, seed) world gets its
schedule (grasp/schedule.py); the kinematic pre-check (sim/touch.py) fails a start that
penetrates deeper than max_penetration unsimulated; the engine (batch/engines) steps the rest
(its run_groups: impl c every group's worlds on one pool, warp on one union model);
metrics/fc.py judges them. On MJX one object's scales share one compile (same structure).
"""

from __future__ import annotations

import dataclasses
import time
import warnings

import numpy as np

from mjxgrasp.batch import engines
from mjxgrasp.grasp import files, schedule
from mjxgrasp.grasp.poses import GraspSet, derive_poses
from mjxgrasp.hands.resolve import pose_hand_mjcf
from mjxgrasp.metrics import fc, failures
from mjxgrasp.model import floating
from mjxgrasp.pose_config import PoseConfig
from mjxgrasp.report.stats import wilson_interval
from mjxgrasp.sim import touch

MISS_SHARE = 0.5  # the pre-check warns when more of the grasps than this miss the object


@dataclasses.dataclass(frozen=True)
class PoseResult:
    """One row per grasp (B,), numpy. success: seed 0 (the file's grasp) held in every
    direction. passed (B, D), displacement (B, D) m, rotation (B, D) degrees: seed 0 per
    direction, at the check it stopped at. seed_success (B, S); robust_rate, robust_low,
    robust_high: the share of seeds held and its 95% Wilson interval. start_penetration,
    start_self_penetration m: seed 0's pregrasp overlaps. grasp_penetration, grasp_distance m,
    links: at the grasp pose (nearest distance within 1 cm; hand bodies within 2 mm). q1: at
    the squeeze pose. squeeze_links: bodies touching after the simulated approach. diverged.
    cause: seed 0's first failed check (metrics.failures.pose_checks): "" (held),
    "penetration", "diverged", "no_contact" or "slip <dir>" (its first failed direction);
    failure: its code (info["causes"][failure] is cause); verdict_margin: its checks' smallest
    margin (metrics.failures.check_margin), >= 0 exactly where held. derived: pregrasp and
    squeeze were derived. source, index, obj_path, obj_scale: where each grasp came from."""

    success: np.ndarray
    passed: np.ndarray
    displacement: np.ndarray
    rotation: np.ndarray
    seed_success: np.ndarray
    robust_rate: np.ndarray
    robust_low: np.ndarray
    robust_high: np.ndarray
    start_penetration: np.ndarray
    start_self_penetration: np.ndarray
    grasp_penetration: np.ndarray
    grasp_distance: np.ndarray
    links: np.ndarray
    q1: np.ndarray
    squeeze_links: np.ndarray
    diverged: np.ndarray
    cause: np.ndarray
    failure: np.ndarray
    verdict_margin: np.ndarray
    derived: np.ndarray
    source: np.ndarray
    index: np.ndarray
    obj_path: np.ndarray
    obj_scale: np.ndarray
    info: dict = dataclasses.field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.success)


def prepare(grasps: GraspSet, scene: floating.PoseScene) -> GraspSet:
    """Joints in the hand's order, and derived rows' pregrasp and squeeze filled in."""
    g = files.order_joints(grasps, scene.joint_names)
    if not g.derived.any():
        return g
    pre, sq = derive_poses(g.grasp, scene.open_q, scene.low, scene.high)
    keep = ~g.derived[:, None]
    return dataclasses.replace(g, pregrasp=np.where(keep, g.pregrasp, pre),
                               squeeze=np.where(keep, g.squeeze, sq))


def scene_of(hand: str, path: str, scale: float, cfg: PoseConfig) -> floating.PoseScene:
    """The PoseScene (kept per object, scale and settings) that evaluates grasps of `path` at
    `scale` with `hand` (a hand MJCF's path or a name of hands.resolve.POSE_HANDS) under cfg."""
    phys = floating.FcPhysics(friction=(cfg.friction, cfg.torsional_friction),
                              noslip_iterations=cfg.noslip_iterations,
                              multiccd=cfg.multiccd_on)
    return floating.cached_scene(pose_hand_mjcf(hand), str(path), float(scale),
                                 float(cfg.object_mass), cfg.protocol, phys,
                                 tuple(cfg.drop_joints), cfg.object_density)


def groups(grasps: GraspSet) -> list[np.ndarray]:
    """Row indices of each (object, scale), in order of first appearance."""
    key = [(p, float(s)) for p, s in zip(grasps.obj_path, grasps.obj_scale)]
    first = {}
    for i, k in enumerate(key):
        first.setdefault(k, []).append(i)
    return [np.array(v) for v in first.values()]


def _start_group(scene: floating.PoseScene, g: GraspSet, cfg: PoseConfig) -> dict:
    """One (object, scale) group of prepared grasps g on its scene before simulating: its
    schedule of W = len(g) x seeds worlds, the pre-check, and the sub-schedule of the worlds
    to simulate (those that do not start too deep)."""
    seeds = np.arange(cfg.seeds)
    s = schedule.build(scene, g, seeds, root_offset=np.asarray(cfg.root_offset),
                       noise_pos=cfg.noise_pos, noise_deg=cfg.noise_deg)
    start = touch.read(scene, s.qpos)
    depth = np.maximum(start.ho_penetration, start.hh_penetration)
    pen = failures.PENETRATION.failed({"start_penetration": depth}, cfg)
    run = np.flatnonzero(~pen)
    sub = dataclasses.replace(s, **{k: getattr(s, k)[run] for k in (
        "qpos", "ctrl0", "mocap_pos0", "mocap_quat0", "ctrl", "hand_pos", "hand_quat",
        "force")})
    return dict(scene=scene, g=g, s=s, start=start, depth=depth, pen=pen, run=run, sub=sub)


def _finish_group(r: dict, tr, cfg: PoseConfig) -> dict:
    """The group of _start_group's r judged from the Trace tr of its simulated worlds (None:
    none simulated): per-world arrays."""
    scene, s, pen, run = r["scene"], r["s"], r["pen"], r["run"]
    W, D, C = s.n_worlds, s.force.shape[1], s.n_checks
    checks = np.repeat(s.qpos[:, None, None, scene.obj_qpos:scene.obj_qpos + 7], D, 1)
    checks = np.repeat(checks, C, 2)
    diverged = np.zeros((W, D), bool)
    ran = np.ones((W, D), bool)
    aq = s.qpos.copy()
    steps = 0
    if tr is not None:
        checks[run], diverged[run], aq[run], steps = tr.checks, tr.diverged, \
            tr.approach_qpos, tr.steps
        if tr.ran is not None:
            ran[run] = tr.ran
    ref = s.qpos[:, scene.obj_qpos:scene.obj_qpos + 7] + np.r_[s.ref_offset, 0, 0, 0, 0]
    v = fc.judge(ref, checks, diverged, cfg.max_translation, cfg.max_rotation, ran)
    v = dataclasses.replace(v, passed=v.passed & ~pen[:, None])
    squeeze_links = touch.read(scene, aq).links
    q = dict(start_penetration=r["depth"], diverged=v.diverged.any(axis=1),
             squeeze_links=squeeze_links, passed=v.passed, displacement=v.displacement,
             rotation=v.rotation)
    _, failure, cause, margin = failures.judge_poses(q, cfg,
                                                     schedule.direction_names(cfg.protocol))
    return dict(r, verdict=v, steps=steps, squeeze_links=squeeze_links, failure=failure,
                cause=cause, verdict_margin=margin)


def _simulate(eng, started: list[dict], cfg: PoseConfig) -> list:
    """The Trace of each started group's simulated worlds (None where there are none): all of
    them in one call of the engine's run_groups (one pool or union where it has one)."""
    todo = [r for r in started if len(r["run"])]
    traces = eng.run_groups([(r["scene"], r["sub"]) for r in todo],
                            (cfg.max_translation, cfg.max_rotation))
    it = iter(traces)
    return [next(it) if len(r["run"]) else None for r in started]


def _pose_metrics(scene, g: GraspSet, root_offset) -> dict:
    """Kinematic metrics of seed 0 at the grasp and squeeze poses (files' values)."""
    out = {}
    for name in ("grasp", "squeeze"):
        q = np.tile(scene.mj_model.qpos0, (len(g), 1))
        q[:, :7] = schedule.compose(getattr(g, name)[:, :7], np.asarray(root_offset))
        q[:, scene.hand_qpos] = getattr(g, name)[:, 7:]
        q[:, scene.obj_qpos:scene.obj_qpos + 7] = g.obj_pose
        t = touch.read(scene, q)
        out[name] = (t, q)
    return out


def evaluate_poses(grasps: GraspSet, hand, cfg: PoseConfig = PoseConfig(), *,
                   progress=None) -> PoseResult:
    """Judge every grasp of `grasps` with `hand` under `cfg`; progress (optional) is called
    with the number of grasps finished after each (object, scale).

    hand: a hand MJCF's path, or a name of hands.resolve.POSE_HANDS: "shadow" (MuJoCo
    Menagerie's Shadow Hand as the mujoco-mjx wheel ships it; HandFileError if that copy is
    absent or changed), "dexhand", "fourfinger" (the shipped hands' MJCFs in models/)."""
    eng = engines.of(cfg)
    dirs = schedule.direction_names(cfg.protocol)
    t0 = time.perf_counter()
    parts = groups(grasps)
    prepared, metrics = [], []  # the grasp and squeeze poses' contacts, before simulating
    for idx in parts:
        g = grasps.take(idx)
        scene = scene_of(hand, g.obj_path[0], g.obj_scale[0], cfg)
        prepared.append((scene, prepare(g, scene)))
        metrics.append(_pose_metrics(*prepared[-1], cfg.root_offset))
    _warn_misses(np.concatenate([m["grasp"][0].ho_penetration for m in metrics]),
                 np.concatenate([m["grasp"][0].ho_distance for m in metrics]))
    started = [_start_group(scene, g, cfg) for scene, g in prepared]
    rows, steps = [], 0
    for idx, r, tr, pm in zip(parts, started, _simulate(eng, started, cfg), metrics):
        r = _finish_group(r, tr, cfg)
        steps += r["steps"]
        rows.append((idx, r, pm))
        if progress is not None:
            progress(len(idx))
    res = _assemble(grasps, rows, cfg)
    info = dict(impl=cfg.impl, steps=steps, wall_time_s=time.perf_counter() - t0,
                multiccd=cfg.multiccd_on,
                seeds=cfg.seeds, directions=list(dirs),
                causes=["", *(c for c, _ in failures.pose_checks(dirs))])
    return dataclasses.replace(res, info=info)


def _assemble(grasps: GraspSet, rows, cfg: PoseConfig) -> PoseResult:
    B, S = len(grasps), cfg.seeds
    D = len(schedule.direction_names(cfg.protocol))
    f = {k: np.zeros((B, D)) for k in ("displacement", "rotation")}
    f["passed"] = np.zeros((B, D), bool)
    one = {k: np.zeros(B) for k in ("start_penetration", "start_self_penetration",
                                    "grasp_penetration", "grasp_distance", "q1")}
    ints = {k: np.zeros(B, int) for k in ("links", "squeeze_links")}
    seed_success = np.zeros((B, S), bool)
    diverged = np.zeros(B, bool)
    cause = np.full(B, "", dtype=object)
    failure = np.zeros(B, np.int32)
    margin = np.zeros(B, np.float32)
    for idx, r, pm in rows:
        v, s0 = r["verdict"], slice(0, None, S)  # seed 0 of each grasp
        seed_success[idx] = v.passed.all(axis=1).reshape(len(idx), S)
        f["passed"][idx], f["displacement"][idx] = v.passed[s0], v.displacement[s0]
        f["rotation"][idx] = v.rotation[s0]
        one["start_penetration"][idx] = r["start"].ho_penetration[s0]
        one["start_self_penetration"][idx] = r["start"].hh_penetration[s0]
        tg, _ = pm["grasp"]
        one["grasp_penetration"][idx], one["grasp_distance"][idx] = tg.ho_penetration, \
            tg.ho_distance
        ints["links"][idx] = tg.links
        ts, qs = pm["squeeze"]
        one["q1"][idx] = touch.q1(r["scene"], ts, qs, cfg.friction)
        ints["squeeze_links"][idx] = r["squeeze_links"][s0]
        diverged[idx] = v.diverged[s0].any(axis=1)
        cause[idx], failure[idx], margin[idx] = r["cause"][s0], r["failure"][s0], \
            r["verdict_margin"][s0]
    k = seed_success.sum(axis=1)
    lo, hi = wilson_interval(k, np.full(B, S))
    return PoseResult(success=seed_success[:, 0], seed_success=seed_success, robust_rate=k / S,
                      robust_low=np.asarray(lo), robust_high=np.asarray(hi), diverged=diverged,
                      cause=cause.astype(str), failure=failure, verdict_margin=margin,
                      derived=grasps.derived, source=grasps.source,
                      index=grasps.index, obj_path=grasps.obj_path, obj_scale=grasps.obj_scale,
                      **f, **one, **ints)


def _warn_misses(penetration: np.ndarray, distance: np.ndarray) -> None:
    """Warn, before simulating, when most grasps (B,) penetrate the object deeper than 1 cm or
    touch nothing within 1 cm (penetration, distance m at the grasp pose)."""
    miss = (penetration > 0.01) | (distance >= 0.01 - 1e-12)
    share = float(miss.mean()) if len(miss) else 0.0
    if share > MISS_SHARE:
        warnings.warn(
            f"{share:.0%} of the grasps penetrate the object deeper than 1 cm or touch nothing "
            "within 1 cm at the grasp pose: the likely cause is a wrong hand root offset "
            "(PoseConfig.root_offset, --root-offset: grasps made on a URDF whose root differs "
            "from the MJCF's) or a wrong joint order (the files' columns against the MJCF's "
            "joints)", stacklevel=3)
