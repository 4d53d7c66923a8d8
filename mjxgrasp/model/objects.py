"""Object shapes as values: what a size means for each shape MuJoCo gives the object geom.

Every shape stands upright, centred on the table, and is described per world by its full
extents (B, 3) m along x (the grasp axis), y and z, as a box is: a cylinder of radius r and
height h is (2r, 2r, h), a sphere of radius r (2r, 2r, 2r), a capsule of radius r and total
height h (caps included) (2r, 2r, h). So the planner grasps every shape across x, its narrowest
graspable width, and the sizes of one call may vary per world for every shape.

Geom size, bounding radius, box (aabb), volume and the inertia of a uniform solid follow
MuJoCo's own formulas (user_objects.cc, mjCGeom::SetInertia; checked against MuJoCo C's compile
in tests/test_objects.py), so MJX's per-world model and crosscheck.c_model agree.
Functions take jax or numpy arrays (extents (..., 3)).
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from mjxgrasp.errors import InputError, SceneError


@dataclasses.dataclass(frozen=True)
class Shape:
    """One object shape: its MuJoCo geom type and the parameters its extents stand for.

    name: "box", "cylinder", "sphere" or "capsule". params: names of its parameters (the
    sweep's columns), in m. round: its cross-section across x and y is a circle (x == y).
    """

    name: str
    geom_type: int
    params: tuple[str, ...]
    round: bool

    # --- from extents e (..., 3) m
    def geom_size(self, e):
        """MuJoCo's geom_size (..., 3): half extents; radius, half height (cylinder: of the
        whole, capsule: of its cylindrical part); radius."""
        xp = _xp(e)
        r, hz = e[..., 0] / 2, e[..., 2] / 2
        zero = xp.zeros_like(r)
        if self.name == "box":
            return e / 2
        if self.name == "cylinder":
            return xp.stack([r, hz, zero], axis=-1)
        if self.name == "capsule":
            return xp.stack([r, hz - r, zero], axis=-1)
        return xp.stack([r, zero, zero], axis=-1)  # sphere

    def rbound(self, e):
        """Radius of the sphere about the centre that holds the shape (MuJoCo's geom_rbound), m."""
        xp = _xp(e)
        r, hz = e[..., 0] / 2, e[..., 2] / 2
        if self.name == "box":
            return xp.linalg.norm(e / 2, axis=-1)
        if self.name == "cylinder":
            return xp.sqrt(r**2 + hz**2)
        return hz  # sphere (hz = r), capsule (half its total height)

    def volume(self, e):
        """m^3."""
        r, h = e[..., 0] / 2, e[..., 2]
        if self.name == "box":
            return e[..., 0] * e[..., 1] * e[..., 2]
        if self.name == "cylinder":
            return math.pi * r**2 * h
        if self.name == "capsule":
            return math.pi * r**2 * (h - 2 * r) + 4 / 3 * math.pi * r**3
        return 4 / 3 * math.pi * r**3

    def inertia(self, e, mass):
        """(..., 3) principal moments of inertia about the centre of a uniform solid of mass
        `mass` kg (axes x, y, z: the shape's axis is z), kg m^2."""
        xp = _xp(e)
        mass = xp.asarray(mass)[..., None]
        if self.name == "box":
            a, b, c = e[..., 0] ** 2, e[..., 1] ** 2, e[..., 2] ** 2
            return mass / 12 * xp.stack([b + c, a + c, a + b], axis=-1)
        r = e[..., 0] / 2
        if self.name == "sphere":
            return 0.4 * mass * (r**2)[..., None] * xp.ones(3, e.dtype)
        if self.name == "cylinder":
            h = e[..., 2]
            side = (3 * r**2 + h**2) / 12
            return mass * xp.stack([side, side, r**2 / 2], axis=-1)
        # capsule, as MuJoCo: a cylinder of height h = 2 size[1] and two hemispheres whose
        # centres of mass sit 3r/8 beyond its ends (their moments moved there by Steiner)
        h = e[..., 2] - 2 * r
        cyl, sph = math.pi * r**2 * h, 4 / 3 * math.pi * r**3
        total = cyl + sph
        side = (cyl * (3 * r**2 + h**2) / 12
                + sph * (2 * r**2 / 5 + h**2 / 4 + 3 * h * r / 8))
        axial = cyl * r**2 / 2 + sph * 2 * r**2 / 5
        return mass * xp.stack([side, side, axial], axis=-1) / total[..., None]

    def values(self, e) -> dict[str, np.ndarray]:
        """{parameter name: (...,) value, m} of extents e (numpy)."""
        e = np.asarray(e, np.float64)
        if self.name == "box":
            return {"size_x": e[..., 0], "size_y": e[..., 1], "size_z": e[..., 2]}
        if self.name == "sphere":
            return {"radius": e[..., 0] / 2}
        return {"radius": e[..., 0] / 2, "height": e[..., 2]}

    def extents(self, **values) -> np.ndarray:
        """(..., 3) extents from the parameters (keywords of `params`, m)."""
        missing = sorted(set(self.params) - set(values))
        extra = sorted(set(values) - set(self.params))
        if missing or extra:
            raise InputError(f"a {self.name} takes the parameters {self.params}, got "
                             f"{sorted(values)}")
        v = {k: np.asarray(x, np.float64) for k, x in values.items()}
        if self.name == "box":
            return np.stack([v["size_x"], v["size_y"], v["size_z"]], axis=-1)
        d = 2 * v["radius"]
        h = d if self.name == "sphere" else v["height"]
        return np.stack(np.broadcast_arrays(d, d, h), axis=-1)

    def check_extents(self, e: np.ndarray, name: str = "object_size") -> None:
        """InputError naming `name` where extents (B, 3) do not describe this shape."""
        if not self.round:
            return
        tol = 1e-9 + 1e-6 * np.abs(e[:, 0])
        if np.any(np.abs(e[:, 0] - e[:, 1]) > tol):
            raise InputError(f"{name}: a {self.name}'s x and y extents are its diameter and must "
                             f"be equal (rows {np.flatnonzero(np.abs(e[:, 0] - e[:, 1]) > tol)})")
        if self.name == "sphere" and np.any(np.abs(e[:, 2] - e[:, 0]) > tol):
            raise InputError(f"{name}: a sphere's three extents are its diameter and must be "
                             "equal")
        if self.name == "capsule" and np.any(e[:, 2] < e[:, 0] - tol):
            raise InputError(f"{name}: a capsule's height (z, caps included) must be at least "
                             "its diameter (x)")


def _xp(a):
    if isinstance(a, np.ndarray | np.generic | float | int):
        return np
    import jax.numpy as jnp  # noqa: PLC0415 (the module stays free of jax for the CLI)

    return jnp


G = mujoco.mjtGeom
SHAPES = {s.name: s for s in (
    Shape("box", int(G.mjGEOM_BOX), ("size_x", "size_y", "size_z"), False),
    Shape("cylinder", int(G.mjGEOM_CYLINDER), ("radius", "height"), True),
    Shape("sphere", int(G.mjGEOM_SPHERE), ("radius",), True),
    Shape("capsule", int(G.mjGEOM_CAPSULE), ("radius", "height"), True),
)}
# The shipped shapes' default sizes (extents, m): the YCB cracker box; a 66 mm can 12 cm tall;
# a 7 cm ball; a 5 cm bar 15 cm long.
NOMINAL = {"box": (0.060, 0.158, 0.210), "cylinder": (0.066, 0.066, 0.12),
           "sphere": (0.07, 0.07, 0.07), "capsule": (0.05, 0.05, 0.15)}


def shape(name: str) -> Shape:
    """The Shape called `name` (SHAPES)."""
    if name not in SHAPES:
        raise InputError(f"object shape must be one of {tuple(SHAPES)}, got {name!r}")
    return SHAPES[name]


def shape_of_geom(geom_type: int) -> Shape:
    """The Shape of a MuJoCo geom type; SceneError for a type the object cannot have."""
    for s in SHAPES.values():
        if s.geom_type == int(geom_type):
            return s
    raise SceneError(f"scene: geom 'object' must be one of {tuple(SHAPES)}, got "
                     f"{mujoco.mjtGeom(int(geom_type)).name[7:].lower()}")


def extents_of_geom(s: Shape, geom_size) -> np.ndarray:
    """(3,) extents of a geom of shape s with MuJoCo geom_size (3,)."""
    g = np.asarray(geom_size, np.float64)
    if s.name == "box":
        return 2 * g
    if s.name == "cylinder":
        return np.array([2 * g[0], 2 * g[0], 2 * g[1]])
    if s.name == "capsule":
        return np.array([2 * g[0], 2 * g[0], 2 * (g[1] + g[0])])
    return np.full(3, 2 * g[0])


# ----------------------------------------------------------------------------- convex meshes
def _revolved(profile, n: int = 16) -> np.ndarray:
    """Vertices (len(profile) * n, 3) of a solid of revolution about z: profile [(radius, z)]."""
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.array([(r * np.cos(t), r * np.sin(t), z) for r, z in profile for t in a])


def _oval_prism(rx: float, ry: float, h: float, taper: float, n: int = 16) -> np.ndarray:
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.stack([rx * np.cos(a), ry * np.sin(a)], axis=1)
    return np.concatenate([np.c_[ring, np.zeros(n)], np.c_[ring * taper, np.full(n, h)]])


# Shipped hulls, made here from a few numbers (m): a bottle (66 mm body, shoulder and neck,
# 22 cm), a mug (a frustum, 80-90 mm across, 10 cm) and a drill handle (an oval 36 x 50 mm,
# narrowing to 80% over 12 cm). Each is convex: MJX collides convex hulls only.
MESHES = {
    "bottle": lambda: _revolved([(0.033, 0.0), (0.033, 0.15), (0.014, 0.19), (0.013, 0.22)]),
    "mug": lambda: _revolved([(0.04, 0.0), (0.045, 0.10)]),
    "drill_handle": lambda: _oval_prism(0.018, 0.025, 0.12, 0.8),
}


@dataclasses.dataclass(frozen=True, eq=False)
class MeshShape:
    """A convex mesh object at one scale per scene (MJX bakes a mesh's hull into the compiled
    model: its vertices cannot vary per world), placed so that its bounding box is centred on
    the body frame. Built by scene.load_scene(object=NAME or a .obj / .stl path, scale=...).

    name: the shipped mesh's name or the file's stem. source: MESHES key or file path.
    scale: uniform scale of the source's vertices. offset (3,): the geom's position in the
    body, m. vertices (V, 3): the hull's vertices in the body frame (MuJoCo's, after compile),
    m. planes (F, 4): the hull's faces, n . p + d <= 0 inside (unit n), body frame.
    """

    name: str
    source: str
    scale: float
    offset: np.ndarray
    vertices: np.ndarray
    planes: np.ndarray
    geom_type: int = int(mujoco.mjtGeom.mjGEOM_MESH)
    params: tuple[str, ...] = ("scale",)
    round: bool = False

    @property
    def size(self) -> np.ndarray:
        """(3,) full extents of the hull, m: the only size a world of this scene can have."""
        return self.vertices.max(axis=0) - self.vertices.min(axis=0)

    def values(self, e) -> dict[str, np.ndarray]:
        return {"scale": np.full(np.shape(e)[:-1], self.scale)}

    def rbound(self, e) -> float:
        """Radius of the sphere about the body frame that holds the hull, m (e: unused)."""
        return float(np.linalg.norm(self.vertices, axis=1).max())

    def volume(self, e):
        from scipy.spatial import ConvexHull  # noqa: PLC0415

        return ConvexHull(self.vertices).volume + 0 * np.asarray(e)[..., 0]

    def check_extents(self, e: np.ndarray, name: str = "object_size") -> None:
        bad = np.any(np.abs(np.asarray(e) - self.size) > 1e-6 + 1e-6 * self.size, axis=-1)
        if np.any(bad):
            raise InputError(
                f"{name}: a mesh object has one size per scene, its hull's extents "
                f"{np.round(self.size, 6).tolist()} m (scene.nominal_size; rescale it with "
                f"load_scene(object=..., scale=...)); rows {np.flatnonzero(bad).tolist()} differ")


def mesh_source(object: str):
    """(name, source, user vertices (V, 3) m or None for a file) of a shipped mesh's name or
    of a mesh file path (.obj, .stl, .msh: MuJoCo's mesh loading)."""
    if object in MESHES:
        return object, object, MESHES[object]()
    import pathlib  # noqa: PLC0415

    p = pathlib.Path(object)
    if p.suffix.lower() not in (".obj", ".stl", ".msh"):
        raise InputError(f"object must be one of {(*SHAPES, *MESHES)} or a .obj/.stl/.msh mesh "
                         f"file, got {object!r}")
    if not p.is_file():
        raise InputError(f"object: no mesh file at {str(p)!r}")
    return p.stem, str(p.resolve()), None


def hull_planes(vertices: np.ndarray) -> np.ndarray:
    """(F, 4) outward unit normals and offsets of the convex hull of vertices (V, 3)."""
    from scipy.spatial import ConvexHull  # noqa: PLC0415

    return ConvexHull(vertices).equations


# ----------------------------------------------------------------------------- the object's MJCF
def compile_with_object(path, kind: str | None, size=None, mass: float | None = None,
                        mesh: MeshShape | None = None, edit=None) -> mujoco.MjModel:
    """MuJoCo C's compile of the scene at `path` with its object geom made shape `kind` (None:
    the file's; "mesh": `mesh`'s hull) of full extents `size` (3,) m (None: objects.NOMINAL of
    a new shape, else the file's; a mesh has its own) and mass `mass` kg (None: the file's).
    The one place an object's MJCF is written: load_scene and crosscheck.c_model both compile
    through it."""
    if kind is None and size is None and mass is None and edit is None:
        return mujoco.MjModel.from_xml_path(str(path))
    spec = mujoco.MjSpec.from_file(str(path))
    g = spec.geom("object")
    if g is None:
        raise SceneError("scene has no geom named 'object'")
    if kind == "mesh":
        _mesh_geom(spec, g, mesh.source, mesh.scale, mesh.offset)
    else:
        s = shape(kind) if kind is not None else shape_of_geom(g.type)
        if size is None and kind is not None:
            size = NOMINAL[kind]
        if size is not None:
            g.type = mujoco.mjtGeom(s.geom_type)
            g.size = s.geom_size(np.asarray(size, np.float64))
    if mass is not None:
        g.mass = float(mass)
    if edit is not None:
        edit(spec)
    return spec.compile()


def _mesh_geom(spec, g, source: str, scale: float, offset) -> None:
    """Make geom g the mesh `source` (objects.MESHES name or file) scaled by `scale`, at
    `offset` (3,) m in its body."""
    _, _, vert = mesh_source(source)
    kw = dict(uservert=(np.asarray(vert) * scale).ravel().tolist()) if vert is not None else dict(
        file=source, scale=[scale] * 3)
    spec.add_mesh(name="object_mesh", **kw)
    g.type = mujoco.mjtGeom.mjGEOM_MESH
    g.meshname = "object_mesh"
    g.pos = np.asarray(offset, np.float64)


def _body_vertices(m: mujoco.MjModel, g: int) -> np.ndarray:
    """(V, 3) vertices of mesh geom g in its body's frame, m."""
    k = int(m.geom_dataid[g])
    v = m.mesh_vert[m.mesh_vertadr[k]:m.mesh_vertadr[k] + m.mesh_vertnum[k]].astype(np.float64)
    r = np.zeros(9)
    mujoco.mju_quat2Mat(r, m.geom_quat[g])
    return v @ r.reshape(3, 3).T + m.geom_pos[g]


def mesh_object(path, source: str, scale: float) -> MeshShape:
    """The MeshShape of mesh `source` at `scale` in the scene at `path`: compiled once to find
    its bounding box in the body, then placed so that the box is centred on the body frame."""
    name, src, _ = mesh_source(source)
    spec = mujoco.MjSpec.from_file(str(path))
    g = spec.geom("object")
    _mesh_geom(spec, g, src, scale, np.zeros(3))
    m = spec.compile()
    gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "object")
    v = _body_vertices(m, gid)
    offset = -(v.max(axis=0) + v.min(axis=0)) / 2
    mesh = MeshShape(name, src, scale, offset, np.zeros((0, 3)), np.zeros((0, 4)))
    m = compile_with_object(path, "mesh", mesh=mesh)
    v = _body_vertices(m, gid)
    return dataclasses.replace(mesh, vertices=v, planes=hull_planes(v))
