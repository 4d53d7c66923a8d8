"""The grasps the sweep and the search judged, written as DexGraspBench grasp files: the hand as
a floating hand (what evaluate_poses and python -m mjxgrasp.evaluate judge), the object as a
folder of one convex piece.

    export_grasps(out, scene, sizes, cfg, seeds=..., success=..., params=...)  -> [paths]
    export_study(results, out, scene, cfg)       every row of a sweep's results.csv
    floating_poses(scene, sizes, cfg, params)    the planned grasps as floating-hand qpos

Layout: out/<object>/<scale>/<k>.npy, k = 0, 1, ... in the order of the rows given, each a
pickled dict in read_grasps' "dexgraspbench" layout: obj_path (str), obj_scale (float),
obj_pose (7,), pregrasp_qpos, grasp_qpos, squeeze_qpos (7 + J,), and mjxgrasp's own keys,
which readers ignore: object_size (3,) m, seed, sweep_success (the sweep's verdict, where
known), plan_usable (the IK reached the targets: a False row is the sweep's "ik" failure),
hand (its name), drop_joints (its wrist slides). <object> names the shape and its
extents in mm (box_60.0x158.0x210.0mm) or the mesh; <scale> is scale<obj_scale>.
The objects: out/objects/<object>/urdf/meshes/convex_piece_000.obj (the body frame, m, at scale
1) and info/simplified.json (mass kg, density kg/m^3, scale 1: the sweep's mass for that size).
obj_path is absolute, or relative to `object_root` when one is given (what the reader's
object_root / --object-root then names).

The floating hand is the hand's own MJCF (hands.resolve.hand_mjcf) without its wrist slides
(evaluate's --drop-joints wrist_x wrist_y wrist_z for the shipped hands). Its root pose is the
pose of that MJCF's root frame that puts the palm where the sweep's wrist slides and mount (the
strategy's tilt: planner.strategy_scene) put it; the joints follow in the MJCF's order. The
three poses are the plan's (grasp/plan.py plan_and_solve's path): pregrasp its pre-grasp IK
pose, grasp its contact IK pose, squeeze its squeeze pose, the root the same in all three (the
sweep's wrist does not move between them). A round primitive becomes a polytope: 32 segments
around (a cylinder's or capsule's radius, a sphere's 16 rings), vertices on the surface.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import mujoco
import numpy as np

from mjxgrasp.config import GraspConfig
from mjxgrasp.errors import InputError, SceneError
from mjxgrasp.hands.resolve import hand_mjcf

SEGMENTS = 32  # vertices around a round primitive's circles
OBJECTS = "objects"  # the folder of out that holds the objects


# ----------------------------------------------------------------------------- the hand
def _hand_model(scene) -> mujoco.MjModel:
    path = hand_mjcf(scene.hand)
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except Exception as e:  # noqa: BLE001
        raise SceneError(f"hand: MuJoCo cannot read {str(path)!r}: {e}") from e


def floating_joints(scene) -> tuple[str, ...]:
    """The floating hand's J joints: the hand MJCF's hinge and slide joints in its order, less
    the wrist slides (scene.hand.wrist)."""
    m = _hand_model(scene)
    keep = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    return tuple(m.joint(j).name for j in range(m.njnt)
                 if m.jnt_type[j] in keep and m.joint(j).name not in scene.hand.wrist)


def _palm_in_root(scene) -> tuple[np.ndarray, np.ndarray]:
    """(pos (3,), quat (4,)) of the palm in the hand MJCF's root frame, wrist slides at 0."""
    m = _hand_model(scene)
    d = mujoco.MjData(m)
    for n in scene.hand.wrist:
        d.qpos[m.jnt_qposadr[m.joint(n).id]] = 0.0
    mujoco.mj_kinematics(m, d)
    b = m.body(scene.hand.palm).id
    return d.xpos[b].copy(), d.xquat[b].copy()


def root_poses(scene, qpos: np.ndarray) -> np.ndarray:
    """(B, 7) root poses [x, y, z, qw, qx, qy, qz] (m) of the floating hand for sweep-scene
    states qpos (B, nq) of `scene` (mounted for its strategy: the palm's tilt is read from its
    model): the palm where the scene's wrist and mount put it."""
    m = scene.mj_model
    d = mujoco.MjData(m)
    b = m.body(scene.hand.palm).id
    p_r, q_r = _palm_in_root(scene)
    q_r_inv = np.zeros(4)
    mujoco.mju_negQuat(q_r_inv, q_r)
    out = np.zeros((len(qpos), 7))
    for i, q in enumerate(np.asarray(qpos, np.float64)):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        quat, off = np.zeros(4), np.zeros(3)
        mujoco.mju_mulQuat(quat, d.xquat[b], q_r_inv)
        mujoco.mju_rotVecQuat(off, p_r, quat)
        out[i] = np.r_[d.xpos[b] - off, quat / np.linalg.norm(quat)]
    return out


def floating_poses(scene, sizes, cfg: GraspConfig, params=None) -> dict[str, np.ndarray]:
    """The planned grasps of object sizes (B, 3) m (params (B, P) or None, as evaluate_grasp's)
    as floating-hand poses: {pregrasp, grasp, squeeze (B, 7 + J), obj_pose (B, 7), usable (B,)
    bool: the IK put every tip within a pad radius of its target (the sweep's plan_usable)}, J =
    floating_joints(scene). Plans through the compiled plan stage (batch.plans.WorldPlans, the
    one the sweep ran: no new compile in its process)."""
    import jax.numpy as jnp  # noqa: PLC0415

    from mjxgrasp.batch.plans import WorldPlans  # noqa: PLC0415
    from mjxgrasp.batch.sharding import local_mesh  # noqa: PLC0415
    from mjxgrasp.grasp.planner import strategy_scene  # noqa: PLC0415

    sizes = np.asarray(sizes, np.float64).reshape(-1, 3)
    mounted = strategy_scene(scene, cfg.grasp_strategy)
    dtype = np.dtype(jnp.zeros(()).dtype)
    p = None if params is None else np.asarray(params)
    plan, path, ik = WorldPlans(mounted, sizes.astype(dtype), cfg, local_mesh(), p).of(
        np.arange(len(sizes)))
    m = mounted.mj_model
    names = floating_joints(scene)
    try:
        adr = np.array([m.jnt_qposadr[m.joint(n).id] for n in names])
    except KeyError as e:
        raise SceneError(f"hand: joint {e} of its MJCF is not in the scene") from None
    obj = np.zeros((len(sizes), 7))
    obj[:, 2], obj[:, 3] = sizes[:, 2] / 2, 1.0  # resting_object_qpos: upright, on the table
    out = {"obj_pose": obj, "usable": np.asarray(ik["usable"], bool)}
    for key, row in (("pregrasp", 0), ("grasp", -2), ("squeeze", -1)):
        q = np.tile(np.asarray(mounted.home_qpos, np.float64), (len(sizes), 1))
        q[:, mounted.wrist_qpos] = np.asarray(plan["wrist"], np.float64)
        q[:, mounted.finger_qpos] = np.asarray(path[:, row], np.float64)
        q[:, mounted.object_qpos:mounted.object_qpos + 7] = obj
        out[key] = np.concatenate([root_poses(mounted, q), q[:, adr]], axis=1)
    return out


# ----------------------------------------------------------------------------- the object
def _ring(r: float, z: float, n: int = SEGMENTS) -> np.ndarray:
    t = 2 * np.pi * np.arange(n) / n
    return np.stack([r * np.cos(t), r * np.sin(t), np.full(n, z)], axis=1)


def _cap(r: float, z0: float, sign: float) -> list[np.ndarray]:
    """Rings of a hemisphere of radius r on z0, towards sign (+1 up), and its pole."""
    lat = np.linspace(0, np.pi / 2, SEGMENTS // 4 + 1)[1:-1]
    return [_ring(r * np.cos(a), z0 + sign * r * np.sin(a)) for a in lat] + [
        np.array([[0.0, 0.0, z0 + sign * r]])]


def object_vertices(scene, size) -> tuple[np.ndarray, float]:
    """(vertices (V, 3) m in the object's body frame at scale 1, the scale): a primitive of
    full extents `size` (3,) m (objects.py's meaning per shape) at scale 1, or the scene's
    mesh hull at its scale."""
    mesh = getattr(scene, "object_mesh", None)
    if mesh is not None:
        return np.asarray(mesh.vertices, np.float64) / mesh.scale, float(mesh.scale)
    x, _, z = np.asarray(size, np.float64) / 2
    shape = scene.object_shape
    if shape == "box":
        h = np.asarray(size, np.float64) / 2
        return np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)]) * h, 1.0
    if shape == "cylinder":
        return np.concatenate([_ring(x, -z), _ring(x, z)]), 1.0
    if shape == "sphere":
        return np.concatenate([_ring(x, 0.0), *_cap(x, 0.0, 1), *_cap(x, 0.0, -1)]), 1.0
    if shape == "capsule":
        return np.concatenate([_ring(x, z - x), _ring(x, x - z), *_cap(x, z - x, 1),
                               *_cap(x, x - z, -1)]), 1.0
    raise SceneError(f"object shape {shape!r}: no mesh for it")


def hull_faces(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (U, 3), triangles (F, 3) 0-based, wound outwards) of the convex hull of v."""
    from scipy.spatial import ConvexHull  # noqa: PLC0415

    hull = ConvexHull(v)
    keep = np.sort(hull.vertices)
    index = np.full(len(v), -1)
    index[keep] = np.arange(len(keep))
    u, f = v[keep], index[hull.simplices]
    centre = u.mean(axis=0)
    a, b, c = u[f[:, 0]], u[f[:, 1]], u[f[:, 2]]
    flip = np.einsum("ij,ij->i", np.cross(b - a, c - a), a - centre) < 0
    f[flip] = f[flip][:, ::-1]
    return u, f


def write_object(folder: Path, vertices: np.ndarray, mass: float) -> Path:
    """folder as a MeshProcess object (pieces.load_object's layout) of one convex piece, the
    hull of vertices (V, 3) m, and info/simplified.json: mass kg, its density kg/m^3, scale 1.
    Returns folder."""
    from scipy.spatial import ConvexHull  # noqa: PLC0415

    u, f = hull_faces(np.asarray(vertices, np.float64))
    (folder / "urdf" / "meshes").mkdir(parents=True, exist_ok=True)
    (folder / "info").mkdir(exist_ok=True)
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in u.tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in f.tolist()]
    (folder / "urdf" / "meshes" / "convex_piece_000.obj").write_text("\n".join(lines) + "\n")
    volume = float(ConvexHull(u).volume)
    (folder / "info" / "simplified.json").write_text(json.dumps(
        dict(mass=float(mass), density=float(mass) / volume, scale=1.0), indent=1) + "\n")
    return folder


def object_name(scene, size) -> str:
    """The folder name of an object: its shape and extents in mm, or the mesh's name."""
    mesh = getattr(scene, "object_mesh", None)
    if mesh is not None:
        return str(mesh.name)
    return f"{scene.object_shape}_" + "x".join(f"{1000 * v:.1f}" for v in size) + "mm"


def _mass(scene, size, cfg: GraspConfig) -> float:
    """The sweep's object mass for extents `size`, kg (model.scene.object_mass, in numpy)."""
    from mjxgrasp.study.finish import study_shape  # noqa: PLC0415

    if cfg.mass_policy == "fixed" or getattr(scene, "object_mesh", None) is not None:
        return float(cfg.object_mass)
    shape = study_shape(scene)
    return float(cfg.object_mass * shape.volume(np.asarray(size, np.float64))
                 / shape.volume(np.asarray(scene.nominal_size, np.float64)))


# ----------------------------------------------------------------------------- the files
def _checked(sizes, seeds, success, params) -> tuple:
    sizes = np.asarray(sizes, np.float64)
    if sizes.ndim != 2 or sizes.shape[1] != 3 or len(sizes) == 0:
        raise InputError(f"sizes: shape (B, 3) with B >= 1 expected, got {sizes.shape}")
    b = len(sizes)
    seeds = np.zeros(b, np.int64) if seeds is None else np.asarray(seeds, np.int64)
    for name, a in (("seeds", seeds), ("success", success), ("params", params)):
        if a is not None and len(np.asarray(a)) != b:
            raise InputError(f"{name}: {b} rows (one per size) expected, got {len(a)}")
    return sizes, seeds, success, params


def export_grasps(out, scene, sizes, cfg: GraspConfig, *, seeds=None, success=None,
                  params=None, object_root=None) -> list[Path]:
    """Write the planned grasps of object sizes (B, 3) m under cfg (params (B, P) or None) into
    out (the module docstring's layout), one file per row, with each row's seed (B,) and the
    sweep's verdict success (B,) bool where given; object_root: obj_path relative to it
    (None: absolute). Returns the B files written, in row order. InputError for bad shapes."""
    sizes, seeds, success, params = _checked(sizes, seeds, success, params)
    out = Path(out)
    poses = floating_poses(scene, sizes, cfg, params)
    counts: dict[Path, int] = {}
    objects: dict[str, str] = {}
    files = []
    wrist = list(scene.hand.wrist)
    for i, size in enumerate(sizes):
        name = object_name(scene, size)
        vertices, scale = object_vertices(scene, size)
        if name not in objects:
            folder = write_object(out / OBJECTS / name, vertices, _mass(scene, size, cfg))
            objects[name] = (os.path.abspath(folder) if object_root is None else
                             os.path.relpath(os.path.abspath(folder), os.path.abspath(
                                 object_root)))
        where = out / name / f"scale{scale:g}"
        k = counts.get(where, 0)
        counts[where] = k + 1
        d = dict(obj_path=objects[name], obj_scale=scale, obj_pose=poses["obj_pose"][i],
                 pregrasp_qpos=poses["pregrasp"][i], grasp_qpos=poses["grasp"][i],
                 squeeze_qpos=poses["squeeze"][i], object_size=size, seed=int(seeds[i]),
                 hand=scene.hand.name, drop_joints=wrist,
                 plan_usable=bool(poses["usable"][i]))
        if success is not None:
            d["sweep_success"] = bool(success[i])
        where.mkdir(parents=True, exist_ok=True)
        np.save(where / f"{k}.npy", d, allow_pickle=True)
        files.append(where / f"{k}.npy")
    return files


def export_study(results, out, scene, cfg: GraspConfig, object_root=None) -> list[Path]:
    """export_grasps of every row of a sweep's results (its folder or results.csv): its sizes,
    seeds and verdicts (success), in the file's row order."""
    from mjxgrasp.report.results import read_results  # noqa: PLC0415

    rows = read_results(results)
    sizes = np.stack([rows["size_x"], rows["size_y"], rows["size_z"]], axis=1)
    return export_grasps(out, scene, sizes, cfg, seeds=rows["seed"], success=rows["success"],
                         object_root=object_root)
