"""A hand table (hands/table.py) read from a hand's own MJCF: `hand_from_mjcf`.

The user names what an MJCF cannot say: which sites are the fingertips, which body is the palm,
which three slides carry the hand and which finger opposes the others. The rest is read from
the file: each finger's joints (the chain from its tip site's body up to the palm, root first),
its root body (the palm's child on that chain), the joint limits (every finger joint must have
a range) and the actuators (a position actuator on every finger joint and wrist slide). Every
name that is missing or does not fit is a SceneError naming it and listing what the file has.

This compiles the hand with MuJoCo C only (milliseconds): no MJX, no scene.
"""

from __future__ import annotations

import hashlib
import pathlib
from collections.abc import Mapping, Sequence

import mujoco
import numpy as np

from mjxgrasp.errors import SceneError
from mjxgrasp.hands.table import HandTable, OppositionTable

_HINGE, _SLIDE = int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)
_J, _B, _S = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_SITE


def file_sha256(path: str | pathlib.Path) -> str:
    """Hex SHA-256 of a file's bytes (a hand table records its MJCF's)."""
    return hashlib.sha256(pathlib.Path(path).read_bytes()).hexdigest()


def compile_hand(path: str | pathlib.Path) -> mujoco.MjModel:
    """MuJoCo C's compile of an MJCF; SceneError with MuJoCo's message if it fails."""
    p = pathlib.Path(path)
    if not p.is_file():
        raise SceneError(f"path: no MJCF file at {str(p)!r}")
    try:
        return mujoco.MjModel.from_xml_path(str(p))
    except ValueError as e:
        raise SceneError(f"path: MuJoCo cannot compile {str(p)!r}: {e}") from e


def _names(m: mujoco.MjModel, kind, n: int) -> list[str]:
    return [mujoco.mj_id2name(m, kind, i) or f"<unnamed {i}>" for i in range(n)]


def _id(m, kind, name: str, what: str, path) -> int:
    i = mujoco.mj_name2id(m, kind, name)
    if i < 0:
        n = {_J: m.njnt, _B: m.nbody, _S: m.nsite}[kind]
        has = [s for s in _names(m, kind, n) if s != "world"]
        raise SceneError(f"{what}: {pathlib.Path(path).name} has no {kind.name[6:].lower()} "
                         f"named {name!r}; its {kind.name[6:].lower()}s: {has}")
    return i


def position_actuators(m: mujoco.MjModel) -> dict[int, int]:
    """joint id -> id of the position actuator driving it (a joint transmission, no dynamics,
    force kp * (ctrl - qpos): gain fixed kp > 0, bias affine (0, -kp, ...))."""
    out = {}
    for a in range(m.nu):
        kp = m.actuator_gainprm[a, 0]
        if (m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
                and m.actuator_dyntype[a] == mujoco.mjtDyn.mjDYN_NONE
                and m.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED
                and m.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_AFFINE
                and kp > 0 and np.isclose(m.actuator_biasprm[a, 1], -kp)):
            out.setdefault(int(m.actuator_trnid[a, 0]), a)
    return out


def _finger_names(tips) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(fingers, tip sites) of `tips`: a mapping finger -> site, or sites named `<finger>_tip`
    (or any other name, which is then the finger's)."""
    if isinstance(tips, Mapping):
        fingers, sites = tuple(map(str, tips)), tuple(map(str, tips.values()))
    elif isinstance(tips, Sequence) and not isinstance(tips, str):
        sites = tuple(map(str, tips))
        fingers = tuple(s.removesuffix("_tip") or s for s in sites)
    else:
        raise SceneError("tips must be the fingertip site names (a list) or a mapping finger "
                         f"name -> site name, got {tips!r}")
    if len(sites) < 2:
        raise SceneError(f"tips: a hand needs at least two fingers, got {list(sites)}")
    if len(set(fingers)) != len(fingers):
        raise SceneError(f"tips: finger names must be distinct, got {list(fingers)}")
    return fingers, sites


def _chain(m, site: int, palm: int, finger: str, path) -> tuple[list[int], int]:
    """(joint ids root first, root body) of the chain from `site`'s body up to the palm."""
    bodies, b = [], int(m.site_bodyid[site])
    while b != palm:
        if b == 0:
            up = [m.body(x).name for x in bodies] + ["world"]
            raise SceneError(
                f"finger {finger!r}: the chain from tip site {m.site(site).name!r} does not reach "
                f"the palm body {m.body(palm).name!r} (it goes {' -> '.join(up)}); the palm must "
                "be an ancestor of every tip site's body")
        bodies.append(b)
        b = int(m.body_parentid[b])
    if not bodies:
        raise SceneError(f"finger {finger!r}: tip site {m.site(site).name!r} sits on the palm "
                         "itself; a finger needs joints between the palm and its tip")
    joints = [j for x in reversed(bodies)
              for j in range(m.body_jntadr[x], m.body_jntadr[x] + m.body_jntnum[x])]
    bad = [m.joint(j).name for j in joints if m.jnt_type[j] not in (_HINGE, _SLIDE)]
    if bad:
        raise SceneError(f"finger {finger!r}: joints {bad} are neither hinge nor slide joints "
                         "(the finger kinematics take only those)")
    if not joints:
        raise SceneError(f"finger {finger!r}: no joint between the palm and tip site "
                         f"{m.site(site).name!r}")
    return joints, bodies[-1]


def _wrist(m, palm: int, wrist, path) -> tuple[str, str, str]:
    """The three slide joints (world x, y, z) above the palm: `wrist`'s names, or found."""
    above, b = [], int(m.body_parentid[palm])
    while b > 0:
        above += [j for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b])]
        b = int(m.body_parentid[b])
    if wrist is None:
        slides = [j for j in above if m.jnt_type[j] == _SLIDE]
        d = mujoco.MjData(m)
        mujoco.mj_kinematics(m, d)
        by_axis = {}
        for j in slides:
            ax = d.xaxis[j]
            k = int(np.argmax(np.abs(ax)))
            if abs(ax[k]) > 1 - 1e-6:
                by_axis.setdefault(k, m.joint(j).name)
        if len(by_axis) != 3:
            raise SceneError(f"wrist: the palm {m.body(palm).name!r} does not hang from three "
                             f"slides along world x, y and z (slides above it: "
                             f"{[m.joint(j).name for j in slides]}); name them, wrist=(x, y, z)")
        return tuple(by_axis[k] for k in range(3))
    wrist = tuple(map(str, wrist))
    if len(wrist) != 3:
        raise SceneError(f"wrist must name three slide joints (x, y, z), got {list(wrist)}")
    ids = [_id(m, _J, n, "wrist", path) for n in wrist]
    for n, j in zip(wrist, ids):
        if m.jnt_type[j] != _SLIDE or j not in above:
            raise SceneError(f"wrist: joint {n!r} must be a slide on a body above the palm "
                             f"{m.body(palm).name!r}; joints above it: "
                             f"{[m.joint(x).name for x in above]}")
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    for k, (n, j) in enumerate(zip(wrist, ids)):
        if not np.allclose(d.xaxis[j], np.eye(3)[k], atol=1e-6):
            raise SceneError(f"wrist: slide {n!r} must move along world {'xyz'[k]}, its axis is "
                             f"{np.round(d.xaxis[j], 4).tolist()}")
    return wrist


def hand_from_mjcf(path: str | pathlib.Path, tips, palm: str, opposing: str,
                   wrist: Sequence[str] | None = None, name: str | None = None,
                   pivots: Sequence[str] | None = None,
                   opposition: OppositionTable | None = None) -> HandTable:
    """The HandTable of the hand in the MJCF at `path` (names as in the file).

    Args:
      tips: the fingertip sites (each at the centre of its pad's curvature), a list of site
        names (finger k is named after its site, less a `_tip` suffix) or a mapping finger name
        -> site name; their order is the fingers' order everywhere.
      palm: the palm body; every tip site's body must hang from it.
      opposing: the finger (or its tip site) alone on the object's +x face, the thumb.
      wrist: the x, y, z slide joints carrying the palm (None: the three above the palm along
        world x, y, z).
      name: the hand's name (default: the MJCF's model name, else the file's stem).
      pivots: each finger's pitch joint (default: the first of its last three joints).
      opposition: the opposition grasp's table (hands.opposition.build_table; None: none yet).
    Raises SceneError naming what is missing or inconsistent and what the file has.
    """
    m = compile_hand(path)
    fingers, sites = _finger_names(tips)
    site_ids = [_id(m, _S, s, "tips", path) for s in sites]
    palm_id = _id(m, _B, str(palm), "palm", path)
    chains, joints = _finger_chains(m, fingers, site_ids, palm_id, path)
    wrist = _wrist(m, palm_id, wrist, path)
    _check_actuators(m, fingers, chains, wrist)
    opposing = _opposing_finger(opposing, fingers, sites)
    if pivots is None:
        pivots = tuple(js[max(len(js) - 3, 0)] for js in joints)
    return HandTable(
        name=name or _model_name(m) or pathlib.Path(path).stem,
        fingers=fingers, joints=tuple(joints), tips=sites,
        roots=tuple(m.body(r).name for _, r in chains), palm=str(palm), wrist=wrist,
        opposing=opposing, pivots=tuple(pivots), open_pose=None, thumb_depths=(),
        opposition=opposition, mjcf=str(pathlib.Path(path).resolve()))


def _finger_chains(m, fingers, site_ids, palm: int, path
                   ) -> tuple[list[tuple[list[int], int]], list[tuple[str, ...]]]:
    """(each finger's (joint ids root first, root body), each finger's joint names): one chain
    of its own per finger from the palm, every joint named and limited."""
    chains = [_chain(m, s, palm, f, path) for f, s in zip(fingers, site_ids)]
    roots = [r for _, r in chains]
    for k, r in enumerate(roots):
        if roots.index(r) != k:
            raise SceneError(f"tips: fingers {fingers[roots.index(r)]!r} and {fingers[k]!r} "
                             f"hang from one root body {m.body(r).name!r}; each finger needs "
                             "its own chain from the palm")
    joints = [tuple(m.joint(j).name for j in js) for js, _ in chains]
    unnamed = [f for f, js in zip(fingers, joints) if any(not j for j in js)]
    if unnamed:
        raise SceneError(f"fingers {unnamed}: every finger joint needs a name")
    free = [m.joint(j).name for js, _ in chains for j in js if not m.jnt_limited[j]]
    if free:
        raise SceneError(f"joints {free} have no range; every finger joint needs its limits "
                         "(range=\"LOW HIGH\")")
    return chains, joints


def _check_actuators(m, fingers, chains, wrist) -> None:
    """SceneError unless every wrist slide and finger joint has a position actuator."""
    acts = position_actuators(m)
    driven = [mujoco.mj_name2id(m, _J, n) for n in wrist] + [j for js, _ in chains for j in js]
    missing = [m.joint(j).name for j in driven if j not in acts]
    if not missing:
        return
    by_finger = [f for f, (js, _) in zip(fingers, chains) if any(j not in acts for j in js)]
    have = [f"{m.actuator(a).name or a} -> {m.joint(j).name}" for j, a in acts.items()]
    raise SceneError(
        f"actuators: joints {missing} have no position actuator"
        + (f" (fingers {by_finger})" if by_finger else "")
        + "; mjxgrasp drives every finger joint and the three wrist slides with <position> "
        f"actuators; the file's position actuators: {have or 'none'}")


def _opposing_finger(opposing: str, fingers, sites) -> str:
    """The opposing finger's name, given as a finger or its tip site."""
    if opposing in sites:
        opposing = fingers[sites.index(opposing)]
    if opposing not in fingers:
        raise SceneError(f"opposing must be one of the fingers {list(fingers)} (or their tip "
                         f"sites), got {opposing!r}")
    return opposing


def _model_name(m: mujoco.MjModel) -> str:
    """The MJCF's <mujoco model=...> name ("" if none)."""
    return m.names[:m.names.index(b"\0")].decode() if m.names else ""
