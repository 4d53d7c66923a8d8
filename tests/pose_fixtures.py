"""Hands, objects and grasps the pose tests write (no shipped data): a two-finger slide gripper,
a hand whose two joints share one position actuator through a fixed tendon, a cube of one
convex piece in the MeshProcess layout, and grasps of the gripper on the cube; and the shipped
example set (examples/graspdata) in four (object, scale) groups of one and two pieces."""

import dataclasses
import json
import pathlib

import numpy as np
from scipy.spatial import ConvexHull

import mjxgrasp as mg
from mjxgrasp.grasp.poses import concat
from mjxgrasp.model.mesh_files import obj_text, read_mesh

ROOT = pathlib.Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "graspdata"
# the example set's hand as the CLI runs it: the four-finger hand without its wrist slides
EXAMPLE_CFG = mg.PoseConfig(impl="c", drop_joints=("wrist_x", "wrist_y", "wrist_z"))

GRIPPER = """<mujoco model="gripper">
  <compiler angle="radian" autolimits="true"/>
  <worldbody>
    <body name="palm">
      <inertial pos="0 0 0" mass="0.5" diaginertia="1e-3 1e-3 1e-3"/>
      <geom name="palm" type="box" size="0.06 0.02 0.01" pos="0 0 0.05"/>
      <body name="left" pos="-0.05 0 0">
        <joint name="left" type="slide" axis="1 0 0" range="0 0.05" damping="5"/>
        <geom name="left" type="box" size="0.005 0.015 0.03" mass="0.05"/>
      </body>
      <body name="right" pos="0.05 0 0">
        <joint name="right" type="slide" axis="-1 0 0" range="0 0.05" damping="5"/>
        <geom name="right" type="box" size="0.005 0.015 0.03" mass="0.05"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="left" joint="left" kp="300" forcerange="-20 20"/>
    <position name="right" joint="right" kp="300" forcerange="-20 20"/>
  </actuator>
</mujoco>
"""

TENDON_HAND = """<mujoco model="tendon_finger">
  <compiler angle="radian" autolimits="true"/>
  <worldbody>
    <body name="palm">
      <geom type="box" size="0.03 0.03 0.01"/>
      <body name="proximal" pos="0.03 0 0">
        <joint name="j1" axis="0 1 0" range="0 1.5"/>
        <geom type="capsule" fromto="0 0 0 0.04 0 0" size="0.008"/>
        <body name="distal" pos="0.04 0 0">
          <joint name="j2" axis="0 1 0" range="0 1.5"/>
          <geom type="capsule" fromto="0 0 0 0.03 0 0" size="0.007"/>
        </body>
      </body>
      <body name="thumb" pos="-0.03 0 0">
        <joint name="j0" axis="0 1 0" range="-1 1"/>
        <geom type="capsule" fromto="0 0 0 -0.04 0 0" size="0.008"/>
      </body>
    </body>
  </worldbody>
  <tendon>
    <fixed name="couple"><joint joint="j1" coef="1"/><joint joint="j2" coef="0.5"/></fixed>
  </tendon>
  <actuator>
    <position name="thumb" joint="j0" kp="5" gear="2"/>
    <position name="couple" tendon="couple" kp="5"/>
  </actuator>
</mujoco>
"""

CUBE_FACES = [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1], [2, 3, 7],
              [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]


def write_cube(folder, mass=1.0, density=1.0):
    """A unit cube (one convex piece) in the MeshProcess layout; returns the folder."""
    v = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) / 2
    (folder / "urdf/meshes").mkdir(parents=True)
    (folder / "info").mkdir()
    lines = [f"v {a:g} {b:g} {c:g}" for a, b, c in v] + [
        f"f {a + 1} {b + 1} {c + 1}" for a, b, c in CUBE_FACES]
    (folder / "urdf/meshes/convex_piece_000.obj").write_text("\n".join(lines) + "\n")
    (folder / "info/simplified.json").write_text(json.dumps(
        dict(mass=mass, density=density, scale=1.0)))
    return folder


def gripper_qpos(q, dz=0.0, dx=0.0):
    """(9,) root pose at (dx, 0, dz), identity rotation, both fingers at q m."""
    return np.r_[dx, 0, dz, 1, 0, 0, 0, q, q]


# (pregrasp, grasp, squeeze) finger openings of the 4 cm cube (fingers' inner faces at
# -0.045 + q): held (closing onto it), 5 cm above it (fingers 7-13 cm up), penetrating
# it 2 cm at the start
CASES = {"held": ((0.0, 0.028, 0.035), 0.0), "away": ((0.0, 0.028, 0.035), 0.10),
         "penetrating": ((0.045, 0.045, 0.05), 0.0)}


def grasp_dict(cube, case, scale=0.04):
    """A DexGraspBench grasp dict of the gripper on the cube folder `cube`."""
    (pre, g, sq), dz = CASES[case]
    return dict(obj_path=str(cube), obj_scale=scale, obj_pose=np.array([0, 0, 0, 1, 0, 0, 0.]),
                pregrasp_qpos=gripper_qpos(pre, dz), grasp_qpos=gripper_qpos(g, dz),
                squeeze_qpos=gripper_qpos(sq, dz))


def grasp_set(cube, cases, scale=0.04):
    """A GraspSet of the gripper on the cube: one grasp per case name."""
    from mjxgrasp.grasp.poses import GraspSet

    ds = [grasp_dict(cube, c, scale) for c in cases]
    n = len(ds)
    return GraspSet(obj_path=np.array([str(cube)] * n), obj_scale=np.full(n, float(scale)),
                    obj_pose=np.stack([d["obj_pose"] for d in ds]),
                    pregrasp=np.stack([d["pregrasp_qpos"] for d in ds]),
                    grasp=np.stack([d["grasp_qpos"] for d in ds]),
                    squeeze=np.stack([d["squeeze_qpos"] for d in ds]),
                    source=np.array([f"case:{c}" for c in cases]), index=np.arange(n),
                    derived=np.zeros(n, bool))


def split_box(src: pathlib.Path, out: pathlib.Path) -> pathlib.Path:
    """The one-piece box object at src as two convex pieces (its halves along x) in out."""
    v, _ = read_mesh(next((src / "urdf" / "meshes").glob("*.obj")))
    lo, hi = v.min(axis=0), v.max(axis=0)
    mid = (lo + hi) / 2
    (out / "urdf" / "meshes").mkdir(parents=True)
    (out / "info").mkdir()
    (out / "info" / "simplified.json").write_text((src / "info" / "simplified.json").read_text())
    for i, (a, b) in enumerate(((lo[0], mid[0]), (mid[0], hi[0]))):
        hull = ConvexHull(np.array([[x, y, z] for x in (a, b) for y in (lo[1], hi[1])
                                    for z in (lo[2], hi[2])]))
        (out / "urdf" / "meshes" / f"convex_piece_{i:03d}.obj").write_text(
            obj_text(hull.points, hull.simplices))
    return out


def example_groups(tmp: pathlib.Path, scale: float = 1.08):
    """The example set with its 70 mm box as two pieces, and the cylinder's grasps also at a
    second scale: 4 groups, of one and of two pieces."""
    g = mg.read_grasps(EXAMPLE, object_root=ROOT)
    box = next(p for p in set(g.obj_path) if "box_70" in p)
    two = str(split_box(pathlib.Path(box), tmp / "box_70_in_two"))
    g = dataclasses.replace(g, obj_path=np.array([two if p == box else p for p in g.obj_path]))
    cyl = np.flatnonzero(["cylinder" in p for p in g.obj_path])
    more = g.take(cyl)
    more = dataclasses.replace(more, obj_scale=np.full(len(cyl), scale), index=more.index + 100)
    return concat([g, more])
