"""mjxgrasp.grasp.files: DexGraspBench, batched npz and DexGraspNet grasp files read into a
GraspSet, and joint columns put in a hand's order. Files are written into tmp_path; pure numpy."""

import os

import numpy as np
import pytest

from mjxgrasp.errors import InputError
from mjxgrasp.grasp.files import order_joints, read_grasps

J = 4
ROOTW = 7 + J  # root pose and joints


def _qpos(rng, b=None):
    """Random hand poses (7 + J,) or (b, 7 + J) with unit quaternions."""
    shape = (ROOTW,) if b is None else (b, ROOTW)
    q = rng.normal(size=shape)
    q[..., 3:7] /= np.linalg.norm(q[..., 3:7], axis=-1, keepdims=True)
    return q



def _bench(rng, obj="/objects/a"):
    return {"obj_path": obj, "obj_scale": float(rng.uniform(0.05, 0.2)),
            "obj_pose": np.array([0.1, 0.2, 0.3, 1.0, 0, 0, 0]) + [0, 0, 0, 0, 0, 0, 0.1],
            "pregrasp_qpos": _qpos(rng), "grasp_qpos": _qpos(rng), "squeeze_qpos": _qpos(rng),
            "approach_qpos": _qpos(rng)}


def _save(path, obj):
    path.parent.mkdir(parents=True, exist_ok=True)
    np.save(path, obj, allow_pickle=True)
    return path


def _bench_folder(tmp_path, rng):
    """graspdata/<object>/<scale_pose>/<k>.npy: 2 objects x 2 scales, 2-3 grasps each."""
    written = {}
    for obj in ("objB", "objA"):
        for sp in ("scale012_pose000", "scale008_pose001"):
            for k in ("0", "2", "10"):
                if obj == "objB" and sp.startswith("scale008") and k == "10":
                    continue
                d = _bench(rng, f"/objects/{obj}")
                p = _save(tmp_path / "graspdata" / obj / sp / f"{k}.npy", d)
                written[str(p)] = d
    return written


def _err(fn, *args, **kw) -> str:
    with pytest.raises(InputError) as e:
        fn(*args, **kw)
    return str(e.value)


def test_dexgraspbench_folder_sorted_and_exact(tmp_path):
    rng = np.random.default_rng(0)
    written = _bench_folder(tmp_path, rng)
    (tmp_path / "graspdata" / "notes.txt").write_text("not a grasp file")
    g = read_grasps(tmp_path / "graspdata")
    order = sorted(written)
    assert len(order) == 11 and len(g) == 11
    assert g.source.tolist() == order  # plain str order: .../10.npy before .../2.npy
    assert order.index(str(tmp_path / "graspdata/objA/scale008_pose001/10.npy")) < \
        order.index(str(tmp_path / "graspdata/objA/scale008_pose001/2.npy"))
    assert g.index.tolist() == [0] * 11 and not g.derived.any() and g.joint_names is None
    for i, p in enumerate(order):
        d = written[p]
        assert g.obj_path[i] == d["obj_path"] and g.obj_scale[i] == d["obj_scale"]
        for key, a in (("obj_pose", g.obj_pose), ("pregrasp_qpos", g.pregrasp),
                       ("grasp_qpos", g.grasp), ("squeeze_qpos", g.squeeze)):
            np.testing.assert_array_equal(a[i], d[key])
    # one file read alone, and with fmt forced
    one = read_grasps(order[3], fmt="dexgraspbench")
    assert len(one) == 1 and one.source[0] == order[3]
    np.testing.assert_array_equal(one.grasp[0], written[order[3]]["grasp_qpos"])


def test_grasp_only_npy_is_derived(tmp_path):
    d = _bench(np.random.default_rng(1))
    del d["pregrasp_qpos"], d["squeeze_qpos"]
    g = read_grasps(_save(tmp_path / "g.npy", d))
    assert g.derived.tolist() == [True]
    np.testing.assert_array_equal(g.pregrasp, g.grasp)
    np.testing.assert_array_equal(g.squeeze, g.grasp)
    np.testing.assert_array_equal(g.grasp[0], d["grasp_qpos"])


def test_batched_npz_and_npy(tmp_path):
    rng = np.random.default_rng(2)
    b = 5
    arrays = {"obj_path": np.array([f"obj{i}" for i in range(b)]),
              "obj_scale": rng.uniform(0.05, 0.2, b),
              "obj_pose": np.array([0, 0, 0.5, 1, 0, 0, 0.0]),
              "grasp_qpos": _qpos(rng, b), "squeeze_qpos": _qpos(rng, b),
              "pregrasp_qpos": _qpos(rng, b)}
    np.savez(tmp_path / "batch.npz", **arrays)
    g = read_grasps(tmp_path / "batch.npz", object_root=tmp_path / "objs")
    assert g.index.tolist() == list(range(b)) and not g.derived.any()
    assert set(g.source) == {str(tmp_path / "batch.npz")}
    assert g.obj_path.tolist() == [str(tmp_path / "objs" / f"obj{i}") for i in range(b)]
    np.testing.assert_array_equal(g.obj_pose, np.tile(arrays["obj_pose"], (b, 1)))
    np.testing.assert_array_equal(g.obj_scale, arrays["obj_scale"])
    for key, a in (("pregrasp_qpos", g.pregrasp), ("grasp_qpos", g.grasp),
                   ("squeeze_qpos", g.squeeze)):
        np.testing.assert_array_equal(a, arrays[key])
    # an .npy holding a dict of batched arrays; one path and one scale for all rows
    one = dict(arrays, obj_path="/o/same", obj_scale=0.1)
    del one["pregrasp_qpos"], one["squeeze_qpos"]
    h = read_grasps(_save(tmp_path / "batch.npy", one))
    assert h.index.tolist() == list(range(b)) and h.derived.all()
    assert h.obj_path.tolist() == ["/o/same"] * b and h.obj_scale.tolist() == [0.1] * b
    np.testing.assert_array_equal(h.squeeze, arrays["grasp_qpos"])
    assert _err(read_grasps, tmp_path / "batch.npy", fmt="dexgraspbench").count("grasp_qpos")


def _euler_matrix(rx, ry, rz):
    """R = Rz @ Ry @ Rx (extrinsic x, then y, then z), by hand."""
    cx, sx, cy, sy, cz, sz = np.cos(rx), np.sin(rx), np.cos(ry), np.sin(ry), np.cos(rz), np.sin(rz)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _quat_matrix(q):
    """The rotation of a unit quaternion [w x y z], by hand."""
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


JOINTS = ["robot0:FFJ3", "robot0:FFJ2", "robot0:MFJ3", "robot0:THJ1"]


def _dgn_row(rng, st=False):
    vals = rng.uniform(-1.2, 1.2, 10)
    # the root keys among the joints: joint_names keep the order of the other keys
    q = {JOINTS[0]: vals[0], "WRJTx": vals[1], "WRJTy": vals[2], "WRJTz": vals[3],
         JOINTS[1]: vals[4], "WRJRx": vals[5], "WRJRy": vals[6], "WRJRz": vals[7],
         JOINTS[2]: vals[8], JOINTS[3]: vals[9]}
    row = {"scale": float(rng.uniform(0.06, 0.15)), "qpos": q, "energy": 1.0}
    if st:
        row["qpos_st"] = {k: v + 0.1 for k, v in q.items()}
    return row


def test_dexgraspnet_list(tmp_path):
    rng = np.random.default_rng(3)
    rows = [_dgn_row(rng, st=i == 1) for i in range(3)]
    f = _save(tmp_path / "dgn" / "core-mug-8570d9a8d24cb0acbf22c41f2ae7.npy",
              np.array(rows, dtype=object))
    g = read_grasps(f, object_root=tmp_path / "meshdata")
    assert g.joint_names == tuple(JOINTS)
    assert g.obj_path.tolist() == [str(tmp_path / "meshdata" / f.stem)] * 3
    assert g.obj_scale.tolist() == [r["scale"] for r in rows]
    np.testing.assert_array_equal(g.obj_pose, np.tile([0, 0, 0, 1.0, 0, 0, 0], (3, 1)))
    assert g.derived.all() and g.index.tolist() == [0, 1, 2]
    for i, r in enumerate(rows):
        q = r["qpos"]
        np.testing.assert_array_equal(g.grasp[i, :3], [q["WRJTx"], q["WRJTy"], q["WRJTz"]])
        np.testing.assert_array_equal(g.grasp[i, 7:], [q[n] for n in JOINTS])
        quat = g.grasp[i, 3:7]
        assert abs(np.linalg.norm(quat) - 1) < 1e-12
        np.testing.assert_allclose(_quat_matrix(quat),
                                   _euler_matrix(q["WRJRx"], q["WRJRy"], q["WRJRz"]),
                                   atol=1e-12)
    np.testing.assert_array_equal(g.squeeze, g.grasp)
    np.testing.assert_array_equal(g.pregrasp[[0, 2]], g.grasp[[0, 2]])  # no qpos_st
    st = rows[1]["qpos_st"]
    np.testing.assert_array_equal(g.pregrasp[1, 7:], [st[n] for n in JOINTS])
    np.testing.assert_allclose(_quat_matrix(g.pregrasp[1, 3:7]),
                               _euler_matrix(st["WRJRx"], st["WRJRy"], st["WRJRz"]), atol=1e-12)
    assert not np.allclose(g.pregrasp[1, 3:7], g.grasp[1, 3:7])


def test_relative_obj_path(tmp_path, monkeypatch):
    d = _bench(np.random.default_rng(4), obj="assets/../assets/object/mug")
    f = _save(tmp_path / "data" / "0.npy", d)
    g = read_grasps(f, object_root=tmp_path / "root")
    assert g.obj_path[0] == str(tmp_path / "root" / "assets" / "object" / "mug")
    work = tmp_path / "bench"
    work.mkdir()
    monkeypatch.chdir(work)
    assert read_grasps(f).obj_path[0] == str(work / "assets" / "object" / "mug")
    # the source is absolute though the path was given relative
    assert read_grasps(os.path.relpath(f)).source[0] == str(f)


def _drop(key):
    def edit(d):
        del d[key]
    return edit


def _set(key, value):
    def edit(d):
        d[key] = value
    return edit


def _nan(d):
    d["grasp_qpos"] = d["grasp_qpos"].copy()
    d["grasp_qpos"][8] = np.nan


BAD = {  # name: (edit of a good DexGraspBench dict, the key the message must name)
    "no obj_path": (_drop("obj_path"), "obj_path"),
    "no obj_scale": (_drop("obj_scale"), "obj_scale"),
    "no obj_pose": (_drop("obj_pose"), "obj_pose"),
    "no grasp_qpos": (_drop("grasp_qpos"), "grasp_qpos"),
    "pose of 6": (_set("obj_pose", np.zeros(6)), "obj_pose"),
    "qpos of 7": (_set("grasp_qpos", np.array([0, 0, 0, 1.0, 0, 0, 0])), "grasp_qpos"),
    "pregrasp longer": (_set("pregrasp_qpos", np.zeros(ROOTW + 1)), "pregrasp_qpos"),
    "nan": (_nan, "grasp_qpos"),
    "no squeeze": (_drop("squeeze_qpos"), "squeeze_qpos"),
    "no pregrasp": (_drop("pregrasp_qpos"), "pregrasp_qpos"),
    "zero scale": (_set("obj_scale", 0.0), "obj_scale"),
    "zero quaternion": (_set("obj_pose", np.zeros(7)), "obj_pose"),
    "path not str": (_set("obj_path", 3.0), "obj_path"),
    "scale a str": (_set("obj_scale", "big"), "obj_scale"),
}


@pytest.mark.parametrize("name", BAD)
def test_malformed_dexgraspbench_file(tmp_path, name):
    edit, key = BAD[name]
    d = _bench(np.random.default_rng(5))
    edit(d)
    f = _save(tmp_path / "bad.npy", d)
    msg = _err(read_grasps, f)
    assert str(f) in msg and f": {key}:" in msg, msg


def test_npz_with_mismatched_rows(tmp_path):
    rng = np.random.default_rng(6)
    good = {"obj_path": np.array(["a"] * 5), "obj_scale": np.full(5, 0.1),
            "obj_pose": np.tile([0, 0, 0, 1.0, 0, 0, 0], (5, 1)), "grasp_qpos": _qpos(rng, 5)}
    for key, value in (("obj_scale", np.full(4, 0.1)), ("obj_path", np.array(["a"] * 6)),
                       ("obj_pose", np.zeros((4, 7))), ("pregrasp_qpos", _qpos(rng, 4))):
        bad = dict(good, **{key: value})
        if key == "pregrasp_qpos":
            bad["squeeze_qpos"] = _qpos(rng, 5)
        np.savez(tmp_path / f"{key}.npz", **bad)
        msg = _err(read_grasps, tmp_path / f"{key}.npz")
        assert str(tmp_path / f"{key}.npz") in msg and f": {key}:" in msg, msg
    np.savez(tmp_path / "ok.npz", **good)
    assert len(read_grasps(tmp_path / "ok.npz", fmt="npz")) == 5


def test_dexgraspnet_rows_with_other_joints(tmp_path):
    rng = np.random.default_rng(7)
    rows = [_dgn_row(rng) for _ in range(3)]
    del rows[2]["qpos"][JOINTS[1]]
    rows[2]["qpos"]["robot0:LFJ5"] = 0.2
    f = _save(tmp_path / "obj.npy", np.array(rows, dtype=object))
    msg = _err(read_grasps, f)
    assert str(f) in msg and "row 2" in msg and ": qpos:" in msg, msg
    assert "robot0:FFJ2" in msg and "robot0:LFJ5" in msg
    rows = [_dgn_row(rng) for _ in range(2)]
    del rows[1]["scale"]
    f = _save(tmp_path / "obj2.npy", np.array(rows, dtype=object))
    msg = _err(read_grasps, f)
    assert str(f) in msg and "row 1" in msg and ": scale:" in msg, msg


def test_one_bad_file_among_good_ones(tmp_path):
    written = _bench_folder(tmp_path, np.random.default_rng(8))
    bad = sorted(written)[5]
    d = dict(written[bad])
    del d["obj_pose"]
    _save(tmp_path / bad, d)
    msg = _err(read_grasps, tmp_path / "graspdata")
    assert bad in msg and ": obj_pose:" in msg
    (tmp_path / "graspdata" / "objA" / "junk.npy").write_bytes(b"not numpy")
    _save(tmp_path / bad, written[bad])
    assert "junk.npy" in _err(read_grasps, tmp_path / "graspdata")


def test_mixed_joint_layouts_in_one_folder(tmp_path):
    rng = np.random.default_rng(9)
    _save(tmp_path / "a.npy", _bench(rng))
    _save(tmp_path / "b.npy", np.array([_dgn_row(rng)], dtype=object))
    msg = _err(read_grasps, tmp_path)
    assert str(tmp_path / "b.npy") in msg and str(tmp_path / "a.npy") in msg


def test_empty_folder_and_bad_arguments(tmp_path):
    (tmp_path / "empty").mkdir()
    assert str(tmp_path / "empty") in _err(read_grasps, tmp_path / "empty")
    (tmp_path / "empty" / "readme.txt").write_text("x")
    assert str(tmp_path / "empty") in _err(read_grasps, tmp_path / "empty")
    assert "nope" in _err(read_grasps, tmp_path / "nope")
    f = _save(tmp_path / "g.npy", _bench(np.random.default_rng(10)))
    assert "fmt" in _err(read_grasps, f, fmt="graspit")
    assert str(f) in _err(read_grasps, f, fmt="dexgraspnet")
    assert str(tmp_path / "x.npy") in _err(read_grasps, _save(tmp_path / "x.npy", np.zeros(3)))


def test_order_joints(tmp_path):
    rng = np.random.default_rng(11)
    rows = [_dgn_row(rng) for _ in range(2)]
    g = read_grasps(_save(tmp_path / "o.npy", np.array(rows, dtype=object)))
    col = {n: g.grasp[:, 7 + i] for i, n in enumerate(JOINTS)}
    exact = ["robot0:THJ1", "robot0:FFJ3", "robot0:MFJ3", "robot0:FFJ2"]
    out = order_joints(g, exact)
    assert out.joint_names is None
    np.testing.assert_array_equal(out.grasp[:, :7], g.grasp[:, :7])
    for i, n in enumerate(exact):
        np.testing.assert_array_equal(out.grasp[:, 7 + i], col[n])
        np.testing.assert_array_equal(out.pregrasp[:, 7 + i], g.pregrasp[:, 7 + JOINTS.index(n)])
    # "robot0:" and the hand's shared "rh_" stripped
    prefixed = ["rh_MFJ3", "rh_FFJ2", "rh_THJ1", "rh_FFJ3"]
    out = order_joints(g, prefixed)
    for i, n in enumerate(prefixed):
        np.testing.assert_array_equal(out.grasp[:, 7 + i], col["robot0:" + n[3:]])
    bare = order_joints(g, ["FFJ2", "FFJ3", "THJ1", "MFJ3"])
    np.testing.assert_array_equal(bare.grasp[:, 7], col["robot0:FFJ2"])
    msg = _err(order_joints, g, ["rh_FFJ3", "rh_FFJ2", "rh_MFJ3", "rh_LFJ1"])
    assert "rh_LFJ1" in msg and "robot0:THJ1" in msg
    assert "robot0:THJ1" in _err(order_joints, g, ["FFJ3", "FFJ2", "MFJ3"])
    assert "FFJ3" in _err(order_joints, g, ["ffj3", "FFJ2", "MFJ3", "THJ1"])  # case-sensitive


def test_order_joints_unnamed(tmp_path):
    g = read_grasps(_save(tmp_path / "g.npy", _bench(np.random.default_rng(12))))
    assert order_joints(g, ["a", "b", "c", "d"]).grasp is g.grasp
    msg = _err(order_joints, g, ["a", "b", "c"])
    assert "4" in msg and "3" in msg


def test_order_joints_exact_name_before_stripped(tmp_path):
    # "left:J1" and "right:J1" are both "J1" stripped: only the exact names tell them apart
    rows = [{"scale": 0.1, "qpos": {**dict.fromkeys(["WRJTx", "WRJTy", "WRJTz"], 0.0),
                                    **dict.fromkeys(["WRJRx", "WRJRy", "WRJRz"], 0.1),
                                    "left:J1": 0.25, "right:J1": 0.5, "K2": 0.75}}]
    g = read_grasps(_save(tmp_path / "lr.npy", np.array(rows, dtype=object)))
    out = order_joints(g, ["right:J1", "K2", "left:J1"])
    np.testing.assert_array_equal(out.grasp[0, 7:], [0.5, 0.75, 0.25])
    # exact names are matched first: "J1" is left only "right:J1"
    out = order_joints(g, ["J1", "K2", "left:J1"])
    np.testing.assert_array_equal(out.grasp[0, 7:], [0.5, 0.75, 0.25])
    msg = _err(order_joints, g, ["J1", "K2", "X"])
    assert "left:J1" in msg and "right:J1" in msg and "several" in msg
    assert "repeated" in _err(order_joints, g, ["K2", "K2", "left:J1"])
