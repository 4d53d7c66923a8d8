"""The field's verdict on a grasp (DexGraspBench, github.com/JYChen18/DexGraspBench, src/task/
eval_func/base.py and src/util/rot_util.py), written once for every engine: the object must
stay within TRANS m and ANGLE degrees of its pose at the start, at every check of every
direction; a direction stops at its first failed check. Engines stop early with `holds`
(MuJoCo C) or judge the whole record afterwards with `judge` (MJX, Warp): the same verdict.
"""

from __future__ import annotations

import dataclasses

import numpy as np


TRANS = 0.05  # m
ANGLE = 15.0  # degrees
MAX_PENETRATION = 0.01  # m: a start deeper in the object (or in itself) fails before simulating
CONTACT_RANGE = 0.01  # m: the pre-check's "touches the object" distance


def delta_pose(ref: np.ndarray, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distance m, rotation angle degrees) of poses (..., 7) [p, q wxyz] from ref (..., 7):
    |p - p_ref| and 2 acos(w) of q q_ref^-1 (the field's np_get_delta_qpos: w clipped to 1,
    not its absolute value, so a turn past 180 degrees reads as more than 180)."""
    ref = np.asarray(ref, np.float64)
    pose = np.asarray(pose, np.float64)
    d = np.linalg.norm(pose[..., :3] - ref[..., :3], axis=-1)
    q1, q2 = ref[..., 3:7], pose[..., 3:7]
    # w of q2 * conj(q1) for unit q1 (tq.qinverse divides by |q1|^2; MuJoCo's are unit)
    w = (q2 * q1).sum(axis=-1) / (q1 * q1).sum(axis=-1)
    return d, np.degrees(2 * np.arccos(np.minimum(w, 1.0)))


def holds(ref, pose, trans: float = TRANS, angle: float = ANGLE):
    """bool (...): pose (..., 7) within trans m and angle degrees of ref (..., 7); False for
    a non-finite pose."""
    d, a = delta_pose(ref, pose)
    return (d < trans) & (a < angle)


@dataclasses.dataclass(frozen=True)
class Verdict:
    """Per world and direction (W, D): passed, diverged, stop (index of the check the direction
    stopped at: its first failed one, else the last), displacement m and rotation degrees at
    that check."""

    passed: np.ndarray
    diverged: np.ndarray
    stop: np.ndarray
    displacement: np.ndarray
    rotation: np.ndarray


def judge(ref: np.ndarray, checks: np.ndarray, diverged: np.ndarray, trans: float = TRANS,
          angle: float = ANGLE, ran: np.ndarray | None = None) -> Verdict:
    """The verdict of object poses checks (W, D, C, 7) against ref (W, 7), with diverged
    (W, D) from the engine (a diverged direction fails). ran (W, D): directions simulated
    (None: all); one not run neither passes nor diverges, its displacement and rotation NaN."""
    d, a = delta_pose(ref[:, None, None, :], checks)
    ok = (d < trans) & (a < angle)
    fail = ~ok
    first = np.where(fail.any(axis=-1), fail.argmax(axis=-1), ok.shape[-1] - 1)
    take = first[..., None]
    ran = np.ones(diverged.shape, bool) if ran is None else np.asarray(ran, bool)
    diverged = (np.asarray(diverged, bool) | ~np.isfinite(checks).all(axis=(-1, -2))) & ran
    nan = np.where(ran, 0.0, np.nan)
    return Verdict(passed=ok.all(axis=-1) & ~diverged & ran, diverged=diverged, stop=first,
                   displacement=np.take_along_axis(d, take, -1)[..., 0] + nan,
                   rotation=np.take_along_axis(a, take, -1)[..., 0] + nan)

