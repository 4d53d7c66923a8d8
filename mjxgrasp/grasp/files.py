"""Grasp files that other generators write, read into a GraspSet (mjxgrasp.grasp.poses).

    read_grasps(path, object_root=None, fmt=None) -> GraspSet   a file or a folder of files
    order_joints(grasps, hand_joint_names) -> GraspSet          joint columns in the hand's order

Layouts (fmt), detected from what np.load returns when fmt is None:

    "dexgraspbench"  an .npy holding one dict (one grasp): obj_path str, obj_scale float,
                     obj_pose (7,), grasp_qpos (7 + J,), optional pregrasp_qpos and squeeze_qpos
                     (7 + J,) (both or neither); approach_qpos and other keys are ignored.
    "npz"            the same keys with a leading B (an .npz, or an .npy holding a dict whose
                     grasp_qpos has ndim 2); obj_path, obj_scale and obj_pose may be one value
                     for all rows.
    "dexgraspnet"    an .npy per object holding a list of dicts {scale, qpos, optional qpos_st},
                     qpos a dict joint name -> value; the file's stem is the object's code.

Poses are [x, y, z, qw, qx, qy, qz] (m, scalar-first quaternion) followed by the joint angles
(rad; m for slides). Grasps stored without a pregrasp and a squeeze get both equal to the grasp
and derived=True: the evaluator, which knows the hand, derives them (poses.derive_poses).

The layouts store dicts in pickles; they are read by a restricted unpickler (grasp/unpickle.py)
that builds only dicts, lists, strings, numbers and numpy arrays, so loading a file runs no code.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from mjxgrasp.errors import InputError
from mjxgrasp.grasp import unpickle
from mjxgrasp.grasp.poses import ROOT, GraspSet, concat

FORMATS = ("dexgraspbench", "npz", "dexgraspnet")
SUFFIXES = (".npy", ".npz")
# DexGraspNet's root: translation (m) and xyz Euler angles (rad, transforms3d's sxyz)
DGN_ROOT = ("WRJTx", "WRJTy", "WRJTz", "WRJRx", "WRJRy", "WRJRz")
PRE_SQUEEZE = ("pregrasp_qpos", "squeeze_qpos")
_SEPARATORS = "_-./:"
_SHOWN = 8  # names listed in an error message


def read_grasps(path, *, object_root=None, fmt: str | None = None) -> GraspSet:
    """Every grasp of `path` (a grasp file, or a folder searched recursively for *.npy and
    *.npz, read in sorted path order) as one GraspSet of B rows.

    object_root: the folder a relative obj_path is resolved against (default: the current
    working directory); obj_path is stored absolute and normalised, its existence unchecked.
    fmt: one of FORMATS, or None to detect each file's layout (see the module docstring).
    InputError naming the file and the key for any malformed file, before anything is returned.
    """
    if fmt is not None and fmt not in FORMATS:
        raise InputError(f"fmt: one of {FORMATS} or None expected, got {fmt!r}")
    path = os.path.abspath(os.fspath(path))
    root = os.path.abspath(os.getcwd() if object_root is None else os.fspath(object_root))
    sets = [_read_file(f, root, fmt) for f in _grasp_files(path)]
    first = sets[0]
    for s in sets[1:]:
        if (s.n_joints, s.joint_names) != (first.n_joints, first.joint_names):
            raise InputError(
                f"{s.source[0]}: joint columns {s.n_joints} {_names(s.joint_names)} unlike "
                f"{first.n_joints} {_names(first.joint_names)} of {first.source[0]}: read the "
                f"files of each hand and joint layout apart")
    return concat(sets)


def _read_file(file: str, object_root: str, fmt: str | None = None) -> GraspSet:
    """The grasps of one file (absolute path) in layout `fmt` (None: detected); relative
    obj_paths resolved against the absolute folder `object_root`."""
    data = _load(file)
    kind = fmt or _detect(file, data)
    if kind == "dexgraspnet":
        return _dexgraspnet(file, _rows(file, data), object_root)
    return _from_arrays(file, _mapping(file, data), object_root, batched=kind == "npz")


def _grasp_files(path: str) -> list[str]:
    """[path] for a file; a folder's *.npy and *.npz files (recursive, sorted str paths)."""
    if os.path.isfile(path):
        return [path]
    if not os.path.isdir(path):
        raise InputError(f"{path}: no such file or folder")
    found = sorted(os.path.join(d, f) for d, _, files in os.walk(path)
                   for f in files if f.endswith(SUFFIXES))
    if not found:
        raise InputError(f"{path}: no grasp files (*.npy, *.npz) in this folder")
    return found


def _load(file: str):
    """What np.load returns (an .npz read into a dict), pickles restricted (unpickle.load)."""
    return unpickle.load(file)


def _detect(file: str, data) -> str:
    """The layout of a loaded file: a dict -> "dexgraspbench" (grasp_qpos 1-D) or "npz"
    (grasp_qpos 2-D); a list of dicts -> "dexgraspnet"."""
    if isinstance(data, np.ndarray) and data.dtype == object and data.ndim == 0:
        data = data.item()
    if isinstance(data, dict):
        return "npz" if np.ndim(data.get("grasp_qpos")) == 2 else "dexgraspbench"
    rows = data if isinstance(data, list | tuple) else (
        data if isinstance(data, np.ndarray) and data.dtype == object and data.ndim == 1 else [])
    if len(rows) and all(isinstance(r, dict) for r in rows):
        return "dexgraspnet"
    what = (f"an array {data.dtype} {data.shape}" if isinstance(data, np.ndarray)
            else type(data).__name__)
    raise InputError(f"{file}: not a grasp file: it holds {what}, not a dict of grasp arrays "
                     f"(DexGraspBench, npz) nor a list of dicts with 'qpos' (DexGraspNet)")


def _mapping(file: str, data) -> dict:
    if isinstance(data, np.ndarray) and data.dtype == object and data.ndim == 0:
        data = data.item()
    if not isinstance(data, dict):
        raise InputError(f"{file}: a dict of grasp arrays (obj_path, obj_scale, obj_pose, "
                         f"grasp_qpos) expected, got {type(data).__name__}")
    return data


def _rows(file: str, data) -> list:
    if isinstance(data, np.ndarray) and data.dtype == object and data.ndim == 1:
        return list(data)
    if isinstance(data, list | tuple):
        return list(data)
    raise InputError(f"{file}: a list of dicts (DexGraspNet) expected, got "
                     f"{type(data).__name__} {np.shape(data)}")


def _floats(file: str, key: str, value) -> np.ndarray:
    """`value` as a float64 array, InputError naming file and key unless numbers, all finite."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{file}: {key}: numbers expected, got {type(value).__name__}"
                         ) from None
    if not np.all(np.isfinite(a)):
        rows = ""
        if a.ndim == 2:
            rows = f" in rows {np.flatnonzero(~np.isfinite(a).all(axis=1))[:_SHOWN].tolist()}"
        raise InputError(f"{file}: {key}: non-finite values (NaN or inf){rows}")
    return a


def _from_arrays(file: str, d: dict, root: str, batched: bool) -> GraspSet:
    """The GraspSet of a DexGraspBench dict (batched=False: one grasp, qpos (7 + J,)) or of a
    dict of batched arrays (qpos (B, 7 + J))."""
    for key in ("obj_path", "obj_scale", "obj_pose", "grasp_qpos"):
        if d.get(key) is None:
            raise InputError(f"{file}: {key}: missing (keys: {sorted(map(str, d))})")
    grasp = _floats(file, "grasp_qpos", d["grasp_qpos"])
    want = "(B, 7 + J)" if batched else "(7 + J,)"
    if grasp.ndim != 1 + batched or grasp.shape[-1] < ROOT + 1 or len(grasp) == 0:
        raise InputError(f"{file}: grasp_qpos: shape {want} with J >= 1 (the root pose "
                         f"x y z qw qx qy qz, then the joints) expected, got {grasp.shape}")
    grasp = grasp.reshape(-1, grasp.shape[-1])
    b = len(grasp)
    present = [k for k in PRE_SQUEEZE if d.get(k) is not None]
    if len(present) == 1:
        missing = next(k for k in PRE_SQUEEZE if k not in present)
        raise InputError(f"{file}: {missing}: missing while {present[0]} is given (store "
                         f"both, or neither to have them derived)")
    poses = []
    for key in present:
        a = _floats(file, key, d[key])
        if a.shape != (grasp.shape if batched else grasp.shape[1:]):
            raise InputError(f"{file}: {key}: shape {a.shape} unlike grasp_qpos's "
                             f"{grasp.shape if batched else grasp.shape[1:]}")
        poses.append(a.reshape(grasp.shape))
    pre, squeeze = poses or (grasp.copy(), grasp.copy())
    pose = _rows_of(file, "obj_pose", _floats(file, "obj_pose", d["obj_pose"]), b, (ROOT,))
    scale = _rows_of(file, "obj_scale", _floats(file, "obj_scale", d["obj_scale"]), b, ())
    return _grasp_set(file, obj_path=_obj_paths(file, d["obj_path"], b, root), obj_scale=scale,
                      obj_pose=pose, pregrasp=pre, grasp=grasp, squeeze=squeeze,
                      derived=np.full(b, not present))


def _rows_of(file: str, key: str, a: np.ndarray, b: int, tail: tuple) -> np.ndarray:
    """a (B, *tail), or a (*tail) repeated for the B rows; else InputError naming the key."""
    if a.shape == tail:
        return np.broadcast_to(a, (b, *tail)).copy()
    if a.shape != (b, *tail):
        raise InputError(f"{file}: {key}: shape {tail} or {(b, *tail)} (B = {b} rows of "
                         f"grasp_qpos) expected, got {a.shape}")
    return a


def _obj_paths(file: str, value, b: int, root: str) -> np.ndarray:
    """(B,) str: obj_path (one path or B paths), each resolved against `root`, normalised."""
    a = np.asarray(value, dtype=object)
    if a.ndim == 0:
        a = np.full(b, a.item(), dtype=object)
    if a.shape != (b,):
        raise InputError(f"{file}: obj_path: one path or shape ({b},) (B rows of grasp_qpos) "
                         f"expected, got {a.shape}")
    out = []
    for p in a:
        p = p.decode() if isinstance(p, bytes) else p
        if not isinstance(p, str) or not p:
            raise InputError(f"{file}: obj_path: a non-empty path string expected, got {p!r}")
        out.append(os.path.normpath(os.path.join(root, p)))
    return np.asarray(out, dtype=str)


def _grasp_set(file: str, *, obj_scale, obj_pose, pregrasp, grasp, squeeze, keys=None,
               **rest) -> GraspSet:
    """A GraspSet of one file's rows (source = file, index = 0..B-1), after the checks that
    poses.check_grasp_set makes but with this file's key names in the message."""
    keys = keys or {"obj_scale": "obj_scale", "obj_pose": "obj_pose",
                    "pregrasp": "pregrasp_qpos", "grasp": "grasp_qpos",
                    "squeeze": "squeeze_qpos"}
    if np.any(obj_scale <= 0):
        rows = np.flatnonzero(obj_scale <= 0)[:_SHOWN].tolist()
        raise InputError(f"{file}: {keys['obj_scale']}: must be > 0 (rows {rows})")
    for name, a in (("obj_pose", obj_pose), ("pregrasp", pregrasp), ("grasp", grasp),
                    ("squeeze", squeeze)):
        zero = np.linalg.norm(a[:, 3:ROOT], axis=1) < 1e-9
        if np.any(zero):
            raise InputError(f"{file}: {keys[name]}: a zero quaternion (columns 3:7, qw qx qy "
                             f"qz) in rows {np.flatnonzero(zero)[:_SHOWN].tolist()}")
    b = len(grasp)
    return GraspSet(obj_scale=obj_scale, obj_pose=obj_pose, pregrasp=pregrasp, grasp=grasp,
                    squeeze=squeeze, source=np.full(b, file), index=np.arange(b), **rest)


def _dgn_qpos(file: str, i: int, row, key: str, keys: list | None) -> dict:
    """row[key] of DexGraspNet row i: a dict name -> float holding DGN_ROOT and, given `keys`,
    exactly those names; InputError naming the file, the row and the key otherwise."""
    q = row.get(key) if isinstance(row, dict) else None
    if not isinstance(q, dict):
        raise InputError(f"{file}: row {i}: {key}: a dict joint name -> value expected, got "
                         f"{type(q).__name__}")
    if keys is not None and set(q) != set(keys):
        missing = [k for k in keys if k not in q][:_SHOWN]
        extra = [k for k in q if k not in keys][:_SHOWN]
        raise InputError(f"{file}: row {i}: {key}: joints unlike row 0's qpos: missing "
                         f"{missing}, extra {extra}")
    absent = [k for k in DGN_ROOT if k not in q]
    if absent:
        raise InputError(f"{file}: row {i}: {key}: no root pose values {absent}")
    try:
        return {str(k): float(v) for k, v in q.items()}
    except (TypeError, ValueError):
        raise InputError(f"{file}: row {i}: {key}: numbers expected") from None


def _dexgraspnet(file: str, rows: list, root: str) -> GraspSet:
    """The GraspSet of a DexGraspNet list of B dicts {scale, qpos, optional qpos_st}.

    obj_path = <root>/<file stem>, obj_pose identity, obj_scale = scale. pregrasp = qpos_st
    where a row has one, else the grasp; squeeze = grasp. derived is True in every row, the
    squeeze never being stored (the evaluator derives the pregrasp too where the row has none).
    """
    if not rows:
        raise InputError(f"{file}: no grasps (an empty list)")
    keys = list(_dgn_qpos(file, 0, rows[0], "qpos", None))
    names = tuple(k for k in keys if k not in DGN_ROOT)
    if not names:
        raise InputError(f"{file}: row 0: qpos: no hand joints besides the root {DGN_ROOT}")
    order = [*DGN_ROOT, *names]
    grasp, pre, scale = [], [], []
    for i, row in enumerate(rows):
        q = _dgn_qpos(file, i, row, "qpos", keys)
        st = (_dgn_qpos(file, i, row, "qpos_st", keys) if row.get("qpos_st") is not None
              else q)
        grasp.append([q[k] for k in order])
        pre.append([st[k] for k in order])
        try:
            scale.append(float(row["scale"]))
        except (KeyError, TypeError, ValueError):
            raise InputError(f"{file}: row {i}: scale: a number expected, got "
                             f"{row.get('scale')!r}") from None
    grasp = _floats(file, "qpos", grasp)
    pre = _floats(file, "qpos_st", pre)
    scale = _floats(file, "scale", scale)
    b = len(rows)
    grasp, pre = _dgn_pose(grasp), _dgn_pose(pre)
    stem = os.path.splitext(os.path.basename(file))[0]
    pose = np.tile(np.array([0.0, 0, 0, 1, 0, 0, 0]), (b, 1))
    return _grasp_set(file, obj_path=np.full(b, os.path.normpath(os.path.join(root, stem))),
                      obj_scale=scale, obj_pose=pose, pregrasp=pre, grasp=grasp,
                      squeeze=grasp.copy(), derived=np.ones(b, bool), joint_names=names,
                      keys={"obj_scale": "scale", "obj_pose": "obj_pose",
                            "pregrasp": "qpos_st", "grasp": "qpos", "squeeze": "qpos"})


def _dgn_pose(q: np.ndarray) -> np.ndarray:
    """(B, 7 + J) of DexGraspNet rows (B, 6 + J) [tx ty tz rx ry rz, joints]: the xyz Euler
    angles (rad, extrinsic x then y then z: R = Rz Ry Rx) as a quaternion [qw qx qy qz]."""
    quat = Rotation.from_euler("xyz", q[:, 3:6]).as_quat(scalar_first=True)
    return np.concatenate([q[:, :3], quat, q[:, 6:]], axis=1)


def order_joints(grasps: GraspSet, hand_joint_names: Sequence[str]) -> GraspSet:
    """`grasps` with their J joint columns in the order of `hand_joint_names` (J,) and
    joint_names=None (the hand's order), the root pose columns kept.

    Unnamed columns (joint_names None) are taken as already in the hand's order: their count
    must match. Named ones are matched to the hand joints by exact name first; each hand joint
    left then takes the unclaimed grasp joint whose name equals its own once both are stripped
    of a prefix: what runs up to the last ':' ("robot0:FFJ3" -> "FFJ3"), then a prefix that
    all the names of one side share up to a separator ("rh_FFJ3" -> "FFJ3"). Case-sensitive;
    several grasp joints matching one hand joint is an error. InputError listing the unmatched
    names of both sides otherwise.
    """
    hand = [str(n) for n in hand_joint_names]
    where = f" ({grasps.source[0]})" if len(grasps) else ""
    if len(set(hand)) != len(hand):
        raise InputError(f"hand_joint_names: names repeated in {_few(hand)}")
    if grasps.joint_names is None:
        if grasps.n_joints != len(hand):
            raise InputError(f"joint columns: the grasps have {grasps.n_joints} joints, the "
                             f"hand {len(hand)}{where}")
        return grasps
    cols = np.asarray(_match(list(grasps.joint_names), hand, where), dtype=int)
    reordered = {n: np.concatenate([a[:, :ROOT], a[:, ROOT + cols]], axis=1)
                 for n in ("pregrasp", "grasp", "squeeze") for a in [getattr(grasps, n)]}
    return dataclasses.replace(grasps, **reordered, joint_names=None)


def _match(names: list[str], hand: list[str], where: str) -> list[int]:
    """For each hand joint, the index of its grasp column (order_joints's rules)."""
    bare_names, bare_hand = _bare(names), _bare(hand)
    cols = [names.index(h) if h in names else None for h in hand]  # exact names first
    used = set(cols) - {None}
    for j, (h, bh) in enumerate(zip(hand, bare_hand)):
        if cols[j] is not None:
            continue
        hits = [i for i, b in enumerate(bare_names) if b == bh and i not in used]
        if len(hits) > 1:
            raise InputError(f"joint names: hand joint {h!r} matches several grasp joints "
                             f"{[names[i] for i in hits]}{where}")
        if hits:
            cols[j] = hits[0]
            used.add(hits[0])
    lost_hand = [h for h, c in zip(hand, cols) if c is None]
    lost_grasp = [n for i, n in enumerate(names) if i not in used]
    if lost_hand or lost_grasp:
        raise InputError(f"joint names: hand joints without a grasp column "
                         f"{_few(lost_hand)}; grasp joints the hand lacks {_few(lost_grasp)}"
                         f"{where}")
    return cols


def _bare(names: list[str]) -> list[str]:
    """Names without what runs up to the last ':' nor the prefix all of them share up to and
    including a separator (_SEPARATORS); a name left empty is kept whole."""
    bare = [n.rsplit(":", 1)[-1] for n in names]
    common = os.path.commonprefix(bare) if len(bare) > 1 else ""
    cut = max(common.rfind(c) for c in _SEPARATORS) + 1 if common else 0
    return [b[cut:] or b for b in bare]


def _few(names: list[str]) -> str:
    more = f" and {len(names) - _SHOWN} more" if len(names) > _SHOWN else ""
    return f"{names[:_SHOWN]}{more}"


def _names(names) -> str:
    return "(the hand's order)" if names is None else _few(list(names))
