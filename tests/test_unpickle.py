"""mjxgrasp.grasp.unpickle: grasp files read without running the code a pickle names, checked
against numpy.load(allow_pickle=True) (which does run it) as the reference. Pure numpy."""

import pathlib
import pickle
import zipfile

import numpy as np
import pytest

from mjxgrasp.errors import InputError
from mjxgrasp.grasp import unpickle
from mjxgrasp.grasp.files import read_grasps

ROOT = pathlib.Path(__file__).resolve().parents[1]


class _Payload:
    """Unpickles as a call of pathlib.Path.touch on `marker`: a file appears if the call runs."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return pathlib.Path.touch, (pathlib.Path(self.marker),)


def _grasp(payload):
    return {"obj_path": "/objects/a", "obj_scale": 0.1, "obj_pose": np.r_[0, 0, 0, 1, 0, 0, 0.],
            "grasp_qpos": np.zeros(11), "note": payload}


def test_npy_whose_pickle_calls_a_function_is_refused_before_it_runs(tmp_path):
    marker = tmp_path / "ran"
    file = tmp_path / "evil.npy"
    np.save(file, _grasp(_Payload(marker)), allow_pickle=True)
    with pytest.raises(unpickle.UnsafeFileError) as e:
        read_grasps(file)
    assert str(file) in str(e.value) and "pathlib" in str(e.value)
    assert not marker.exists()
    np.load(file, allow_pickle=True)  # the reference: numpy runs it
    assert marker.exists()


@pytest.mark.parametrize("wrap", ["pickle", "npz", "dexgraspnet"])
def test_every_container_is_restricted(tmp_path, wrap):
    marker = tmp_path / "ran"
    file = tmp_path / f"evil.{'npz' if wrap == 'npz' else 'npy'}"
    if wrap == "pickle":  # a bare pickle with an .npy name: numpy.load unpickles it too
        file.write_bytes(pickle.dumps(_grasp(_Payload(marker)), protocol=2))
    elif wrap == "npz":
        np.savez(file, grasp_qpos=np.zeros((2, 11)), obj_path=np.array([_Payload(marker)] * 2))
    else:
        np.save(file, [{"scale": 0.1, "qpos": {"j": _Payload(marker)}}], allow_pickle=True)
    with pytest.raises(unpickle.UnsafeFileError):
        unpickle.load(str(file))
    assert not marker.exists()


def test_os_system_named_in_a_pickle_is_refused(tmp_path):
    file = tmp_path / "system.npy"
    # protocol 0 by hand: GLOBAL 'posix system', the string, TUPLE1, REDUCE
    file.write_bytes(b"cposix\nsystem\n(S'touch never'\ntR.")
    with pytest.raises(unpickle.UnsafeFileError, match="posix.system"):
        unpickle.load(str(file))


def test_allowed_types_load_equal_to_numpy(tmp_path):
    value = {"s": "obj", "f": 0.25, "i": 3, "n": None, "b": True, "c": 1 + 2j, "t": (1, "a"),
             "l": [1.5, np.float64(2.5), np.int64(7), np.str_("x"), np.bool_(False)],
             "a": np.arange(6.0).reshape(2, 3), "o": np.array([{"k": np.float32(1)}], object),
             "u": np.array([1, 2], np.uint8), "bytes": b"\x00\x01", "set": {1, 2}}
    for proto_file, write in (("v.npy", lambda f: np.save(f, value, allow_pickle=True)),
                              ("p2.npy", lambda f: f.write_bytes(pickle.dumps(value, 2))),
                              ("p0.npy", lambda f: f.write_bytes(pickle.dumps([1, "a", 2.0], 0)))):
        f = tmp_path / proto_file
        write(f)
        got, ref = unpickle.load(str(f)), np.load(f, allow_pickle=True)
        got = got.item() if isinstance(got, np.ndarray) and got.dtype == object else got
        ref = ref.item() if isinstance(ref, np.ndarray) and ref.dtype == object else ref
        assert repr(got) == repr(ref)


def test_numeric_npy_and_npz_are_read_without_pickle(tmp_path):
    a = np.random.default_rng(0).normal(size=(3, 4)).astype(np.float32)
    np.save(tmp_path / "a.npy", np.asfortranarray(a))
    np.savez_compressed(tmp_path / "b.npz", x=a, y=np.array(["u", "v"]))
    np.testing.assert_array_equal(unpickle.load(str(tmp_path / "a.npy")), a)
    got = unpickle.load(str(tmp_path / "b.npz"))
    assert set(got) == {"x", "y"} and got["y"].tolist() == ["u", "v"]
    np.testing.assert_array_equal(got["x"], a)


def test_unreadable_files_are_input_errors(tmp_path):
    (tmp_path / "junk.npy").write_bytes(b"\x93NUMPY\x09\x00junk")
    (tmp_path / "zip.npz").write_bytes(b"PK\x03\x04 broken")
    for name in ("junk.npy", "zip.npz"):
        with pytest.raises(InputError, match=name):
            unpickle.load(str(tmp_path / name))


def test_shipped_files_load_like_numpy():
    shipped = [p for d in ("tests/data", "benchmarks/data", "examples")
               for p in sorted((ROOT / d).rglob("*.np[yz]"))]
    assert shipped
    for p in shipped:
        got, ref = unpickle.load(str(p)), np.load(p, allow_pickle=True)
        if isinstance(ref, np.lib.npyio.NpzFile):
            with ref, zipfile.ZipFile(p) as z:
                assert set(got) == set(ref.files) == {n[:-4] for n in z.namelist()}
                for k in ref.files:
                    np.testing.assert_array_equal(got[k], ref[k])
        else:
            assert repr(got) == repr(ref)
