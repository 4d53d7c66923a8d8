"""Objects as convex pieces, the layout the dexterous-grasping field ships, and CoACD
decomposition of a single mesh.

Three sources give an object's convex pieces (load_object):

* a MeshProcess folder (github.com/JYChen18/MeshProcess; DexGraspBench, BODex):
  ``<obj>/urdf/meshes/convex_piece_*.obj`` and, optionally, ``<obj>/info/simplified.json``;
  a folder holding ``convex_piece_*.obj`` directly (as the cache below) is read the same way;
* a DexGraspNet folder: ``<obj>/coacd/decomposed.obj``, one .obj whose ``o``/``g`` groups are
  the pieces; it is split into one .obj per group in the cache folder;
* a single .obj or .stl mesh: decomposed with CoACD (``pip install coacd``), pieces cached under
  ``$XDG_CACHE_HOME/mjxgrasp/coacd`` (default ``~/.cache/mjxgrasp/coacd``), keyed by the sha256 of
  the mesh file's bytes and the CoacdSettings, so a second call does not run CoACD.

Pieces are always sorted by file name. Vertices are in the mesh file's units (m for the field's
objects) at scale 1. Mesh files are read by trimesh (STL binary and ASCII; OBJ vertices and
polygon triangulation), after a line pass over the OBJ that finds its o/g groups and resolves
negative indices (obj_groups says what trimesh 5.2.5 gets wrong there). MuJoCo recentres every
mesh at its centroid and rotates it into its principal axes when it compiles (model.mesh_pos,
model.mesh_quat; a geom that uses the mesh is offset by the same pose, so the world geometry
does not move).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import os
import shutil
import tempfile
from importlib.metadata import version as _version
from pathlib import Path

import mujoco
import numpy as np
from scipy.spatial import ConvexHull

from mjxgrasp.errors import InputError, SceneError
from mjxgrasp.model.mesh_files import obj_text, read_mesh, read_obj

_PIECE_GLOB = "convex_piece_*.obj"
_CACHE_FORMAT = 1  # part of every cache key: bump it when the cached files' layout changes


@dataclasses.dataclass(frozen=True)
class ObjectPieces:
    """An object as convex pieces.

    name: the folder's name or the mesh file's stem. source: the absolute path given.
    files: absolute paths of the convex piece .obj files, sorted by file name. info: the parsed
    info/simplified.json (keys used: mass kg, density kg/m^3, scale) or None. decomposed: True
    when the pieces came from CoACD (a fresh run or its cache).
    """

    name: str
    source: str
    files: tuple[str, ...]
    info: dict | None
    decomposed: bool


@dataclasses.dataclass(frozen=True)
class CoacdSettings:
    """The arguments of coacd.run_coacd (coacd 1.0.14), with its defaults.

    threshold: concavity threshold (0.01..1, smaller = more pieces); max_convex_hull: most
    pieces (-1: no limit); preprocess_mode "auto"/"on"/"off" (manifold remeshing) at
    preprocess_resolution; resolution: surface samples of the concavity metric; mcts_*: the
    tree search; extrude_margin in the mesh's units; apx_mode "ch" (hulls) or "box".
    """

    threshold: float = 0.05
    max_convex_hull: int = -1
    preprocess_mode: str = "auto"
    preprocess_resolution: int = 50
    resolution: int = 2000
    mcts_nodes: int = 20
    mcts_iterations: int = 150
    mcts_max_depth: int = 3
    pca: bool = False
    merge: bool = True
    decimate: bool = False
    max_ch_vertex: int = 256
    extrude: bool = False
    extrude_margin: float = 0.01
    apx_mode: str = "ch"
    seed: int = 0
    real_metric: bool = False

    def __post_init__(self):
        if not 0 < self.threshold <= 1:
            raise InputError(f"CoacdSettings.threshold must be in (0, 1], got {self.threshold}")
        if self.preprocess_mode not in ("auto", "on", "off"):
            raise InputError(f"CoacdSettings.preprocess_mode must be auto/on/off, "
                             f"got {self.preprocess_mode!r}")
        if self.apx_mode not in ("ch", "box"):
            raise InputError(f"CoacdSettings.apx_mode must be ch/box, got {self.apx_mode!r}")
        for f in ("preprocess_resolution", "resolution", "mcts_nodes", "mcts_iterations",
                  "mcts_max_depth", "max_ch_vertex"):
            if int(getattr(self, f)) < 1:
                raise InputError(f"CoacdSettings.{f} must be >= 1, got {getattr(self, f)}")


def piece_vertices(pieces: ObjectPieces) -> list[np.ndarray]:
    """Vertices of each piece file, (V_i, 3) float64 in the file's units (m) at scale 1, in the
    order of pieces.files (e.g. for the object's lowest point: min over pieces of v[:, 2]).
    The vertices the file's faces use, each once. A file is parsed once while it is unchanged
    (its path, size and modification time), however many scales and scenes read it."""
    out = []
    for f in pieces.files:
        try:
            st = os.stat(f)
        except OSError:  # read_obj's InputError names the file
            out.append(read_obj(f, split=False)[0][0])
            continue
        out.append(_file_vertices(str(f), st.st_size, st.st_mtime_ns).copy())
    return out


@functools.lru_cache(maxsize=4096)
def _file_vertices(path: str, size: int, mtime_ns: int) -> np.ndarray:
    return read_obj(path, split=False)[0][0]


# --- the cache

def default_cache_dir() -> Path:
    """$XDG_CACHE_HOME/mjxgrasp/coacd, or ~/.cache/mjxgrasp/coacd when it is unset or empty."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "mjxgrasp" / "coacd"


def _cache_key(path: Path, kind: str, settings: CoacdSettings | None) -> str:
    """sha256 (hex) of the file's bytes, what made the pieces and the settings (as JSON)."""
    h = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
    except OSError as e:
        raise InputError(f"cannot read mesh {path}: {e}") from e
    meta = {"format": _CACHE_FORMAT, "kind": kind,
            "settings": dataclasses.asdict(settings) if settings is not None else None}
    h.update(json.dumps(meta, sort_keys=True).encode())
    return h.hexdigest()


def _cached_files(folder: Path) -> tuple[str, ...]:
    """The piece files of a cache entry, sorted; () when the entry does not exist."""
    return tuple(sorted(str(p) for p in folder.glob(_PIECE_GLOB))) if folder.is_dir() else ()


def _write_cache(folder: Path, meshes, meta: dict) -> tuple[str, ...]:
    """Write meshes [(verts (V, 3), faces (F, 3))] as folder/convex_piece_000.obj ... and
    folder/meta.json, all at once: into a temporary sibling folder, then os.replace, so an
    interrupted run leaves no half entry. A concurrent writer's entry wins if it came first."""
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", suffix=".tmp", dir=folder.parent))
    try:
        for i, (v, f) in enumerate(meshes):
            (tmp / f"convex_piece_{i:03d}.obj").write_text(obj_text(v, f))
        (tmp / "meta.json").write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")
        try:
            os.replace(tmp, folder)
        except OSError:
            if not _cached_files(folder):  # not a finished entry of another process
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return _cached_files(folder)


def _split_decomposed(path: Path, cache: Path) -> tuple[str, ...]:
    """DexGraspNet's decomposed.obj split into one piece file per o/g group, in file order."""
    folder = cache / ("split-" + _cache_key(path, "split", None))
    files = _cached_files(folder)
    if files:
        return files
    return _write_cache(folder, read_obj(path), {"source": str(path), "kind": "split"})


def _run_coacd(path: Path, settings: CoacdSettings, cache: Path) -> tuple[str, ...]:
    """CoACD's pieces of the mesh at path, from the cache or from a fresh run (then cached)."""
    folder = cache / _cache_key(path, "coacd", settings)
    files = _cached_files(folder)
    if files:
        return files
    try:
        import coacd
    except ImportError as e:
        raise InputError(f"decomposing {path} needs CoACD: pip install coacd "
                         f"(or pip install -e \".[meshes]\")") from e
    verts, faces = read_mesh(path)
    try:
        parts = coacd.run_coacd(coacd.Mesh(verts, faces), **dataclasses.asdict(settings))
    except Exception as e:  # CoACD's failures have no type of their own
        raise InputError(f"CoACD failed on {path}: {e}") from e
    if not parts:
        raise InputError(f"CoACD returned no pieces for {path}")
    try:
        version = _version("coacd")
    except Exception:  # a coacd without package metadata
        version = None
    meta = {"source": str(path), "kind": "coacd", "settings": dataclasses.asdict(settings),
            "coacd_version": version}
    return _write_cache(folder, [(np.asarray(v), np.asarray(f)) for v, f in parts], meta)


# --- objects

def _read_info(folder: Path) -> dict | None:
    """folder/info/simplified.json parsed, or None when the file does not exist."""
    path = folder / "info" / "simplified.json"
    if not path.is_file():
        return None
    try:
        info = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise InputError(f"cannot parse {path}: {e}") from e
    if not isinstance(info, dict):
        raise InputError(f"{path} must hold a JSON object, got {type(info).__name__}")
    return info


def load_object(path, *, coacd: CoacdSettings | None = None, cache_dir=None) -> ObjectPieces:
    """An object's convex pieces from a MeshProcess or DexGraspNet folder, or a single mesh.

    path: a folder with urdf/meshes/convex_piece_*.obj (MeshProcess) or convex_piece_*.obj,
    or with coacd/decomposed.obj (DexGraspNet; split into the cache), or an .obj/.stl file
    (decomposed with CoACD using `coacd`, default CoacdSettings()). cache_dir: where split and
    decomposed pieces go (default default_cache_dir()). Every piece file is parsed once here,
    so a bad one fails now. Raises InputError for a missing path, a folder without pieces, an
    unreadable or empty mesh, or a missing coacd package.
    """
    src = Path(os.path.abspath(os.path.expanduser(os.fspath(path))))
    cache = Path(cache_dir).expanduser() if cache_dir is not None else default_cache_dir()
    info, decomposed = None, False
    if src.is_dir():
        info = _read_info(src)
        layouts = [src / "urdf" / "meshes", src]
        files = next((fs for d in layouts if (fs := _cached_files(d))), ())
        if not files and (src / "coacd" / "decomposed.obj").is_file():
            files = _split_decomposed(src / "coacd" / "decomposed.obj", cache)
        if not files:
            raise InputError(f"no convex pieces in {src}: expected urdf/meshes/{_PIECE_GLOB}, "
                             f"{_PIECE_GLOB} or coacd/decomposed.obj")
    elif src.is_file():
        if src.suffix.lower() not in (".obj", ".stl"):
            raise InputError(f"mesh {src} must be an .obj or .stl file")
        files, decomposed = _run_coacd(src, coacd or CoacdSettings(), cache), True
    else:
        raise InputError(f"object path {src} does not exist")
    obj = ObjectPieces(name=src.stem if src.is_file() else src.name, source=str(src),
                       files=files, info=info, decomposed=decomposed)
    piece_vertices(obj)  # parse each piece: an unreadable one raises InputError naming it
    return obj


def _positive(value, what: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a number, got {value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise InputError(f"{what} must be finite and > 0, got {value!r}")
    return v


def object_density(info: dict | None, obj_scale: float, mass: float, *,
                   pieces: ObjectPieces | None = None) -> float:
    """The uniform density (kg/m^3) that gives the object `mass` kg at uniform scale
    `obj_scale` (dimensionless; the mesh's units are m).

    With info (info/simplified.json), DexGraspBench's rule (src/task/eval_func/base.py): the
    mesh's volume at scale 1 is coef = info["mass"] / (info["density"] * info["scale"]**3) m^3
    and density = mass / (coef * obj_scale**3). With info None, the volume is the sum of the
    pieces' convex-hull volumes at obj_scale (pieces required; overlaps count twice, as they do
    in MuJoCo's mass), and density = mass / volume.
    """
    s, m = _positive(obj_scale, "obj_scale"), _positive(mass, "mass")
    if info is not None:
        for key in ("mass", "density", "scale"):
            if key not in info:
                raise InputError(f"info has no {key!r} (keys: {sorted(info)})")
        coef = (_positive(info["mass"], "info['mass']")
                / (_positive(info["density"], "info['density']")
                   * _positive(info["scale"], "info['scale']") ** 3))
        return m / (coef * s**3)
    if pieces is None:
        raise InputError("object_density: info is None, so pass pieces= to measure the volume")
    volume = 0.0
    for f, v in zip(pieces.files, piece_vertices(pieces)):
        try:
            volume += ConvexHull(v * s).volume
        except Exception as e:  # scipy's QhullError: a flat or degenerate piece
            raise InputError(f"piece {f} has no convex hull with volume: {e}") from e
    return m / volume


def add_pieces(body, spec, pieces: ObjectPieces, scale: float, density: float,
               prefix: str = "object") -> list[str]:
    """Add the object's pieces to MjSpec `spec` and MjsBody `body` (of spec).

    One mesh asset per piece, f"{prefix}_piece_{i:03d}" (the file at scale [scale]*3), and one
    collision geom per piece on body, type mesh, f"{prefix}_collision_{i:03d}", with density
    kg/m^3 (so the body's mass is density times the pieces' volume at scale). The geoms keep
    body's default class otherwise (friction, contype ...). MuJoCo recentres each mesh and
    offsets its geom by the same pose, so the pieces stay where the files put them in body's
    frame. Returns the geom names, in pieces.files' order.
    """
    s = _positive(scale, "scale")
    rho = _positive(density, "density")
    names = []
    for i, f in enumerate(pieces.files):
        mesh, geom = f"{prefix}_piece_{i:03d}", f"{prefix}_collision_{i:03d}"
        if spec.mesh(mesh) is not None or spec.geom(geom) is not None:
            raise SceneError(f"the spec already has a mesh {mesh!r} or a geom {geom!r}: "
                             f"pass another prefix")
        spec.add_mesh(name=mesh, file=str(f), scale=[s] * 3)
        body.add_geom(name=geom, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh, density=rho)
        names.append(geom)
    return names
