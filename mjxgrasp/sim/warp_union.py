"""One MuJoCo model for the scenes of many (object, scale) groups of one hand: the union that
MuJoCo Warp steps as one batch of worlds (sim/engines/warp.py).

The union is the hand and an object body with P piece slots (P: the most pieces of any group),
plus every group's convex pieces as mesh assets. A world of group j takes, from per-world model
fields (MuJoCo Warp's batched Model fields, leading world axis), its slots' meshes
(geom_dataid), frames, sizes and bounds (geom_pos, geom_quat, geom_size, geom_aabb,
geom_rbound) and the object's mass and inertia with what MuJoCo derives from them
(body_mass, body_inertia, body_ipos, body_iquat, body_subtreemass, body_invweight0,
dof_invweight0), each copied from the group's own compiled scene; a slot the group does not
use gets geom_dataid -1, which MuJoCo Warp skips as a mesh absent from that world (its
broadphase and narrowphase; mujoco_warp's collision_driver `_mesh_missing`). Everything else
(the hand, the physics, the contact parameters) is the same in every group of one call, so a
world of the union steps as its group's scene does. (MuJoCo C also reads stat.meaninertia, the
constant mass matrix of a simple body, dof_M0, and the bodies' geom trees: MuJoCo Warp does
not; tests/test_warp_union.py sets them to step the union in MuJoCo C.)

Imports MuJoCo and numpy only.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from mjxgrasp.errors import SceneError
from mjxgrasp.model import floating, pieces

GEOM_FIELDS = ("geom_dataid", "geom_size", "geom_pos", "geom_quat", "geom_aabb", "geom_rbound")
BODY_FIELDS = ("body_mass", "body_inertia", "body_ipos", "body_iquat", "body_subtreemass",
               "body_invweight0")
DOF_FIELDS = ("dof_invweight0",)
FIELDS = GEOM_FIELDS + BODY_FIELDS + DOF_FIELDS
HOLDER_BIT = 1 << 30


@dataclasses.dataclass(frozen=True)
class Union:
    """The union of G scenes: mj_model (MuJoCo's), slots (P,) its object geom ids, scene (a
    PoseScene of the union, for indices: obj_qpos, obj_body, hand_mocap ...), rows {field:
    (G, ...)} each group's values of the per-world fields in the union's layout (geom_aabb as
    (G, ngeom, 2, 3): centre, half sizes)."""

    mj_model: mujoco.MjModel
    slots: np.ndarray
    scene: floating.PoseScene
    rows: dict

    @property
    def n_groups(self) -> int:
        return len(self.rows["geom_dataid"])


def _recipe(s: floating.PoseScene) -> tuple:
    return (s.hand_path, s.protocol, s.physics, s.drop_joints)


def build(scenes) -> Union:
    """The Union of PoseScenes `scenes` (one hand, protocol and physics; SceneError otherwise)."""
    if not scenes:
        raise SceneError("warp_union.build: no scenes")
    if any(not s.piece_files for s in scenes):
        raise SceneError("warp_union.build: a scene without its recipe (compile_scene's)")
    if len({_recipe(s) for s in scenes}) != 1:
        raise SceneError("warp_union.build: the scenes differ in hand, protocol, physics or "
                         "dropped joints; one union holds one hand's scenes")
    big = max(scenes, key=lambda s: len(s.piece_files))
    obj = pieces.ObjectPieces(name="union", source="", files=big.piece_files, info=None,
                              decomposed=False)
    spec = floating.build_spec(big.hand_path, obj, big.scale, protocol=big.protocol,
                               physics=big.physics, drop_joints=big.drop_joints, density=1000.0)
    # MuJoCo computes a mesh's convex hull (the graph and polygons its convex collision walks)
    # only for a mesh that a colliding geom uses: each mesh gets a holder geom with a contype
    # bit that no geom's conaffinity has (so it is in no pair), on a static body added last (so
    # the scene's own bodies and geoms keep their ids)
    holder = spec.worldbody.add_body(name="union_meshes")
    for j, s in enumerate(scenes):
        for k, f in enumerate(s.piece_files):
            spec.add_mesh(name=_mesh(j, k), file=f, scale=[s.scale] * 3)
            holder.add_geom(name=_mesh(j, k), type=mujoco.mjtGeom.mjGEOM_MESH,
                                    meshname=_mesh(j, k), contype=HOLDER_BIT, conaffinity=0)
    if any(int(g.conaffinity) & HOLDER_BIT for g in spec.geoms):
        raise SceneError("warp_union: a geom of the hand has conaffinity bit 30, which the "
                         "union's mesh holders use")
    m = spec.compile()
    scene = dataclasses.replace(big, mj_model=m)
    slots = np.flatnonzero(m.geom_bodyid == big.obj_body)
    rows = {f: [] for f in FIELDS}
    for j, s in enumerate(scenes):
        for f, v in _group_rows(m, slots, s, j).items():
            rows[f].append(v)
    return Union(mj_model=m, slots=slots, scene=scene,
                 rows={f: np.stack(v) for f, v in rows.items()})


def _mesh(j: int, k: int) -> str:
    return f"union_{j:05d}_{k:03d}"


def _group_rows(m: mujoco.MjModel, slots: np.ndarray, s: floating.PoseScene, j: int) -> dict:
    """Group j's (scene s) values of FIELDS in union m's layout."""
    g = s.mj_model
    if g.nbody + 1 != m.nbody or g.nv != m.nv:
        raise SceneError("warp_union: a scene's bodies or dofs differ from the union's")
    holders = (m.geom_contype & HOLDER_BIT) != 0
    other_u = np.flatnonzero((m.geom_bodyid != s.obj_body) & ~holders)
    other_g = np.flatnonzero(g.geom_bodyid != s.obj_body)
    if len(other_u) != len(other_g):
        raise SceneError("warp_union: a scene's hand geoms differ from the union's")
    out = {}
    for f in GEOM_FIELDS:
        v = getattr(m, f).copy()
        v[other_u] = getattr(g, f)[other_g]
        out[f] = v
    out["geom_dataid"][slots] = -1
    out["geom_dataid"][holders] = -1  # in no pair anyway
    for k, gid in enumerate(s.object_geoms):
        for f in GEOM_FIELDS[1:]:
            out[f][slots[k]] = getattr(g, f)[gid]
        out["geom_dataid"][slots[k]] = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_MESH,
                                                         _mesh(j, k))
    out["geom_aabb"] = out["geom_aabb"].reshape(m.ngeom, 2, 3)
    for f in BODY_FIELDS:  # the scene's bodies, then the holder's (the union's last)
        out[f] = np.concatenate([getattr(g, f), getattr(m, f)[g.nbody:]])
    for f in DOF_FIELDS:
        out[f] = getattr(g, f).copy()
    return out
