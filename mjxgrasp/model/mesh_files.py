"""Mesh files read into vertices and triangles: OBJ (with its o/g groups) and STL, by trimesh.

    read_obj(path, split=True) -> [(vertices (V, 3), triangles (F, 3))]   one per o/g group
    read_stl(path) -> (vertices (V, 3), triangles (F, 3))                 binary or ASCII
    read_mesh(path) -> (vertices, triangles)                              .obj or .stl, one mesh
    obj_text(vertices, triangles) -> str                                  an .obj's text

Vertices are float64 in the file's units (m for the field's objects). trimesh parses the
coordinates and triangulates polygons; a line pass over the OBJ first finds its o/g groups and
resolves negative indices (obj_groups says what trimesh 5.2.5 gets wrong there). Every reader
raises InputError naming the file.
"""

from __future__ import annotations

import io
import re
from pathlib import Path

import numpy as np

from mjxgrasp.errors import InputError


def _trimesh(data, file_type: str, path) -> tuple[np.ndarray, np.ndarray]:
    """trimesh's one mesh of `data` (str or bytes of a file_type file): vertices (V, 3) float64
    and triangles (F, 3) int64 as in the file (process=False: nothing merged, reordered or
    dropped; polygons fan-triangulated). Materials are never read (skip_materials), so nothing
    is logged or looked up on disk. Raises InputError naming path."""
    import trimesh

    buf = io.StringIO(data) if isinstance(data, str) else io.BytesIO(data)
    try:
        mesh = trimesh.load(buf, file_type=file_type, force="mesh", process=False,
                            maintain_order=True, skip_materials=True)
        verts = np.asarray(mesh.vertices, dtype=np.float64).reshape(-1, 3)
        faces = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3)
    except Exception as e:  # trimesh raises ValueError, IndexError, ... on a malformed file
        raise InputError(f"trimesh cannot read mesh {path}: {type(e).__name__}: {e}") from e
    if not np.all(np.isfinite(verts)):
        raise InputError(f"mesh {path} has non-finite vertices")
    return verts, faces


def obj_groups(path, split: bool) -> tuple[list[str], list[list[list[int]]]]:
    """The .obj's vertex lines ("x y z" text) and its faces as 1-based absolute vertex indices,
    one list of polygons per o/g group (split) or one list for the whole file (not split).

    This pass does what trimesh 5.2.5's OBJ loader gets wrong for DexGraspNet's decomposed.obj:
    a negative index is relative to the vertices defined above its line (trimesh counts from
    the file's end), and every o/g line starts a new group once the current one has faces
    (trimesh merges groups of the same name and returns them in reverse order). The vertex
    coordinates are parsed by trimesh; vt/vn/usemtl/mtllib/s lines are not needed and skipped.
    Raises InputError naming path (and the line, for a bad face).
    """
    try:
        text = Path(path).read_text(errors="replace")
    except OSError as e:
        raise InputError(f"cannot read mesh {path}: {e}") from e
    vlines, groups, faces = [], [], []
    for lineno, line in enumerate(re.sub(r"\\\r?\n", " ", text).splitlines(), 1):
        tok = line.split()
        if not tok:
            continue
        try:
            if tok[0] == "v":
                if len(tok) < 4:
                    raise ValueError("a vertex needs 3 coordinates")
                vlines.append(" ".join(tok[1:4]))
            elif tok[0] == "f":
                idx = [int(t.split("/")[0]) for t in tok[1:]]
                idx = [i if i > 0 else len(vlines) + 1 + i for i in idx]
                if len(idx) < 3 or any(not 1 <= i <= len(vlines) for i in idx):
                    raise ValueError("a face needs >= 3 indices of vertices defined above it")
                faces.append(idx)
            elif tok[0] in ("o", "g") and split and faces:
                groups.append(faces)
                faces = []
        except ValueError as e:
            raise InputError(f"bad .obj {path} line {lineno} ({line.strip()!r}): {e}") from e
    if faces:
        groups.append(faces)
    if not vlines or not groups:
        raise InputError(f"mesh {path} has no vertices or no faces")
    return vlines, groups


def read_obj(path, split: bool = True) -> list[tuple[np.ndarray, np.ndarray]]:
    """An .obj's o/g groups (split) or the whole file as one group (not split), in file order:
    [(vertices (V_g, 3) float64 in the file's units, triangles (F_g, 3) int64)], each group
    with just the vertices its faces use, in the file's order (a vertex two groups share is in
    both). Quads and polygons are fan-triangulated by trimesh, orientation kept. Raises
    InputError naming path."""
    vlines, groups = obj_groups(path, split)
    out = []
    for faces in groups:
        used = sorted({i for f in faces for i in f})
        local = {i: k for k, i in enumerate(used, 1)}
        text = "\n".join([f"v {vlines[i - 1]}" for i in used]
                         + ["f " + " ".join(str(local[i]) for i in f) for f in faces]) + "\n"
        verts, tris = _trimesh(text, "obj", path)
        if len(verts) != len(used) or len(tris) != sum(len(f) - 2 for f in faces):
            raise InputError(f"trimesh read {len(verts)} vertices, {len(tris)} triangles of a "
                             f"group of {path}; expected {len(used)}, "
                             f"{sum(len(f) - 2 for f in faces)}")
        out.append((verts, tris))
    return out


def obj_text(verts: np.ndarray, faces: np.ndarray) -> str:
    """An .obj of verts (V, 3) and 0-based triangles (F, 3), coordinates to 17 digits."""
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in np.asarray(verts, dtype=np.float64).tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.asarray(faces).tolist()]
    return "\n".join(lines) + "\n"


def read_stl(path) -> tuple[np.ndarray, np.ndarray]:
    """An .stl (binary or ASCII) as vertices (V, 3) float64 and triangles (F, 3) int32.

    trimesh reads the file's triangles (3 corners each; float32 values for a binary STL, the
    written digits for an ASCII one); corners with exactly equal coordinates become one vertex
    (np.unique: vertices in lexicographic order), faces keep their orientation. Raises
    InputError naming path for an unreadable file or one without triangles.
    """
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise InputError(f"cannot read mesh {path}: {e}") from e
    corners, tris = _trimesh(data, "stl", path)
    if len(tris) == 0:
        raise InputError(f"mesh {path} has no faces (not an STL, or an empty one)")
    verts, inverse = np.unique(corners, axis=0, return_inverse=True)
    return verts, inverse.reshape(-1)[tris].astype(np.int32)


def read_mesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """A single .obj or .stl as one mesh: vertices (V, 3) float64, triangles (F, 3) int32."""
    if Path(path).suffix.lower() == ".stl":
        return read_stl(path)
    verts, tris = read_obj(path, split=False)[0]
    return verts, tris.astype(np.int32)
