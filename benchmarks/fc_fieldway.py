"""The field's way, as a baseline and a reference: DexGraspBench's fc evaluation (github.com/
JYChen18/DexGraspBench: src/util/hand_util.py MjHO, src/task/eval_func/fc_mocap.py,
src/task/eval_func/base.py), re-written plainly, one grasp at a time: a new MjSpec compiled for
every grasp, a reset from the pregrasp for every direction, mj_step loops, a process pool.
Independent of mjxgrasp's floating scene, schedule and engines (it shares no code with them).

    python benchmarks/fc_fieldway.py GRASPS --hand HAND.xml [--object-root DIR] [--workers 2]
        [--limit N] [--multiccd] [--out JSON]

times this baseline against mjxgrasp.evaluate_poses(impl="c") on the same grasps (both on
all --workers CPUs) and writes their verdicts' agreement and rates (grasps/s).
"""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import os
import time

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation, Slerp

MU = (0.6, 0.02)
MASS = 0.1
DIRS = np.array([[-1.0, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0], [0, 0, -1], [0, 0, 1]])


def build(hand_xml: str, obj_path: str, obj_scale: float, multiccd: bool = False):
    """(model, qpos->ctrl matrix (nu, J), object body id) of MjHO's construction; multiccd:
    MuJoCo 4's multi-contact convex collision instead of MuJoCo 3.3's one contact per pair."""
    info = json.load(open(os.path.join(obj_path, "info/simplified.json")))
    coef = info["mass"] / (info["density"] * info["scale"] ** 3)
    density = MASS / (coef * obj_scale ** 3)
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.004
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    # multiccd off: MuJoCo 3.3's default, which DexGraspBench ran (MuJoCo 4 turned it on)
    spec.option.disableflags = mujoco.mjtDisableBit.mjDSBL_GRAVITY | (
        0 if multiccd else mujoco.mjtDisableBit.mjDSBL_MULTICCD)
    child = mujoco.MjSpec.from_file(hand_xml)
    for m in child.meshes:
        m.file = os.path.join(os.path.dirname(hand_xml), child.meshdir, m.file)
    child.meshdir = ""
    for g in child.geoms:
        g.solimp[:3] = [0.5, 0.99, 0.0001]
        g.solref[:2] = [0.005, 1]
    world = spec.worldbody.add_frame().attach_body(child.worldbody, "child-", "")
    world.add_freejoint(name="hand_freejoint")
    spec.worldbody.add_body(name="mocap_body", mocap=True)
    spec.add_equality(type=mujoco.mjtEq.mjEQ_WELD, name1="mocap_body", name2="child-world",
                      objtype=mujoco.mjtObj.mjOBJ_BODY, solimp=[0.9, 0.95, 0.001, 0.5, 2],
                      data=[0] * 10 + [1, 0])
    body = spec.worldbody.add_body(name="object")
    body.add_freejoint(name="obj_freejoint")
    folder = os.path.join(obj_path, "urdf/meshes")
    for f in sorted(os.listdir(folder)):
        name = f.replace(".obj", "")
        spec.add_mesh(name=name, file=os.path.join(folder, f), scale=[obj_scale] * 3)
        body.add_geom(name="object_collision_" + name, type=mujoco.mjtGeom.mjGEOM_MESH,
                      meshname=name, density=density)
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.noslip_iterations = 2
    spec.option.impratio = 10
    for g in spec.geoms:
        g.friction[:2] = MU
        g.condim = 4
    spec.add_key()
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    dense = np.zeros((model.nu, model.nv))
    mujoco.mju_sparse2dense(dense, data.actuator_moment, data.moment_rownnz,
                            data.moment_rowadr, data.moment_colind)
    return model, dense[:, 6:-6], model.nbody - 1


def _reset(m, d, ctrl_map, hand_qpos, obj_pose):
    m.key_qpos[0] = np.concatenate([hand_qpos, obj_pose])
    m.key_ctrl[0] = ctrl_map @ hand_qpos[7:]
    m.key_qvel[0] = 0
    m.key_act[0] = 0
    m.key_mpos[0] = hand_qpos[:3]
    m.key_mquat[0] = hand_qpos[3:7]
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)


def _interp(m, d, ctrl_map, q1, q2):
    slerp = Slerp([0, 1], Rotation.from_quat([q1[3:7], q2[3:7]], scalar_first=True))
    pos = np.linspace(q1[:3], q2[:3], 11)[1:]
    quat = slerp(np.linspace(0, 1, 11))[1:].as_quat(scalar_first=True)
    ctrl = np.linspace(ctrl_map @ q1[7:], ctrl_map @ q2[7:], 11)[1:]
    for j in range(10):
        d.mocap_pos[0], d.mocap_quat[0], d.ctrl[:] = pos[j], quat[j], ctrl[j]
        mujoco.mj_forward(m, d)
        for _ in range(10):
            mujoco.mj_step(m, d)


def delta(p1, p2):
    """(distance m, angle degrees) as the field's np_get_delta_qpos."""
    q1, q2 = p1[3:], p2[3:]
    w = q2[0] * q1[0] + q2[1:] @ q1[1:]  # w of q2 * inverse(q1), unit q1
    return float(np.linalg.norm(p1[:3] - p2[:3])), float(np.degrees(2 * np.arccos(min(w, 1))))


def evaluate_one(grasp: dict, hand_xml: str, model=None, multiccd: bool = False) -> dict:
    """The field's verdict of one grasp dict (DexGraspBench's keys): succ, the last checked
    delta_pos m and delta_angle degrees, pen (failed before simulating)."""
    m, ctrl_map, ob = model or build(hand_xml, grasp["obj_path"], float(grasp["obj_scale"]),
                                     multiccd)
    d = mujoco.MjData(m)
    _reset(m, d, ctrl_map, grasp["pregrasp_qpos"], grasp["obj_pose"])
    hand = [b for b in range(m.nbody) if 0 < b < ob - 1]  # bodies of the hand (not the mocap)
    dists = [c.dist for c in d.contact[:d.ncon] if m.geom_bodyid[c.geom1] in hand
             or m.geom_bodyid[c.geom2] in hand]
    if dists and min(dists) < -0.01:
        return dict(succ=False, delta_pos=100.0, delta_angle=100.0, pen=True)
    pre = d.qpos[-7:].copy()
    succ, dp, da = True, 0.0, 0.0
    for k in range(6):
        _reset(m, d, ctrl_map, grasp["pregrasp_qpos"], grasp["obj_pose"])
        _interp(m, d, ctrl_map, grasp["pregrasp_qpos"], grasp["grasp_qpos"])
        _interp(m, d, ctrl_map, grasp["grasp_qpos"], grasp["squeeze_qpos"])
        d.xfrc_applied[ob] = np.r_[10 * DIRS[k] * MASS, 0, 0, 0]
        for _ in range(10):
            for _ in range(50):
                mujoco.mj_step(m, d)
            dp, da = delta(pre, d.qpos[-7:])
            succ = dp < 0.05 and da < 15
            if not succ:
                break
        if not succ:
            break
    return dict(succ=bool(succ), delta_pos=dp, delta_angle=da, pen=False)


def _task(args):
    path, hand_xml, root, multiccd = args
    g = np.load(path, allow_pickle=True).item()
    g["obj_path"] = os.path.normpath(os.path.join(root, g["obj_path"]))
    return evaluate_one(g, hand_xml, multiccd=multiccd)


def fieldway(files, hand_xml, root, workers, multiccd=False):
    """(verdicts, seconds) of the pool over grasp files, in their order."""
    t0 = time.perf_counter()
    with concurrent.futures.ProcessPoolExecutor(workers) as pool:
        out = list(pool.map(_task, [(f, hand_xml, root, multiccd) for f in files],
                            chunksize=1))
    return out, time.perf_counter() - t0


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("grasps")
    p.add_argument("--hand", required=True)
    p.add_argument("--object-root", default=".")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--limit", type=int, default=0, help="every k-th file so that N remain")
    p.add_argument("--multiccd", action="store_true",
                   help="both sides with MuJoCo 4's multi-contact convex collision")
    p.add_argument("--out", default=None)
    a = p.parse_args(argv)
    import mjxgrasp as mg  # noqa: PLC0415
    from mjxgrasp.grasp.files import read_grasps  # noqa: PLC0415

    grasps = read_grasps(a.grasps, object_root=a.object_root)
    rows = np.arange(len(grasps))
    if a.limit:
        rows = rows[::max(1, len(rows) // a.limit)][:a.limit]
    grasps = grasps.take(rows)
    base, t_base = fieldway(list(grasps.source), os.path.abspath(a.hand),
                            os.path.abspath(a.object_root), a.workers, a.multiccd)
    t0 = time.perf_counter()
    res = mg.evaluate_poses(grasps, a.hand, mg.PoseConfig(impl="c", c_threads=a.workers,
                                                          all_directions=False,
                                                          multiccd=a.multiccd))
    t_c = time.perf_counter() - t0
    ref = np.array([b["succ"] for b in base])
    out = dict(n=len(grasps), workers=a.workers, cpu=os.cpu_count(), multiccd=a.multiccd,
               fieldway_s=t_base, fieldway_grasps_per_s=len(grasps) / t_base,
               impl_c_s=t_c, impl_c_grasps_per_s=len(grasps) / t_c, speedup=t_base / t_c,
               agreement=float((ref == res.success).mean()),
               fieldway_success=float(ref.mean()), impl_c_success=float(res.success.mean()),
               disagree=[str(s) for s in grasps.source[ref != res.success]])
    print(json.dumps(out, indent=1))
    if a.out:
        with open(a.out, "w") as f:
            json.dump(out, f, indent=1)
    return out


if __name__ == "__main__":
    main()
