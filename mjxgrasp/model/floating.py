"""A floating hand and an object of convex pieces in one MuJoCo model: the scene of the field's
grasp tests (DexGraspBench, github.com/JYChen18/DexGraspBench, src/util/hand_util.py).

The hand MJCF (no root joint; position actuators on its joints or on fixed tendons) is attached
under a body that gets a free joint; a mocap body drives that body through a weld, so the hand
root follows the mocap pose as a stiff spring. The object is a body with a free joint and one
mesh geom per convex piece. qpos is [hand root (7), hand joints (J), object (7)].

Physics (`FC_PHYSICS`, the field's): 4 ms steps, implicitfast, Newton, elliptic cones,
impratio 10, noslip 2 iterations (MuJoCo C only), condim 4 and friction (0.6, 0.02) on every
geom, the hand's geoms solref (0.005, 1) and solimp (0.5, 0.99, 0.0001), the weld's solimp
(0.9, 0.95, 0.001, 0.5, 2). Protocol "fc": gravity off. Protocol "lift": gravity on, gravity
compensation on the hand's bodies (the servos holding it), and a floor: a plane on a second
mocap body, placed per world under the object (PoseScene.floor_mocap).

Multi-contact convex collision (FcPhysics.multiccd): off by default, the field's contact model.
DexGraspBench runs MuJoCo 3.3, where multiccd was an opt-in (mjENBL_MULTICCD); MuJoCo 4 made it
the default, so the scene sets mjDSBL_MULTICCD: one contact per convex (GJK/EPA) geom pair, not
a polygon of up to several. With it set DexGraspBench's 400 example grasps get its own verdict
on all 400 with impl c (398 with multiccd on), in 75 s instead of about 175 s on 2 cores.
What the engines do with the bit: MuJoCo C as above; MJX-Warp (mujoco_warp's
collision_convex: use_multiccd = not disableflags & MULTICCD) the same, box-box keeping its own
multi-contact either way; MJX-JAX carries the bit but never reads it: its convex colliders give
fixed counts whatever the flag (convex-convex and box-box up to 4, capsule 2, sphere 1).
"""

from __future__ import annotations

import dataclasses
import functools
import os

import mujoco
import numpy as np

from mjxgrasp.errors import SceneError
from mjxgrasp.model import pieces as pieces_mod

PREFIX = "hand/"
ROOT_BODY = PREFIX + "world"
HAND_SOLREF = (0.005, 1.0)
HAND_SOLIMP = (0.5, 0.99, 0.0001)
WELD_SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)


@dataclasses.dataclass(frozen=True)
class FcPhysics:
    """The simulation settings of the field's test: timestep s, impratio, noslip iterations,
    friction (sliding, torsional) and condim on every geom, multiccd (False: mjDSBL_MULTICCD
    set, MuJoCo 3.3's and so the field's contact model)."""

    timestep: float = 0.004
    impratio: float = 10.0
    noslip_iterations: int = 2
    friction: tuple[float, float] = (0.6, 0.02)
    condim: int = 4
    multiccd: bool = False  # True: MuJoCo 4's multi-contact convex collision (module doc)


@dataclasses.dataclass(frozen=True)
class PoseScene:
    """A compiled floating-hand scene and the indices the protocol needs.

    mj_model: MuJoCo's model. joint_names (J,): the hand's joints in MJCF order (file columns).
    hand_qpos (J,) int: their qpos addresses. ctrl_map (nu, J): actuator lengths per joint
    angle (the actuators' transmission at qpos0: gear, tendon coefficients), so a position
    target is ctrl_map @ q. low, high (J,): joint ranges (-inf, inf where unlimited).
    open_q (J,): the hand's open pose (its qpos0 clipped to the range). obj_qpos: address of
    the object's free joint. obj_body: its body id. hand_mocap, floor_mocap: mocap ids (floor
    -1 without a floor). hand_bodies, hand_geoms, object_geoms: ids. mass kg, scale: the object's.
    radius m: the object's bounding radius about its centre of mass (Q1's torque scale).
    """

    mj_model: mujoco.MjModel
    protocol: str
    joint_names: tuple[str, ...]
    hand_qpos: np.ndarray
    ctrl_map: np.ndarray
    low: np.ndarray
    high: np.ndarray
    open_q: np.ndarray
    obj_qpos: int
    obj_body: int
    hand_mocap: int
    floor_mocap: int
    hand_bodies: np.ndarray
    hand_geoms: np.ndarray
    object_geoms: np.ndarray
    mass: float
    scale: float
    radius: float
    vertices: np.ndarray  # (V, 3) the object's vertices in its body frame at its scale, m
    # how it was built (build_spec's arguments), so that other scenes can be made of its parts
    # (sim/warp_union.py: one model holding many objects' pieces)
    hand_path: str = ""
    piece_files: tuple[str, ...] = ()
    physics: FcPhysics = FcPhysics()
    drop_joints: tuple[str, ...] = ()

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)


def _hand_spec(path: str, drop_joints: tuple[str, ...]) -> mujoco.MjSpec:
    if not os.path.isfile(path):
        raise SceneError(f"hand: no MJCF file at {path!r}")
    try:
        child = mujoco.MjSpec.from_file(path)
    except Exception as e:  # noqa: BLE001
        raise SceneError(f"hand: MuJoCo cannot read {path!r}: {e}") from e
    base = os.path.join(os.path.dirname(os.path.abspath(path)), child.meshdir or "")
    for m in child.meshes:  # absolute files: the parent spec has another meshdir
        if m.file and not os.path.isabs(m.file):
            m.file = os.path.normpath(os.path.join(base, m.file))
    child.meshdir = ""
    for name in drop_joints:
        j = child.joint(name)
        if j is None:
            raise SceneError(f"drop_joints: the hand {path!r} has no joint {name!r}")
        for a in list(child.actuators):
            if a.target == name:
                child.delete(a)
        child.delete(j)
    for j in child.joints:
        if j.type == mujoco.mjtJoint.mjJNT_FREE:
            raise SceneError(f"hand: {path!r} has a free joint ({j.name!r}); a floating hand "
                             "gets its root joint from mjxgrasp (remove it from the MJCF)")
        if j.type == mujoco.mjtJoint.mjJNT_BALL:
            raise SceneError(f"hand: ball joint {j.name!r} in {path!r}: only hinge and slide "
                             "joints can be driven by position targets")
    for g in child.geoms:
        g.solimp[:3] = HAND_SOLIMP
        g.solref[:2] = HAND_SOLREF
    return child


def _attach_hand(spec: mujoco.MjSpec, child: mujoco.MjSpec, gravcomp: bool) -> None:
    frame = spec.worldbody.add_frame()
    root = frame.attach_body(child.worldbody, PREFIX, "")
    root.add_freejoint(name=PREFIX + "root")
    if gravcomp:
        for b in [root, *root.find_all(mujoco.mjtObj.mjOBJ_BODY)]:
            b.gravcomp = 1.0
    spec.worldbody.add_body(name="hand_mocap", mocap=True)
    spec.add_equality(type=mujoco.mjtEq.mjEQ_WELD, name1="hand_mocap", name2=ROOT_BODY,
                      objtype=mujoco.mjtObj.mjOBJ_BODY, solimp=list(WELD_SOLIMP),
                      data=[0.0] * 10 + [1.0, 0.0])  # relpose from qpos0, torquescale 1


def build_spec(hand: str, obj: pieces_mod.ObjectPieces, scale: float, *, mass: float = 0.1,
               protocol: str = "fc", physics: FcPhysics = FcPhysics(),
               drop_joints: tuple[str, ...] = (), density: float | None = None) -> mujoco.MjSpec:
    """The MjSpec of the scene: hand MJCF `hand`, object `obj` at uniform `scale` with `mass`
    kg (its density from pieces.object_density) or, given, `density` kg/m^3 (mass unused),
    the protocol's gravity and floor."""
    if protocol not in ("fc", "lift"):
        raise SceneError(f"protocol must be 'fc' or 'lift', got {protocol!r}")
    spec = mujoco.MjSpec()
    o = spec.option
    o.timestep = physics.timestep
    o.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    o.solver = mujoco.mjtSolver.mjSOL_NEWTON
    o.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    o.impratio = physics.impratio
    o.noslip_iterations = physics.noslip_iterations
    if protocol == "fc":
        o.disableflags |= mujoco.mjtDisableBit.mjDSBL_GRAVITY
    if not physics.multiccd:
        o.disableflags |= mujoco.mjtDisableBit.mjDSBL_MULTICCD
    _attach_hand(spec, _hand_spec(hand, tuple(drop_joints)), gravcomp=protocol == "lift")
    body = spec.worldbody.add_body(name="object")
    body.add_freejoint(name="object")
    if density is None:
        density = pieces_mod.object_density(obj.info, scale, mass, pieces=obj)
    pieces_mod.add_pieces(body, spec, obj, scale, density)
    if protocol == "lift":
        floor = spec.worldbody.add_body(name="floor", mocap=True)
        floor.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 1])
    for g in spec.geoms:
        g.friction[:2] = physics.friction
        g.condim = physics.condim
    spec.add_key()
    return spec


def _ctrl_map(m: mujoco.MjModel, hand_dofs: np.ndarray) -> np.ndarray:
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    dense = np.zeros((m.nu, m.nv))
    mujoco.mju_sparse2dense(dense, d.actuator_moment, d.moment_rownnz, d.moment_rowadr,
                            d.moment_colind)
    return dense[:, hand_dofs]


def _check_actuators(m: mujoco.MjModel, path: str) -> None:
    if m.nu == 0:
        raise SceneError(f"hand: {path!r} has no actuators; position actuators are needed")
    for a in range(m.nu):
        pos = (m.actuator_gaintype[a] == int(mujoco.mjtGain.mjGAIN_FIXED)
               and m.actuator_biastype[a] == int(mujoco.mjtBias.mjBIAS_AFFINE)
               and np.isclose(m.actuator_biasprm[a, 1], -m.actuator_gainprm[a, 0])
               and m.actuator_biasprm[a, 0] == 0 and m.actuator_dyntype[a] == 0)
        trn = int(m.actuator_trntype[a]) in (int(mujoco.mjtTrn.mjTRN_JOINT),
                                             int(mujoco.mjtTrn.mjTRN_TENDON))
        if not (pos and trn):
            raise SceneError(f"hand: actuator {m.actuator(a).name or a!r} of {path!r} is not a "
                             "<position> actuator on a joint or a fixed tendon")


def compile_scene(hand: str, obj: pieces_mod.ObjectPieces, scale: float, *, mass: float = 0.1,
                  protocol: str = "fc", physics: FcPhysics = FcPhysics(),
                  drop_joints: tuple[str, ...] = (), density: float | None = None) -> PoseScene:
    """The PoseScene of hand MJCF `hand` holding object `obj` at `scale` (see build_spec)."""
    spec = build_spec(hand, obj, scale, mass=mass, protocol=protocol, physics=physics,
                      drop_joints=drop_joints, density=density)
    try:
        m = spec.compile()
    except Exception as e:  # noqa: BLE001
        raise SceneError(f"the scene of hand {hand!r} and object {obj.source!r} does not "
                         f"compile: {e}") from e
    _check_actuators(m, hand)
    root = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, ROOT_BODY)
    ob = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "object")
    joints = [j for j in range(m.njnt) if m.jnt_type[j] != int(mujoco.mjtJoint.mjJNT_FREE)]
    names = tuple(m.joint(j).name.removeprefix(PREFIX) for j in joints)
    limited = m.jnt_limited[joints].astype(bool)
    low = np.where(limited, m.jnt_range[joints, 0], -np.inf)
    high = np.where(limited, m.jnt_range[joints, 1], np.inf)
    q0 = m.qpos0[m.jnt_qposadr[joints]]
    hand_bodies = np.array([b for b in range(m.nbody) if _under(m, b, root)])
    floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "floor")
    verts = np.concatenate(pieces_mod.piece_vertices(obj)) * scale
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    com = d.xipos[ob] - d.xpos[ob]
    return PoseScene(
        mj_model=m, protocol=protocol, joint_names=names,
        hand_qpos=m.jnt_qposadr[joints].astype(int),
        ctrl_map=_ctrl_map(m, m.jnt_dofadr[joints]), low=low, high=high,
        open_q=np.clip(q0, low, high), obj_qpos=int(m.jnt_qposadr[m.body_jntadr[ob]]),
        obj_body=ob, hand_mocap=int(m.body_mocapid[mujoco.mj_name2id(
            m, mujoco.mjtObj.mjOBJ_BODY, "hand_mocap")]),
        floor_mocap=int(m.body_mocapid[floor]) if floor >= 0 else -1,
        hand_bodies=hand_bodies, hand_geoms=np.flatnonzero(np.isin(m.geom_bodyid, hand_bodies)),
        object_geoms=np.flatnonzero(m.geom_bodyid == ob), mass=float(m.body_subtreemass[ob]),
        scale=float(scale), radius=float(np.linalg.norm(verts - com, axis=1).max()),
        vertices=verts, hand_path=str(hand), piece_files=tuple(str(f) for f in obj.files),
        physics=physics, drop_joints=tuple(drop_joints))


def _under(m: mujoco.MjModel, b: int, root: int) -> bool:
    while b > 0:
        if b == root:
            return True
        b = int(m.body_parentid[b])
    return False


@functools.lru_cache(maxsize=64)
def cached_scene(hand: str, obj_path: str, scale: float, mass: float, protocol: str,
                 physics: FcPhysics, drop_joints: tuple[str, ...],
                 density: float | None = None) -> PoseScene:
    """compile_scene, kept per (hand, object, scale, mass or density, protocol, physics,
    drop_joints)."""
    return compile_scene(hand, pieces_mod.load_object(obj_path), scale, mass=mass,
                         protocol=protocol, physics=physics, drop_joints=drop_joints,
                         density=density)
