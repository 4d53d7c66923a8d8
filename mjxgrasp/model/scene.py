"""The scene: MuJoCo C and MJX models, index maps, and per-world object sizes.

`load_scene()` compiles models/scene.xml (hand + YCB cracker box on a table). `object_model`
writes one object size into an MJX model (a pure function, vmappable over sizes), and
`batch_models` returns a model batched along just the fields that change plus its `in_axes` tree.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import pathlib

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from mjxgrasp.constants import OBJECT, SIZE_MAX, SIZE_MIN
from mjxgrasp.errors import InputError, SceneError
from mjxgrasp.hands.dexhand import DEXHAND
from mjxgrasp.hands.layout import finger_geoms, joint_ids, name_id, pad_radii, site_ids
from mjxgrasp.hands.resolve import resolve_hand
from mjxgrasp.hands.scene_file import models_file
from mjxgrasp.hands.table import HandTable
from mjxgrasp.model.objects import (
    SHAPES,
    MeshShape,
    Shape,
    compile_with_object,
    extents_of_geom,
    mesh_object,
    mesh_source,
    shape_of_geom,
)


def default_scene_path(name: str = "scene.xml") -> pathlib.Path:
    """Path of an embedded scene (models/NAME, installed as mjxgrasp.models; default the
    DexHand's scene.xml)."""
    return models_file(name)


@dataclasses.dataclass(frozen=True, eq=False)
class Scene:
    """A compiled scene and the indices the rollout needs (all numpy, resolved once).

    Compared and hashed by identity, so it can key compiled-function caches.
    """

    mj_model: mujoco.MjModel
    mjx_model: mjx.Model
    path: pathlib.Path
    # F fingers, J finger joints (hand.fingers, hand.joint_names: 5 and 21 for the DexHand)
    finger_qpos: np.ndarray  # (J,) qpos addresses of hand.joint_names
    finger_dof: np.ndarray  # (J,) dof addresses
    finger_lower: np.ndarray  # (J,) joint lower limits, rad
    finger_upper: np.ndarray  # (J,) joint upper limits, rad
    finger_act: np.ndarray  # (J,) actuator ids driving them
    wrist_qpos: np.ndarray  # (3,) qpos addresses of wrist_x, wrist_y, wrist_z
    wrist_act: np.ndarray  # (3,) actuator ids
    tip_site: np.ndarray  # (F,) site ids, hand.fingers order
    object_body: int
    object_geom: int
    object_joint: int
    object_qpos: int  # address of the free joint's 7 qpos (pos, quat)
    object_dof: int  # address of its 6 dofs
    table_geom: int
    geom_finger: np.ndarray  # (ngeom,) finger index 0..F-1, F (hand.palm_index) the palm, else -1
    home_qpos: np.ndarray  # (nq,) the `home` keyframe
    home_ctrl: np.ndarray  # (nu,)
    nominal_size: np.ndarray  # (3,) object full extents in the file, m (objects.py: per shape)
    nominal_mass: float  # kg
    pad_radius: np.ndarray  # (F,) radius of each distal phalanx capsule, m
    # how the hand is mounted on the wrist: "thumb_over" as in the file; planner.strategy_scene
    # gives the scene of another GraspConfig.grasp_strategy (the palm tilted, planner.py)
    mount: str = "thumb_over"
    object_shape: str = "box"  # the object geom's shape (objects.SHAPES); static per scene
    # False where MJX-JAX has no collision function for the object and a hand geom (a cylinder
    # and the palm's box): mjx_model then serves kinematics only, physics needs impl="warp"
    jax_contacts: bool = True
    object_mesh: MeshShape | None = None  # the convex mesh where object_shape == "mesh"
    hand: HandTable = DEXHAND  # the hand's fingers, joints, sites and planner numbers

    @property
    def shape(self) -> Shape | MeshShape:
        """The object's Shape (objects.py): what its per-world extents mean."""
        return self.object_mesh if self.object_shape == "mesh" else SHAPES[self.object_shape]

    @property
    def home_fingers(self) -> np.ndarray:
        """(J,) finger joint angles of the `home` keyframe, rad."""
        return self.home_qpos[self.finger_qpos]


def load_scene(path: str | pathlib.Path | None = None, object: str | None = None,
               scale: float = 1.0, hand: HandTable | str | None = None) -> Scene:
    """Compile a scene MJCF (default: the embedded hand + cracker box scene).

    hand: what hands.resolve.resolve_hand takes, which gives the table and the default path: a
    shipped hand's name (hands.resolve.HANDS: "dexhand", the default, or "fourfinger"), a
    hands.table.HandTable for the scene at `path`, or a user's hand (docs/hands.md): its
    table file or MJCF path, or hand_from_mjcf's table, whose scene is the hand with the
    project's table and object (hands/scene_file.py).
    A custom scene must have the hand's names (the DexHand's: the 21 finger joints,
    wrist_x/y/z, the five `<finger>_tip` sites, the palm and the `<finger>_base` bodies), a
    free body and geom named `object` (a box, cylinder, sphere or capsule: objects.SHAPES), a
    geom named `table` and a keyframe named `home`. Raises
    ValueError naming whatever is missing.

    object: a shape name of objects.SHAPES: the object geom becomes that shape at its default
    size (objects.NOMINAL; evaluate_grasp sets the size per world), its mass and contact
    parameters kept. None: the file's object as it is. A shipped convex mesh's name
    (objects.MESHES: bottle, mug, drill_handle) or a .obj / .stl / .msh file: that mesh (MuJoCo
    collides its convex hull), uniformly scaled by `scale`, its bounding box centred on the
    body; one size per scene (objects.MeshShape).

    Scenes are immutable and cached per file (and the modification times of the MJCF files
    beside it) and shape, so loading
    the same scene twice returns the same object and reuses its compiled functions.
    """
    table, scene_path = resolve_hand(hand)
    path = scene_path if path is None else pathlib.Path(path)
    if not path.is_file():
        raise SceneError(f"path: no MJCF file at {str(path)!r}")
    if object is not None and object not in SHAPES:
        mesh_source(object)  # InputError naming the shapes and meshes
        if not (math.isfinite(scale) and 0 < scale <= 100):
            raise InputError(f"scale must be in (0, 100], got {scale!r}")
    # the files it may include (models/hand.xml, object.xml) are part of the key too
    stamp = tuple((p.name, p.stat().st_mtime_ns) for p in sorted(path.parent.glob("*.xml")))
    return _load_scene(str(path.resolve()), stamp, object, float(scale), table)


@functools.lru_cache(maxsize=1)
def default_scene() -> Scene:
    """load_scene() once per process: a Scene keys evaluate_grasp's compile cache by identity, so
    reusing it lets every study of this process share one compilation per config and batch size."""
    return load_scene()


@functools.lru_cache(maxsize=8)
def _load_scene(path_str: str, stamp: tuple, kind: str | None = None, scale: float = 1.0,
                hand: HandTable = DEXHAND) -> Scene:
    del stamp  # part of the cache key only
    path = pathlib.Path(path_str)
    m, mesh = _compile(path, kind, scale)
    fj, wj = joint_ids(m, hand.joint_names), joint_ids(m, hand.wrist)
    finger_act, wrist_act = _actuators(m, hand, fj, wj)
    obj_body, obj_joint, obj_geom, obj_shape = _object(m, mesh)
    key = name_id(m, mujoco.mjtObj.mjOBJ_KEY, "home")
    geom_finger = finger_geoms(m, hand)
    tip = site_ids(m, hand.tips)
    pad = pad_radii(m, tip, geom_finger)
    # MJX defaults to jax.devices()[0], which only process 0 of several can address.
    mx, jax_contacts = mjx_model_of(m, obj_geom)
    return Scene(
        mj_model=m,
        mjx_model=mx,
        path=path,
        finger_qpos=m.jnt_qposadr[fj].copy(),
        finger_dof=m.jnt_dofadr[fj].copy(),
        finger_lower=m.jnt_range[fj, 0].copy(),
        finger_upper=m.jnt_range[fj, 1].copy(),
        finger_act=finger_act,
        wrist_qpos=m.jnt_qposadr[wj].copy(),
        wrist_act=wrist_act,
        tip_site=tip,
        object_body=obj_body,
        object_geom=obj_geom,
        object_joint=obj_joint,
        object_qpos=int(m.jnt_qposadr[obj_joint]),
        object_dof=int(m.jnt_dofadr[obj_joint]),
        table_geom=name_id(m, mujoco.mjtObj.mjOBJ_GEOM, "table"),
        geom_finger=geom_finger,
        home_qpos=m.key_qpos[key].copy(),
        home_ctrl=m.key_ctrl[key].copy(),
        nominal_size=(mesh.size if mesh is not None
                      else extents_of_geom(obj_shape, m.geom_size[obj_geom])),
        nominal_mass=float(m.body_mass[obj_body]),
        pad_radius=pad,
        object_shape="mesh" if mesh is not None else obj_shape.name,
        object_mesh=mesh,
        jax_contacts=jax_contacts,
        hand=hand,
    )


def _compile(path: pathlib.Path, kind: str | None, scale: float
             ) -> tuple[mujoco.MjModel, MeshShape | None]:
    """(MuJoCo C's compile of the scene, its object made load_scene's `object` kind; the
    MeshShape where that is a mesh, else None)."""
    if kind is not None and kind not in SHAPES:
        mesh = mesh_object(path, kind, scale)
        return compile_with_object(path, "mesh", mesh=mesh), mesh
    return compile_with_object(path, kind), None


def _actuators(m: mujoco.MjModel, hand: HandTable, fj: np.ndarray, wj: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """(actuator ids of the finger joints fj (J,), of the wrist joints wj (3,)); SceneError
    naming the joints without a position actuator."""
    act_of_joint = {int(m.actuator_trnid[a, 0]): a for a in range(m.nu)
                    if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT}
    missing = [hand.joint_names[i] for i, j in enumerate(fj) if j not in act_of_joint]
    missing += [hand.wrist[i] for i, j in enumerate(wj) if j not in act_of_joint]
    if missing:
        raise SceneError(f"scene: joints without a position actuator: {missing}")
    return (np.array([act_of_joint[int(j)] for j in fj]),
            np.array([act_of_joint[int(j)] for j in wj]))


def _object(m: mujoco.MjModel, mesh: MeshShape | None) -> tuple[int, int, int, Shape | MeshShape]:
    """(body, free joint, geom, shape) of the scene's object; SceneError if it is not a free
    body with a geom of a shape of objects.SHAPES (a mesh comes from load_scene(object=...))."""
    obj_body = name_id(m, mujoco.mjtObj.mjOBJ_BODY, OBJECT)
    obj_joint = int(m.body_jntadr[obj_body])
    if obj_joint < 0 or m.jnt_type[obj_joint] != mujoco.mjtJoint.mjJNT_FREE:
        raise SceneError("scene: body 'object' must have a free joint")
    obj_geom = name_id(m, mujoco.mjtObj.mjOBJ_GEOM, OBJECT)
    if mesh is None and m.geom_type[obj_geom] == mujoco.mjtGeom.mjGEOM_MESH:
        raise SceneError("scene: a mesh object is given by load_scene(object=NAME or FILE), "
                         "not in the MJCF")
    return obj_body, obj_joint, obj_geom, mesh or shape_of_geom(m.geom_type[obj_geom])


def mjx_model_of(m: mujoco.MjModel, obj_geom: int) -> tuple[mjx.Model, bool]:
    """(MJX-JAX model, whether MJX-JAX collides the object with everything it may touch).
    MJX-JAX lacks some pairs (a cylinder against the palm's box): the model then has the
    object's collisions off, for the IK and the plan (kinematics only); its physics needs
    MJX-Warp (evaluate refuses impl="jax")."""
    dev = jax.local_devices()[0]
    try:
        return mjx.put_model(m, device=dev), True
    except NotImplementedError:
        k = copy.copy(m)
        k.geom_contype[obj_geom] = 0
        k.geom_conaffinity[obj_geom] = 0
        return mjx.put_model(k, device=dev), False


def validate_sizes(object_size, name: str = "object_size", shape: Shape | None = None
                   ) -> np.ndarray:
    """Check an (B, 3) array of full object extents in m (for `shape`, objects.py: a round
    shape's x and y are its diameter); return it as float64 numpy."""
    try:
        size = np.asarray(object_size, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise InputError(f"{name} must be a float array of shape (B, 3), m") from e
    if size.ndim != 2 or size.shape[1] != 3 or size.shape[0] < 1:
        raise InputError(f"{name} must have shape (B, 3) with B >= 1, got {size.shape}")
    if not np.all(np.isfinite(size)):
        raise InputError(f"{name} must be finite")
    if np.any(size < SIZE_MIN) or np.any(size > SIZE_MAX):
        raise InputError(
            f"{name}: every extent must lie in [{SIZE_MIN}, {SIZE_MAX}] m, "
            f"got min {size.min():.4g}, max {size.max():.4g}")
    if shape is not None:
        shape.check_extents(size, name)
    return size


def object_mass(size: jax.Array, mass: float, policy: str, nominal_size,
                shape: Shape = SHAPES["box"]) -> jax.Array:
    """Object mass in kg: `mass` ("fixed") or `mass` scaled by volume ("density": the shape's
    volume at extents `size` over its volume at `nominal_size`)."""
    if policy == "fixed" or isinstance(shape, MeshShape):  # a mesh has one size per scene
        return jnp.asarray(mass, dtype=size.dtype)
    if shape.name == "box":
        return mass * jnp.prod(size) / float(np.prod(nominal_size))
    return mass * shape.volume(size) / float(shape.volume(np.asarray(nominal_size, np.float64)))


def object_model(scene: Scene, m: mjx.Model, size: jax.Array, mass: jax.Array) -> mjx.Model:
    """`m` with the object resized to full extents `size` (3,) m (what they mean for the
    scene's shape: objects.py) and mass `mass` kg.

    Updates every field MuJoCo's compiler would derive from them: geom_size, geom_rbound,
    geom_aabb (broad phase: google-deepmind/mujoco#1607), body mass, inertia, subtree mass
    and the inverse weights the constraint solver uses (body_invweight0, dof_invweight0).
    """
    g, b, v = scene.object_geom, scene.object_body, scene.object_dof
    shp = scene.shape
    if scene.object_mesh is not None:
        return _mesh_model(scene, m, mass)
    half = size / 2
    inertia = shp.inertia(size, mass)
    dm = mass - m.body_mass[b]
    inv_rot = jnp.mean(1 / inertia)
    anc = _ancestors(scene)
    return m.replace(
        geom_size=m.geom_size.at[g].set(shp.geom_size(size)),
        geom_rbound=m.geom_rbound.at[g].set(jnp.linalg.norm(half) if shp.name == "box"
                                            else shp.rbound(size)),
        # (6,) per geom in MJX-JAX, (2, 3) in MJX-Warp: centre offset, then half extents
        geom_aabb=m.geom_aabb.at[g].set(jnp.concatenate([jnp.zeros(3, half.dtype), half])
                                        .reshape(m.geom_aabb.shape[1:])),
        body_mass=m.body_mass.at[b].set(mass),
        body_subtreemass=m.body_subtreemass + dm * jnp.asarray(anc, m.body_subtreemass.dtype),
        body_inertia=m.body_inertia.at[b].set(inertia),
        body_invweight0=m.body_invweight0.at[b].set(jnp.stack([1 / mass, inv_rot])),
        dof_invweight0=m.dof_invweight0.at[v:v + 6].set(
            jnp.concatenate([jnp.full(3, 1 / mass), jnp.full(3, inv_rot)])),
    )


def _ancestors(scene: Scene) -> np.ndarray:
    """(nbody,) bool: the object's body and every ancestor (the world), which carry its mass in
    body_subtreemass."""
    anc = np.zeros(scene.mj_model.nbody, dtype=bool)
    k = scene.object_body
    while k >= 0:
        anc[k] = True
        k = int(scene.mj_model.body_parentid[k]) if k > 0 else -1
    return anc


def _mesh_model(scene: Scene, m: mjx.Model, mass: jax.Array) -> mjx.Model:
    """object_model of a mesh object (one size per scene, objects.MeshShape): MuJoCo's compile
    of the hull gives its inertia and inverse weights at the scene's mass; a uniform body's
    inertia scales with its mass and the inverse weights with its inverse (M is linear in it)."""
    c, b, v = scene.mj_model, scene.object_body, scene.object_dof
    k = mass / scene.nominal_mass
    dm = mass - m.body_mass[b]
    anc = _ancestors(scene)
    return m.replace(
        body_mass=m.body_mass.at[b].set(mass),
        body_subtreemass=m.body_subtreemass + dm * jnp.asarray(anc, m.body_subtreemass.dtype),
        body_inertia=m.body_inertia.at[b].set(jnp.asarray(c.body_inertia[b], mass.dtype) * k),
        body_invweight0=m.body_invweight0.at[b].set(
            jnp.asarray(c.body_invweight0[b], mass.dtype) / k),
        dof_invweight0=m.dof_invweight0.at[v:v + 6].set(
            jnp.asarray(c.dof_invweight0[v:v + 6], mass.dtype) / k),
    )


BATCHED_FIELDS = ("geom_size", "geom_rbound", "geom_aabb", "body_mass", "body_subtreemass",
                  "body_inertia", "body_invweight0", "dof_invweight0")


def batch_models(scene: Scene, object_size, mass: float | None = None,
                 policy: str = "fixed", m: mjx.Model | None = None):
    """A model batched over object sizes, for `jax.vmap(f, in_axes=(in_axes, ...))`.

    Args:
      object_size: (B, 3) full extents, m.
      mass: object mass in kg (default: the scene's); scaled by volume if policy == "density".
      m: the MJX model to start from (default: scene.mjx_model; an MJX-Warp model works too).
    Returns:
      (model, in_axes): model with the BATCHED_FIELDS stacked along a leading B axis, every
      other field shared; in_axes is the matching tree (0 on those fields, None elsewhere).
    """
    m = scene.mjx_model if m is None else m
    mass = scene.nominal_mass if mass is None else mass
    size = jnp.asarray(object_size)

    def one(s):
        return object_model(scene, m, s, object_mass(s, mass, policy, scene.nominal_size,
                                                     scene.shape))

    def batched_fields(s):
        mw = one(s)
        return {f: getattr(mw, f) for f in BATCHED_FIELDS}

    fields = jax.vmap(batched_fields)(size)
    in_axes = jax.tree_util.tree_map(lambda _: None, m)
    in_axes = in_axes.replace(**{f: 0 for f in BATCHED_FIELDS})
    return m.replace(**fields), in_axes


def resting_object_qpos(size: jax.Array) -> jax.Array:
    """(7,) free-joint qpos of an object of full extents `size` (3,) standing upright, centred
    on the table (every shape of objects.py: its centre at half its height)."""
    return jnp.concatenate([jnp.zeros(2, size.dtype), size[2:3] / 2,
                            jnp.array([1.0, 0.0, 0.0, 0.0], size.dtype)])
