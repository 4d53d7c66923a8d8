"""Grasps that a generator made, as values: the second source of plans beside the planner.

A grasp is an object (a path, a uniform scale, a pose) and three hand poses, each the hand
root's pose followed by the hand's joint angles:

    pregrasp -> grasp -> squeeze       (B, 7 + J): [x, y, z, qw, qx, qy, qz, q_1 ... q_J]

positions in m, quaternions scalar first (MuJoCo's order), joint angles in rad (slides in m) in
the order `joint_names` names (None: the hand MJCF's joint order). The layout is
DexGraspBench's (github.com/JYChen18/DexGraspBench, src/util/hand_util.py): the root pose is
the pose of the hand MJCF's root frame in the world, the object's pose is its free joint's.

grasp/files.py reads the field's files into a GraspSet; batch/poses.py evaluates one.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mjxgrasp.errors import InputError

ROOT = 7  # root pose columns: x, y, z, qw, qx, qy, qz
POSES = ("pregrasp", "grasp", "squeeze")
# A grasp stored with one pose gets the other two by this rule (the field's converters): the
# joints opened by 10% towards the hand's open pose for the pregrasp, closed 10% further for
# the squeeze (mjxgrasp.grasp.poses.derive_poses); the root pose is the grasp's for all three.
DERIVE_FRACTION = 0.1


@dataclasses.dataclass(frozen=True)
class GraspSet:
    """B grasps: numpy arrays with leading dimension B.

    obj_path (B,) str: the object (a folder of convex pieces or a mesh file), resolved.
    obj_scale (B,) float: uniform scale of the object's vertices.
    obj_pose (B, 7): the object's pose [x, y, z, qw, qx, qy, qz], m.
    pregrasp, grasp, squeeze (B, 7 + J): hand root pose then J joint angles.
    source (B,) str: the file each grasp came from. index (B,) int: its row in that file.
    derived (B,) bool: pregrasp and squeeze were derived from the grasp (DERIVE_FRACTION).
    joint_names: the names of the J joint columns, or None for the MJCF's joint order.
    """

    obj_path: np.ndarray
    obj_scale: np.ndarray
    obj_pose: np.ndarray
    pregrasp: np.ndarray
    grasp: np.ndarray
    squeeze: np.ndarray
    source: np.ndarray
    index: np.ndarray
    derived: np.ndarray
    joint_names: tuple[str, ...] | None = None

    def __post_init__(self):
        check_grasp_set(self)

    def __len__(self) -> int:
        return len(self.obj_scale)

    @property
    def n_joints(self) -> int:
        return self.grasp.shape[1] - ROOT

    def take(self, rows) -> GraspSet:
        """The grasps at `rows` (indices or a boolean mask), in that order."""
        rows = np.asarray(rows)
        arrays = {f.name: getattr(self, f.name)[rows] for f in dataclasses.fields(self)
                  if f.name != "joint_names"}
        return GraspSet(**arrays, joint_names=self.joint_names)


def concat(sets: list[GraspSet]) -> GraspSet:
    """One GraspSet of several with the same joint columns, in order."""
    if not sets:
        raise InputError("grasps: no grasps to concatenate")
    names = {s.joint_names for s in sets}
    widths = {s.n_joints for s in sets}
    if len(names) > 1 or len(widths) > 1:
        raise InputError(f"grasps: files with other joint columns cannot be evaluated together "
                         f"({sorted(widths)} joints; names {sorted(map(str, names))})")
    arrays = {f.name: np.concatenate([getattr(s, f.name) for s in sets])
              for f in dataclasses.fields(GraspSet) if f.name != "joint_names"}
    return GraspSet(**arrays, joint_names=sets[0].joint_names)


def check_grasp_set(g: GraspSet) -> None:
    """InputError naming the field unless every array has B rows, the right width and finite
    values (quaternions non-zero; scales positive)."""
    b = len(np.shape(g.obj_scale)) and np.shape(g.obj_scale)[0]
    where = f" (from {g.source[0]})" if np.size(g.source) else ""
    for name in ("obj_path", "obj_scale", "source", "index", "derived"):
        if np.shape(getattr(g, name)) != (b,):
            raise InputError(f"{name}: shape (B,) = ({b},) expected, got "
                             f"{np.shape(getattr(g, name))}{where}")
    if np.shape(g.obj_pose) != (b, ROOT):
        raise InputError(f"obj_pose: shape ({b}, 7) expected, got {np.shape(g.obj_pose)}{where}")
    width = np.shape(g.grasp)[1] if np.ndim(g.grasp) == 2 else -1
    for name in POSES:
        a = getattr(g, name)
        if np.ndim(a) != 2 or a.shape != (b, width) or width < ROOT:
            raise InputError(f"{name}_qpos: shape ({b}, 7 + J) like grasp_qpos "
                             f"{np.shape(g.grasp)} expected, got {np.shape(a)}{where}")
    for name in ("obj_scale", "obj_pose", *POSES):
        a = np.asarray(getattr(g, name), np.float64)
        if not np.all(np.isfinite(a)):
            rows = np.flatnonzero(~np.isfinite(a).reshape(b, -1).all(axis=1))
            raise InputError(f"{name}: non-finite values in rows {rows[:8].tolist()}{where}")
    if np.any(np.asarray(g.obj_scale) <= 0):
        raise InputError(f"obj_scale: must be > 0, got {np.min(g.obj_scale)}{where}")
    for name, a in (("obj_pose", g.obj_pose), *((n, getattr(g, n)) for n in POSES)):
        if np.any(np.linalg.norm(np.asarray(a)[:, 3:ROOT], axis=1) < 1e-9):
            raise InputError(f"{name}: a zero quaternion (columns 3:7, qw qx qy qz){where}")
    if g.joint_names is not None and len(g.joint_names) != width - ROOT:
        raise InputError(f"joint_names: {len(g.joint_names)} names for {width - ROOT} joint "
                         f"columns{where}")


def derive_poses(grasp: np.ndarray, open_q: np.ndarray, low: np.ndarray, high: np.ndarray,
                 fraction: float = DERIVE_FRACTION) -> tuple[np.ndarray, np.ndarray]:
    """(pregrasp, squeeze) (B, 7 + J) of grasp poses (B, 7 + J): the root pose kept, each
    joint moved by `fraction` of its distance from the open pose `open_q` (J,): back towards it
    for the pregrasp, away from it for the squeeze, clipped to [low, high] (J,)."""
    grasp = np.asarray(grasp, np.float64)
    q = grasp[:, ROOT:]
    step = fraction * (q - np.asarray(open_q, np.float64))
    pre, sq = grasp.copy(), grasp.copy()
    pre[:, ROOT:] = np.clip(q - step, low, high)
    sq[:, ROOT:] = np.clip(q + step, low, high)
    return pre, sq
