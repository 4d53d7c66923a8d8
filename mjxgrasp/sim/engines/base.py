"""What an engine's steps of a Schedule on a PoseScene return: a Trace.

Every engine runs the same worlds: reset to Schedule.qpos, the approach (U updates of `inner`
steps), then each of D directions from the state at the end of the approach (the same state a
restart from the pregrasp reaches: the approach is deterministic) with its wrench on the object,
checked every `check_every` steps. The verdict rule (metrics/fc.py) is not the engine's: an
engine may stop a direction at its first failed check (MuJoCo C) or record every check (MJX).
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class Trace:
    """What W worlds of D directions did (numpy).

    start (W, 7): the object's pose at the reset. checks (W, D, C, 7): its pose at each check
    (after a stop: the pose it stopped at). diverged (W, D): a state MuJoCo reset or that
    failed metrics/thresholds.state_ok. approach_qpos (W, nq), approach_qvel (W, nv): the state
    at the end of the approach (the squeeze). steps: physics steps taken in all. ran (W, D):
    the directions simulated (None: all; MuJoCo C may stop a grasp at its first failed one).
    """

    start: np.ndarray
    checks: np.ndarray
    diverged: np.ndarray
    approach_qpos: np.ndarray
    approach_qvel: np.ndarray
    steps: int
    ran: np.ndarray | None = None


def cut_first(checks: np.ndarray, bad: np.ndarray, ok: np.ndarray):
    """Each direction of full records ended at its first check that is untrusted or fails:
    checks (W, D, C, 7) poses, bad (W, D, C) untrusted, ok (W, D, C) within the limits.
    Later checks repeat the stopping one's pose (as MuJoCo C stops). Returns (checks,
    diverged (W, D): the stopping check was untrusted)."""
    stop = bad | ~ok
    C = stop.shape[-1]
    any_stop = stop.any(axis=-1)
    first = np.where(any_stop, np.argmax(stop, axis=-1), C - 1)  # (W, D)
    c = np.arange(C)
    src = np.minimum(c, first[..., None])  # (W, D, C): the check each one repeats
    out = np.take_along_axis(checks, src[..., None], axis=2)
    diverged = any_stop & np.take_along_axis(bad, first[..., None], axis=2)[..., 0]
    return out, diverged


def cut_at_stop(ref: np.ndarray, checks: np.ndarray, bad: np.ndarray, holds):
    """CEngine's early stop applied to full records: each direction ends at its first check
    that is untrusted (bad) or fails holds(ref (7,), pose (7,)); later checks repeat its pose.
    Returns (checks, diverged (W, D): the stopping check was untrusted). holds None: no stop,
    diverged where any check is untrusted."""
    if holds is None:
        return checks, bad.any(axis=-1)
    checks = checks.copy()
    diverged = np.zeros(bad.shape[:2], bool)
    W, D, C = bad.shape
    for w in range(W):
        for k in range(D):
            for c in range(C):
                if bad[w, k, c] or not holds(ref[w], checks[w, k, c]):
                    checks[w, k, c + 1:] = checks[w, k, c]
                    diverged[w, k] = bad[w, k, c]
                    break
    return checks, diverged
