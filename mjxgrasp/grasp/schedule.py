"""From grasp poses to the open-loop inputs of every world: the field's test as a schedule.

Protocol "fc" (DexGraspBench's fcMocapEval, github.com/JYChen18/DexGraspBench, src/task/
eval_func/fc_mocap.py): reset to the pregrasp (mocap at its root pose, joints and position
targets at its angles, the object at its pose); pregrasp -> grasp and grasp -> squeeze, each in
UPDATES target updates of INNER physics steps (mocap pose linear in position and slerp in
rotation, joint targets linear, the first update one step of ten past the start); then a force
of FORCE_SCALE x the object's mass newtons on the object along one direction for HOLD_STEPS
steps (2 s at 4 ms), checked every CHECK_EVERY steps. Each direction is its own world restarted
from the pregrasp; engines may share the deterministic approach between them.
Protocol "lift": gravity on, a floor under the object, the same approach, then the hand's root
raised LIFT_HEIGHT in UPDATES updates, then held HOLD_STEPS steps with no force (one direction).

Beyond the field: perturbation seeds. Seed 0 is the file's grasp; seed s > 0 moves the whole
grasp (all three root poses, rigidly about the object's centre) by a random offset (uniform
in a ball of `noise_pos` m, a rotation of uniform angle up to `noise_deg` about a random axis)
and rotates the six force directions together by a random rotation.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from mjxgrasp import directions
from mjxgrasp.grasp.poses import POSES, ROOT, GraspSet

UPDATES = 10
INNER = 10
HOLD_STEPS = 500
CHECK_EVERY = 50
FORCE_SCALE = 10.0
LIFT_HEIGHT = 0.1
# protocol "fc"'s directions (directions.py's table) in the field's evaluator's order: results'
# per-direction columns, and a grasp's first failed direction names its slip
DIRECTION_NAMES = ("-x", "+x", "-y", "+y", "-z", "+z")
DIRECTIONS = directions.vectors(DIRECTION_NAMES)


@dataclasses.dataclass(frozen=True)
class Schedule:
    """Open-loop inputs of W worlds, each run in D directions (numpy, float64).

    qpos (W, nq): the initial state (qvel 0). ctrl0 (W, nu), mocap_pos0 (W, nmocap, 3),
    mocap_quat0 (W, nmocap, 4): inputs at the reset. ctrl (W, U, nu), hand_pos (W, U, 3),
    hand_quat (W, U, 4): the hand's position targets and mocap pose of each of the U updates,
    each held `inner` steps. force (W, D, 6): the object's applied wrench (world frame, N and
    N m) in the hold phase of each direction. hold_steps, check_every: the hold phase's length
    and its checks, steps. ref_offset (3,): the check's reference is the object's start pose
    moved by this (lift: up by LIFT_HEIGHT).
    """

    qpos: np.ndarray
    ctrl0: np.ndarray
    mocap_pos0: np.ndarray
    mocap_quat0: np.ndarray
    ctrl: np.ndarray
    hand_pos: np.ndarray
    hand_quat: np.ndarray
    force: np.ndarray
    inner: int = INNER
    hold_steps: int = HOLD_STEPS
    check_every: int = CHECK_EVERY
    ref_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def n_worlds(self) -> int:
        return self.qpos.shape[0]

    @property
    def n_checks(self) -> int:
        return self.hold_steps // self.check_every

    @property
    def approach_steps(self) -> int:
        return self.ctrl.shape[1] * self.inner


def compose(pose: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """Poses (..., 7) [p, q wxyz] composed with a fixed offset (7,) in their own frame: the
    pose of the hand MJCF's root when `pose` is the file's root and `offset` the MJCF root in
    it (p + R(q) p_o, q * q_o). The quaternions are multiplied as they are (not normalised),
    so the identity offset returns the file's poses bit for bit, as the field's evaluator
    uses them."""
    pose = np.asarray(pose, np.float64)
    offset = np.asarray(offset, np.float64)
    out = np.empty_like(pose)
    out[..., :3] = pose[..., :3] + Rotation.from_quat(pose[..., 3:7], scalar_first=True).apply(
        offset[:3])
    out[..., 3:7] = quat_mul(pose[..., 3:7], offset[3:7])
    return out


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products a b of quaternions (..., 4) wxyz, unnormalised (MuJoCo's mju_mulQuat)."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, np.float64), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.broadcast_to(b, np.shape(a)).astype(np.float64), -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw],
                    axis=-1)


def interpolate(a: np.ndarray, b: np.ndarray, n: int = UPDATES) -> np.ndarray:
    """(n, 7) root poses from a to b (7,), excluding a, ending at b: linear positions, slerp
    rotations (DexGraspBench's interplote_pose)."""
    slerp = Slerp([0, 1], Rotation.from_quat(np.stack([a[3:7], b[3:7]]), scalar_first=True))
    pos = np.linspace(a[:3], b[:3], n + 1)[1:]
    quat = slerp(np.linspace(0, 1, n + 1))[1:].as_quat(scalar_first=True)
    return np.concatenate([pos, quat], axis=1)


def perturbations(n: int, seeds: np.ndarray, noise_pos: float, noise_deg: float):
    """(offset (n, 3) m, rotation of the grasp (n,) Rotation, rotation of the force
    directions (n,) Rotation) of each world's seed; seed 0: none."""
    pos = np.zeros((n, 3))
    rot = np.zeros((n, 3))
    frot = np.zeros((n, 3))
    for i, s in enumerate(seeds):
        if s == 0:
            continue
        rng = np.random.default_rng([int(s), 20261224])
        u = rng.normal(size=3)
        pos[i] = noise_pos * rng.uniform() ** (1 / 3) * u / np.linalg.norm(u)
        a = rng.normal(size=3)
        rot[i] = np.deg2rad(noise_deg) * rng.uniform() * a / np.linalg.norm(a)
        frot[i] = Rotation.random(random_state=rng).as_rotvec()
    return pos, Rotation.from_rotvec(rot), Rotation.from_rotvec(frot)


def _move_grasp(poses: dict, obj_pose: np.ndarray, pos, rot) -> dict:
    """Each root pose (W, 7) moved rigidly about the object's position by rotation rot, then by pos."""
    out = {}
    c = obj_pose[:, :3]
    for k, p in poses.items():
        q = p.copy()
        q[:, :3] = c + rot.apply(p[:, :3] - c) + pos
        q[:, 3:7] = (rot * Rotation.from_quat(p[:, 3:7], scalar_first=True)).as_quat(
            scalar_first=True)
        out[k] = q
    return out


def build(scene, grasps: GraspSet, seeds: np.ndarray, *, root_offset=None, noise_pos=0.005,
          noise_deg=5.0) -> Schedule:
    """The schedule of every (grasp, seed) world, grasp-major (world w = grasp w // S, seed
    seeds[w % S]), for PoseScene `scene`; grasps' joints in the hand's order (files.order_joints)."""
    m = scene.mj_model
    S = len(seeds)
    g = grasps.take(np.repeat(np.arange(len(grasps)), S))
    W = len(g)
    wseeds = np.tile(np.asarray(seeds), len(grasps))
    off = np.array([0, 0, 0, 1, 0, 0, 0.0]) if root_offset is None else np.asarray(root_offset)
    q = {k: getattr(g, k) for k in POSES}
    roots = {k: compose(v[:, :ROOT], off) for k, v in q.items()}
    dpos, drot, frot = perturbations(W, wseeds, noise_pos, noise_deg)
    moved = wseeds != 0  # seed 0 keeps the file's poses bit for bit
    if moved.any():
        new = _move_grasp({k: v[moved] for k, v in roots.items()}, g.obj_pose[moved],
                          dpos[moved], drot[moved])
        for k in roots:
            roots[k][moved] = new[k]
    qpos = np.tile(m.qpos0, (W, 1))
    qpos[:, :ROOT] = roots["pregrasp"]
    qpos[:, scene.hand_qpos] = q["pregrasp"][:, ROOT:]
    qpos[:, scene.obj_qpos:scene.obj_qpos + 7] = g.obj_pose
    mpos = np.tile(m.body_pos[m.body_mocapid >= 0][np.argsort(m.body_mocapid[m.body_mocapid >= 0])],
                   (W, 1, 1))
    mquat = np.zeros((W, m.nmocap, 4))
    mquat[..., 0] = 1
    mpos[:, scene.hand_mocap] = roots["pregrasp"][:, :3]
    mquat[:, scene.hand_mocap] = roots["pregrasp"][:, 3:7]
    stages = [("pregrasp", "grasp"), ("grasp", "squeeze")]
    targets = {k: q[k][:, ROOT:] @ scene.ctrl_map.T for k in POSES}
    if scene.protocol == "lift":
        lifted = roots["squeeze"].copy()
        lifted[:, 2] += LIFT_HEIGHT
        roots["lift"], targets["lift"] = lifted, targets["squeeze"]
        stages.append(("squeeze", "lift"))
        mpos[:, scene.floor_mocap] = [0, 0, 0]
        mpos[:, scene.floor_mocap, 2] = _floor_height(scene, g.obj_pose)
    hp, hq, ctrl = [], [], []
    for a, b in stages:
        path = np.stack([interpolate(roots[a][i], roots[b][i]) for i in range(W)])
        hp.append(path[..., :3])
        hq.append(path[..., 3:7])
        ctrl.append(np.linspace(targets[a], targets[b], UPDATES + 1, axis=1)[:, 1:])
    return Schedule(
        qpos=qpos, ctrl0=targets["pregrasp"], mocap_pos0=mpos, mocap_quat0=mquat,
        ctrl=np.concatenate(ctrl, axis=1), hand_pos=np.concatenate(hp, axis=1),
        hand_quat=np.concatenate(hq, axis=1), force=_forces(scene, frot, wseeds),
        ref_offset=(0.0, 0.0, LIFT_HEIGHT if scene.protocol == "lift" else 0.0))


def direction_names(protocol: str) -> tuple[str, ...]:
    """The directions a world of `protocol` is judged in, in order: DIRECTION_NAMES under
    "fc", the one hold after the lift ("lift",) under "lift"."""
    return ("lift",) if protocol == "lift" else DIRECTION_NAMES


def _forces(scene, frot: Rotation, seeds: np.ndarray) -> np.ndarray:
    W = len(seeds)
    if scene.protocol == "lift":
        return np.zeros((W, 1, 6))
    f = np.zeros((W, len(DIRECTIONS), 6))
    for d, u in enumerate(DIRECTIONS):
        f[:, d, :3] = np.where((seeds == 0)[:, None], u, frot.apply(u))
    return FORCE_SCALE * scene.mass * f


def _floor_height(scene, obj_pose: np.ndarray) -> np.ndarray:
    """(W,) the height of the object's lowest vertex at each pose, m: the floor touches it."""
    r = Rotation.from_quat(obj_pose[:, 3:7], scalar_first=True)
    z = np.stack([r[i].apply(scene.vertices)[:, 2] for i in range(len(obj_pose))])
    return obj_pose[:, 2] + z.min(axis=1)
