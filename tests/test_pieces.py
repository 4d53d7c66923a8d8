"""mjxgrasp.model.pieces: convex-piece objects (MeshProcess, DexGraspNet), CoACD and its cache,
the density rule and the compiled mass. Every mesh is written by the test into tmp_path."""

from __future__ import annotations

import itertools
import json
import logging
import os
import struct
import time
import warnings

import mujoco
import numpy as np
import pytest
from scipy.spatial import ConvexHull

from mjxgrasp.errors import InputError, SceneError
from mjxgrasp.model import mesh_files as M
from mjxgrasp.model import pieces as P

_QUADS = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]


def box(lo, hi):
    """A box's 8 vertices (8, 3) and its 6 outward quads (0-based)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    v = np.array([[x, y, z] for z in (0, 1) for x, y in ((0, 0), (1, 0), (1, 1), (0, 1))], float)
    return lo + v * (hi - lo), _QUADS


def obj_text(v, faces, offset=0, header=""):
    """An .obj fragment; faces as quads in the `f a/b/c` form to exercise the parser."""
    lines = [header] if header else []
    lines += ["v %r %r %r" % tuple(p) for p in np.asarray(v, float).tolist()]
    lines += ["f " + " ".join(f"{i + 1 + offset}/{i + 1 + offset}/1" for i in q) for q in faces]
    return "\n".join(lines) + "\n"


def write_box(path, lo, hi):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("# a box\nvn 0 0 1\n" + obj_text(*box(lo, hi)))
    return path


def l_prism(k=2, cell=0.04):
    """A closed L-shaped prism of voxels: 3 cells of `cell` m in the xy plane, 1 high, each cell
    k^3 voxels; vertices (V, 3), outward triangles (F, 3) (112 for k=2). Volume 3 cell^3."""
    occ = {(cx * k + i, cy * k + j, m) for cx, cy in ((0, 0), (1, 0), (0, 1))
           for i, j, m in itertools.product(range(k), repeat=3)}
    verts, index, faces = [], {}, []
    for c in sorted(occ):
        for ax, s in itertools.product(range(3), (-1, 1)):
            n = list(c)
            n[ax] += s
            if tuple(n) in occ:
                continue
            u, w = [a for a in range(3) if a != ax]
            q = []
            for du, dw in ((0, 0), (1, 0), (1, 1), (0, 1)):
                p = list(c)
                p[ax] += s > 0
                p[u] += du
                p[w] += dw
                q.append(index.setdefault(tuple(p), len(index)))
            if ((ax + 1) % 3 == u) != (s > 0):
                q = q[::-1]
            faces += [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]
    verts = sorted(index, key=index.get)
    return np.array(verts, float) * cell / k, np.array(faces)


def write_stl(path, v, f):
    with open(path, "wb") as fh:
        fh.write(b"\0" * 80 + struct.pack("<I", len(f)))
        for t in f:
            fh.write(struct.pack("<3f", 0, 0, 0))
            for i in t:
                fh.write(struct.pack("<3f", *v[i]))
            fh.write(b"\0\0")


def write_ascii_stl(path, v, f):
    facets = ["facet normal 0 0 0\n outer loop\n"
              + "".join(f"  vertex {x!r} {y!r} {z!r}\n" for x, y, z in np.asarray(v)[t].tolist())
              + " endloop\nendfacet\n" for t in f]
    path.write_text("solid tetra\n" + "".join(facets) + "endsolid tetra\n")


def signed_volume(v, f):
    v = np.asarray(v, float)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6)


@pytest.fixture
def cache(tmp_path):
    return tmp_path / "cache"


def meshprocess(tmp_path, info=None):
    """A MeshProcess folder: two boxes as convex_piece_010 (written first) and _002."""
    obj = tmp_path / "core_mug_1"
    write_box(obj / "urdf/meshes/convex_piece_010.obj", [0, 0, 0], [1, 1, 1])
    write_box(obj / "urdf/meshes/convex_piece_002.obj", [2, 0, 0], [3, 2, 1])
    if info is not None:
        (obj / "info").mkdir()
        (obj / "info/simplified.json").write_text(json.dumps(info))
    return obj


def test_meshprocess_sorted_and_info(tmp_path, cache):
    info = {"gravity_center": [0, 0, 0], "obb": [1, 1, 1], "scale": 1.0, "density": 1.0,
            "mass": 3.0}
    obj = meshprocess(tmp_path, info)
    got = P.load_object(obj, cache_dir=cache)
    names = [os.path.basename(f) for f in got.files]
    assert names == ["convex_piece_002.obj", "convex_piece_010.obj"]
    assert all(os.path.isabs(f) for f in got.files)
    assert got.name == "core_mug_1" and got.source == str(obj) and not got.decomposed
    assert got.info == info
    v = P.piece_vertices(got)
    assert [a.shape for a in v] == [(8, 3), (8, 3)]
    assert v[0][:, 0].min() == 2.0 and v[1][:, 0].max() == 1.0
    assert not cache.exists()  # nothing written for a MeshProcess folder
    (obj / "info/simplified.json").unlink()
    assert P.load_object(obj, cache_dir=cache).info is None


def test_dexgraspnet_split(tmp_path, cache):
    obj = tmp_path / "sem-Car-abc"
    (obj / "coacd").mkdir(parents=True)
    a, b = box([0, 0, 0], [1, 1, 1]), box([0, 0, 2], [1, 1, 4])
    text = obj_text(*a, header="o convex_0") + obj_text(*b, offset=8, header="o convex_1\ng grp")
    (obj / "coacd/decomposed.obj").write_text(text)
    got = P.load_object(obj, cache_dir=cache)
    assert len(got.files) == 2 and not got.decomposed and got.info is None
    assert all(f.startswith(str(cache)) for f in got.files)
    v = P.piece_vertices(got)
    np.testing.assert_allclose(v[0], a[0])  # first group first, its own 8 vertices
    np.testing.assert_allclose(v[1], b[0])
    vol = [ConvexHull(x).volume for x in v]
    np.testing.assert_allclose(vol, [1.0, 2.0])
    assert P.load_object(obj, cache_dir=cache).files == got.files  # the split is reused


def test_density_rule_and_hull_volume(tmp_path):
    info = {"scale": 0.8, "density": 500.0, "mass": 1.109}
    coef = 1.109 / (500.0 * 0.8**3)  # m^3 at scale 1
    want = 0.1 / (coef * 0.07**3)
    assert P.object_density(info, 0.07, 0.1) == pytest.approx(want, rel=1e-12)
    obj = P.load_object(meshprocess(tmp_path))  # volumes 1 + 2 m^3 at scale 1
    assert P.object_density(None, 0.5, 0.3, pieces=obj) == pytest.approx(0.3 / (3 * 0.125))
    with pytest.raises(InputError, match="pieces"):
        P.object_density(None, 0.5, 0.3)
    with pytest.raises(InputError, match="density"):
        P.object_density({"scale": 1, "mass": 1}, 0.5, 0.3)
    with pytest.raises(InputError, match="obj_scale"):
        P.object_density(info, 0.0, 0.1)


def test_compiled_mass(tmp_path):
    rho1 = 700.0
    info = {"scale": 1.0, "density": rho1, "mass": rho1 * 3.0}  # volume 3 at scale 1
    obj = P.load_object(meshprocess(tmp_path, info))
    rho = P.object_density(obj.info, 0.07, 0.1)
    spec = mujoco.MjSpec()
    body = spec.worldbody.add_body(name="object", pos=[0.1, 0.2, 0.3])
    body.add_freejoint()
    names = P.add_pieces(body, spec, obj, 0.07, rho)
    assert names == ["object_collision_000", "object_collision_001"]
    model = spec.compile()
    b = model.body("object").id
    assert model.body_mass[b] == pytest.approx(0.1, rel=1e-6)
    assert [model.mesh(i).name for i in range(model.nmesh)] == ["object_piece_000",
                                                               "object_piece_001"]
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    # recentred meshes, but the geoms sit where the files put the pieces (scaled, in body frame)
    centres = np.array([[2.5, 1.0, 0.5], [0.5, 0.5, 0.5]]) * 0.07 + [0.1, 0.2, 0.3]
    np.testing.assert_allclose(data.geom_xpos[[model.geom(n).id for n in names]], centres,
                               atol=1e-9)
    with pytest.raises(SceneError, match="prefix"):
        P.add_pieces(body, spec, obj, 0.07, rho)


def test_stl_and_obj_agree_with_mujoco(tmp_path):
    v = np.array([[0, 0, 0], [3, 0.2, 0.1], [0.5, 1.5, 0.3], [0.2, 0.4, 2.2]]) + [1, 2, 3]
    f = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])
    write_stl(tmp_path / "t.stl", v, f)
    got_v, got_f = M.read_stl(tmp_path / "t.stl")
    order = [int(np.argmin(np.linalg.norm(v - p, axis=1))) for p in got_v]
    np.testing.assert_allclose(got_v, v[order], atol=1e-6)
    assert sorted(order) == [0, 1, 2, 3]
    assert signed_volume(got_v, got_f) == pytest.approx(signed_volume(v, f), rel=1e-6)
    # the .obj parser and MuJoCo's reading of the same .obj agree (after undoing the pose)
    lv, lf = l_prism()
    (tmp_path / "l.obj").write_text(obj_text(lv, lf))
    ov, of = M.read_mesh(tmp_path / "l.obj")
    spec = mujoco.MjSpec()
    spec.add_mesh(name="m", file=str(tmp_path / "l.obj"))
    m = spec.compile()
    assert np.abs(m.mesh_pos[0]).max() > 0.01  # MuJoCo did move it
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, m.mesh_quat[0])
    mv = m.mesh_vert @ rot.reshape(3, 3).T + m.mesh_pos[0]
    assert sorted(map(tuple, np.round(mv, 5))) == sorted(map(tuple, np.round(ov, 5)))
    assert signed_volume(ov, of) == pytest.approx(3 * 0.04**3, rel=1e-9)


def test_coacd_decomposition_and_cache(tmp_path, cache, monkeypatch):
    coacd = pytest.importorskip("coacd")
    v, f = l_prism()
    mesh = tmp_path / "ell.obj"
    mesh.write_text(obj_text(v, f))
    settings = P.CoacdSettings(mcts_iterations=60, seed=0)
    t0 = time.perf_counter()
    got = P.load_object(mesh, coacd=settings, cache_dir=cache)
    elapsed = time.perf_counter() - t0
    assert elapsed < 20
    assert got.decomposed and got.name == "ell" and got.source == str(mesh)
    assert len(got.files) >= 2
    vol = sum(ConvexHull(x).volume for x in P.piece_vertices(got))
    assert vol == pytest.approx(3 * 0.04**3, rel=0.15)
    entry = os.path.dirname(got.files[0])
    assert not [n for n in os.listdir(cache) if n.endswith(".tmp")]  # no temporary left
    assert json.loads(open(os.path.join(entry, "meta.json")).read())["settings"]["seed"] == 0

    def boom(*a, **k):
        raise AssertionError("coacd.run_coacd called on a cache hit")

    monkeypatch.setattr(coacd, "run_coacd", boom)
    again = P.load_object(mesh, coacd=settings, cache_dir=cache)
    assert again == got
    # other settings or other bytes: another key, so CoACD would run
    with pytest.raises(InputError, match="CoACD failed"):
        P.load_object(mesh, coacd=P.CoacdSettings(mcts_iterations=61), cache_dir=cache)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert P.default_cache_dir() == tmp_path / "xdg" / "mjxgrasp" / "coacd"
    stl = tmp_path / "ell.stl"
    write_stl(stl, v, f)
    with pytest.raises(InputError, match="CoACD failed"):
        P.load_object(stl)
    assert not list((tmp_path / "xdg").rglob("*.obj"))  # a failed run caches nothing


def test_interrupted_write_leaves_no_entry(tmp_path, cache, monkeypatch):
    pytest.importorskip("coacd")
    v, f = l_prism()
    mesh = tmp_path / "ell.obj"
    mesh.write_text(obj_text(v, f))
    calls = []

    def fail_replace(src, dst):
        calls.append(dst)
        raise KeyboardInterrupt

    monkeypatch.setattr(P.os, "replace", fail_replace)
    with pytest.raises(KeyboardInterrupt):
        P.load_object(mesh, coacd=P.CoacdSettings(mcts_iterations=20), cache_dir=cache)
    assert calls and os.listdir(cache) == []


def test_no_coacd(tmp_path, cache, monkeypatch):
    import builtins

    real = builtins.__import__

    def no_coacd(name, *a, **k):
        if name == "coacd":
            raise ImportError("no coacd")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_coacd)
    mesh = write_box(tmp_path / "cube.obj", [0, 0, 0], [1, 1, 1])
    with pytest.raises(InputError, match="pip install coacd"):
        P.load_object(mesh, cache_dir=cache)


def test_errors(tmp_path, cache):
    with pytest.raises(InputError, match="does not exist"):
        P.load_object(tmp_path / "nope", cache_dir=cache)
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no convex pieces"):
        P.load_object(tmp_path / "empty", cache_dir=cache)
    obj = meshprocess(tmp_path)
    bad = obj / "urdf/meshes/convex_piece_005.obj"
    bad.write_text("# nothing here\n")
    with pytest.raises(InputError, match="convex_piece_005.obj"):
        P.load_object(obj, cache_dir=cache)
    bad.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n")
    with pytest.raises(InputError, match="convex_piece_005.obj line 4"):
        P.load_object(obj, cache_dir=cache)
    bad.write_text("v 0 0 zero\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")  # trimesh's ValueError
    with pytest.raises(InputError, match="convex_piece_005.obj"):
        P.load_object(obj, cache_dir=cache)
    bad.write_text("v 0 0\n")
    with pytest.raises(InputError, match="line 1"):
        P.load_object(obj, cache_dir=cache)
    (tmp_path / "mesh.ply").write_text("ply\n")
    with pytest.raises(InputError, match=r"\.obj or \.stl"):
        P.load_object(tmp_path / "mesh.ply", cache_dir=cache)
    (tmp_path / "bad.stl").write_bytes(b"\0" * 10)
    with pytest.raises(InputError, match="bad.stl"):
        M.read_mesh(tmp_path / "bad.stl")
    (obj / "urdf/meshes/convex_piece_005.obj").unlink()
    (obj / "info").mkdir()
    (obj / "info/simplified.json").write_text("{not json")
    with pytest.raises(InputError, match="simplified.json"):
        P.load_object(obj, cache_dir=cache)
    with pytest.raises(InputError, match="apx_mode"):
        P.CoacdSettings(apx_mode="sphere")


def test_obj_parser_forms(tmp_path):
    """Quads, a pentagon, `a//n` and `a/t` refs, negative indices: fan triangles, outward."""
    path = tmp_path / "poly.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 0.5 1\n"
                    "f 1//1 4//1 3//1 2//1\nf 1/1 2/1 5/1\nf -4 -3 -1\nf 3 4 5\nf 4 1 5\n")
    [(v, faces)] = M.read_obj(path)
    np.testing.assert_array_equal(v, [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.5, 1]])
    assert faces.shape == (6, 3)  # the quad into 2, 4 triangles
    def canon(t):  # a triangle up to rotation (orientation kept)
        return tuple(int(i) for i in np.roll(t, -int(np.argmin(t))))

    sides = [(0, 1, 4), (1, 2, 4), (2, 3, 4), (3, 0, 4)]  # -4 -3 -1 is (1, 2, 4)
    assert {canon(t) for t in faces} >= {canon(t) for t in sides}
    assert signed_volume(v, faces) == pytest.approx(1 / 3)  # outward: the pyramid's volume
    pent = tmp_path / "pent.obj"
    ring = [[np.cos(a), np.sin(a), 0.0] for a in np.linspace(0, 2 * np.pi, 5, endpoint=False)]
    pent.write_text(obj_text(ring + [[0, 0, -1]], [[0, 1, 2, 3, 4]]
                             + [[(i + 1) % 5, i, 5] for i in range(5)]))
    [(pv, pf)] = M.read_obj(pent)
    assert pf.shape == (3 + 5, 3)
    hull = ConvexHull(np.asarray(ring + [[0, 0, -1]]))
    assert signed_volume(pv, pf) == pytest.approx(hull.volume, rel=1e-12)


def test_obj_quad_cube_volume(tmp_path):
    """A cube of 6 quads in `f v/t/n` form: 12 outward triangles, the hull's volume."""
    v, quads = box([0.1, -0.2, 0.3], [0.6, 0.3, 0.8])
    path = write_box(tmp_path / "cube.obj", [0.1, -0.2, 0.3], [0.6, 0.3, 0.8])
    [(got_v, got_f)] = M.read_obj(path)
    np.testing.assert_array_equal(got_v, v)
    assert got_f.shape == (12, 3)
    assert signed_volume(got_v, got_f) == pytest.approx(ConvexHull(v).volume, rel=1e-12)
    mv, mf = M.read_mesh(path)
    np.testing.assert_array_equal(mv, v)
    assert mf.dtype == np.int32 and signed_volume(mv, mf) == pytest.approx(0.125)


def test_obj_groups_relative_indices_and_missing_mtl(tmp_path, cache, caplog):
    """DexGraspNet-style groups: each o/g group one piece, in file order, even with a shared
    name, relative indices per group, vertices shared across groups, a missing .mtl, usemtl
    cuts and empty groups; nothing logged at WARNING, no warnings, logging left as it was."""
    a, b, c = box([0, 0, 0], [1, 1, 1]), box([0, 0, 2], [1, 1, 4]), box([3, 0, 0], [4, 3, 1])
    rel = [[i - 8 for i in q] for q in _QUADS]  # relative to the 8 vertices just above
    text = ("mtllib missing.mtl\no convex_0\n" + obj_text(a[0], [])
            + "usemtl red\n" + obj_text([], _QUADS[:3]) + "usemtl blue\n"
            + obj_text([], _QUADS[3:]) + "o empty\ng also_empty\n"
            + "o convex_1\ng grp\nusemtl red\n" + obj_text(b[0], []) + "".join(
                "f " + " ".join(str(i) for i in q) + "\n" for q in rel)
            + "o convex_0\n" + obj_text(c[0], [], header="usemtl red") + "".join(
                "f " + " ".join(str(i) for i in q) + "\n" for q in rel)
            + "g shared\nf 1 2 9\n")  # a triangle of vertices of the first two groups
    obj = tmp_path / "sem-Mug-1"
    (obj / "coacd").mkdir(parents=True)
    (obj / "coacd/decomposed.obj").write_text(text)
    root, trimesh_log = logging.getLogger(), logging.getLogger("trimesh")
    before = (list(root.handlers), root.level, list(trimesh_log.handlers), trimesh_log.level,
              trimesh_log.propagate, logging.root.manager.disable)
    with caplog.at_level(logging.DEBUG), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        groups = M.read_obj(obj / "coacd/decomposed.obj")
        got = P.load_object(obj, cache_dir=cache)
    assert not caught and not [r for r in caplog.records if r.levelno >= logging.WARNING]
    assert before == (list(root.handlers), root.level, list(trimesh_log.handlers),
                      trimesh_log.level, trimesh_log.propagate, logging.root.manager.disable)
    assert [len(f) for _, f in groups] == [12, 12, 12, 1]
    for (v, f), want in zip(groups, [a, b, c]):
        np.testing.assert_array_equal(v, want[0])
        assert signed_volume(v, f) == pytest.approx(ConvexHull(want[0]).volume, rel=1e-12)
    np.testing.assert_array_equal(groups[3][0], [a[0][0], a[0][1], b[0][0]])
    assert len(got.files) == 4
    for v, (want, _) in zip(P.piece_vertices(got), groups):
        np.testing.assert_array_equal(v, want)  # the split pieces read back the same


def test_stl_binary_and_ascii_agree(tmp_path):
    """The same tetrahedron and cube as binary and ASCII STL: the written vertices (binary at
    float32), shared corners merged, outward faces, the hull's volume."""
    v = np.array([[0, 0, 0], [3, 0.2, 0.1], [0.5, 1.5, 0.3], [0.2, 0.4, 2.2]]) + [1, 2, 3]
    f = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])
    cube = box([0, 0, 0], [0.5, 0.5, 0.5])[0]

    def outward(t):  # the hull's triangle t turned to face away from the centre
        n = np.cross(cube[t[1]] - cube[t[0]], cube[t[2]] - cube[t[0]])
        return t if np.dot(n, cube[t[0]] - cube.mean(0)) > 0 else t[::-1]

    cube_f = np.array([outward(t) for t in ConvexHull(cube).simplices])
    for verts, faces, name in ((v, f, "tetra"), (cube, cube_f, "cube")):
        write_stl(tmp_path / f"{name}_bin.stl", verts, faces)
        write_ascii_stl(tmp_path / f"{name}_ascii.stl", verts, faces)
        bv, bf = M.read_stl(tmp_path / f"{name}_bin.stl")
        av, af = M.read_stl(tmp_path / f"{name}_ascii.stl")
        assert bv.shape == av.shape == verts.shape and bf.dtype == af.dtype == np.int32
        np.testing.assert_allclose(bv, av, atol=1e-6)
        np.testing.assert_array_equal(bf, af)
        np.testing.assert_array_equal(av, verts[np.lexsort(verts.T[::-1])])  # exact digits
        np.testing.assert_allclose(bv, verts[np.lexsort(verts.T[::-1])], atol=1e-6)
        want = ConvexHull(verts).volume
        assert signed_volume(av, af) == pytest.approx(want, rel=1e-12)
        assert ConvexHull(bv).volume == pytest.approx(want, rel=1e-6)
    assert want == pytest.approx(0.125)
    (tmp_path / "empty.stl").write_text("solid e\nendsolid e\n")
    with pytest.raises(InputError, match="empty.stl"):
        M.read_stl(tmp_path / "empty.stl")
    with pytest.raises(InputError, match="nope.stl"):
        M.read_stl(tmp_path / "nope.stl")
