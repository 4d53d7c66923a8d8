"""python -m mjxgrasp.evaluate, run in-process (main([...])) on a two-finger gripper, cube folders
and DexGraspBench .npy files the tests write: results.csv's rows, summary.json, figures/, the
summary table, --resume (a chunk's deleted rows filled in, the others untouched; a folder of
the former layout, config.json and an appended results.csv with a line cut short, taken over; a
changed config refused), Ctrl-C keeping the saved chunks, and bad arguments as argparse errors.

MuJoCo C only (--impl c): the one JAX program is evaluate_poses's Q1, compiled once per session
(seconds from the persistent cache). Every chunk holds two grasps (one object and scale each).
One results folder (a module fixture) serves the tests; those that change it work on a copy.
The gripper's flat pads hold the cube through face contacts: every run here has --multiccd on
(MuJoCo 4's multi-contact convex collision; the field's default, off, is test_multiccd.py's)."""

import contextlib
import csv
import io
import json
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
from pose_fixtures import EXAMPLE, GRIPPER, ROOT, write_cube

from mjxgrasp.batch.poses import groups
from mjxgrasp.errors import ResumeError
from mjxgrasp.evaluate import main
from mjxgrasp.grasp.files import read_grasps
from mjxgrasp.pose_config import PoseConfig
from mjxgrasp.report.stats import wilson_interval
from mjxgrasp.study import poses as study_poses
from mjxgrasp.viz import offscreen


# file (under graspdata/) -> (object, scale, grasp kind, expected success, expected cause);
# the files are read in sorted path order: block/, then cube/s04, cube/s05, two grasps each
GRASPS = {
    "block/0.npy": ("block", 0.04, "away", False, "no_contact"),
    "block/1.npy": ("block", 0.04, "penetrating", False, "penetration"),
    "cube/s04/0.npy": ("cube", 0.04, "held", True, ""),
    "cube/s04/1.npy": ("cube", 0.04, "away", False, "no_contact"),
    "cube/s05/0.npy": ("cube", 0.05, "held", True, ""),
    "cube/s05/1.npy": ("cube", 0.05, "penetrating", False, "penetration"),
}
DIRS = ("nx", "px", "ny", "py", "nz", "pz")
COLUMNS = ["source", "index", "obj_path", "obj_scale", "success", "cause",
           *[f"{f}_{d}" for f in ("passed", "displacement", "rotation") for d in DIRS],
           "robust_rate", "robust_low", "robust_high", "start_penetration",
           "start_self_penetration", "grasp_penetration", "grasp_distance", "links", "q1",
           "squeeze_links", "diverged", "derived"]


def _poses(kind: str, scale: float):
    """(pregrasp, grasp, squeeze) of the gripper (root at the cube's centre, fingers along x):
    held squeezes the cube 3 mm, away is 7 cm off along y, penetrating closes 2 cm into it."""
    q = lambda v, dy=0.0: np.r_[0.0, dy, 0, 1, 0, 0, 0, v, v]  # noqa: E731
    touch = 0.045 - scale / 2  # finger travel at which a finger's face meets the cube
    if kind == "held":
        return q(0.0), q(touch + 0.003), q(touch + 0.01)
    if kind == "away":
        return q(0.0, 0.07), q(touch + 0.003, 0.07), q(touch + 0.01, 0.07)
    return q(touch + 0.02), q(touch + 0.02), q(touch + 0.025)


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    d = tmp_path_factory.mktemp("evaluate")
    (d / "gripper.xml").write_text(GRIPPER)
    objects = {"cube": write_cube(d / "objects" / "cube"),
               "block": write_cube(d / "objects" / "block")}
    files = {}
    for name, (obj, scale, kind, _, _) in GRASPS.items():
        pre, grasp, squeeze = _poses(kind, scale)
        path = d / "graspdata" / name
        path.parent.mkdir(parents=True, exist_ok=True)
        # the cube by its absolute path, the block relative to --object-root
        obj_path = str(objects["cube"]) if obj == "cube" else "block"
        np.save(path, dict(obj_path=obj_path, obj_scale=scale, obj_pose=np.r_[0, 0, 0, 1, 0, 0, 0.],
                           pregrasp_qpos=pre, grasp_qpos=grasp, squeeze_qpos=squeeze),
                allow_pickle=True)
        files[name] = str(path)
    return dict(dir=d, hand=str(d / "gripper.xml"), grasps=str(d / "graspdata"), files=files,
                objects={k: str(v) for k, v in objects.items()}, root=str(d / "objects"))


def _argv(world, out, *more):
    return [world["grasps"], "--hand", world["hand"], "--impl", "c", "--no-progress",
            "--object-root", world["root"], "--out", str(out), "--multiccd", "on", *more]


def _main(argv):
    """main(argv) with its stdout, stderr and warnings captured: (status, stdout, stderr,
    warnings)."""
    out, err = io.StringIO(), io.StringIO()
    with warnings.catch_warnings(record=True) as seen, contextlib.redirect_stdout(out), \
            contextlib.redirect_stderr(err):
        warnings.simplefilter("always")
        code = main(argv)
    return code, out.getvalue(), err.getvalue(), list(seen)


@pytest.fixture(scope="module")
def run(world):
    out = world["dir"] / "results"
    code, stdout, stderr, seen = _main(_argv(world, out, "--seeds", "2"))
    return dict(out=out, code=code, stdout=stdout, stderr=stderr, warnings=seen)


def _rows(out: Path) -> list[dict]:
    with open(out / "results.csv", newline="") as f:
        return list(csv.DictReader(f))


def _copy(run, tmp_path) -> Path:
    dst = tmp_path / "copy"
    shutil.copytree(run["out"], dst)
    return dst


def test_results_csv_one_row_per_grasp(run, world):
    assert run["code"] == 0, run["stderr"]
    with open(run["out"] / "results.csv", newline="") as f:
        assert next(csv.reader(f)) == COLUMNS
    rows = _rows(run["out"])
    assert [r["source"] for r in rows] == [world["files"][k] for k in GRASPS]  # the file paths
    for r, (name, (obj, scale, _, ok, cause)) in zip(rows, GRASPS.items()):
        assert r["index"] == "0" and float(r["obj_scale"]) == scale, name
        assert r["obj_path"] == world["objects"][obj], name  # block resolved by --object-root
        assert (r["success"], r["cause"]) == (str(ok), cause), name
        assert r["derived"] == "False" and r["diverged"] == "False"
        passed = [r[f"passed_{d}"] == "True" for d in DIRS]
        assert all(passed) == ok
        if ok:  # both seeds held; the object barely moved
            assert float(r["robust_rate"]) == 1.0 and float(r["robust_low"]) > 0
            assert max(float(r[f"displacement_{d}"]) for d in DIRS) < 0.005
            assert int(r["links"]) == int(r["squeeze_links"]) == 2
    pen = rows[1]
    assert float(pen["start_penetration"]) == pytest.approx(0.02, abs=1e-6)
    assert float(pen["grasp_penetration"]) > 0.01
    assert float(rows[0]["grasp_distance"]) == pytest.approx(0.01)  # nothing within 1 cm


def test_summary_json(run, world):
    s = json.loads((run["out"] / "summary.json").read_text())
    for key in ("config", "versions", "device", "wall_time_s", "grasps_per_s", "n",
                "success_rate", "ci_low", "ci_high", "objects", "causes", "pose_check"):
        assert key in s, key
    assert s["config"]["hand"] == world["hand"] and s["config"]["grasps"] == world["grasps"]
    assert s["config"]["seeds"] == 2 and s["config"]["impl"] == "c"
    assert (s["config"]["friction"], s["config"]["torsional_friction"]) == (0.6, 0.02)
    assert {"mjxgrasp", "mujoco", "mujoco-mjx", "jax"} <= set(s["versions"])
    assert "MuJoCo C" in s["device"] and s["wall_time_s"] > 0 and s["grasps_per_s"] > 0
    lo, hi = wilson_interval(2, 6)
    assert (s["n"], s["successes"]) == (6, 2)
    assert s["success_rate"] == pytest.approx(2 / 6)
    assert (s["ci_low"], s["ci_high"]) == pytest.approx((lo, hi))
    cube, block = s["objects"][world["objects"]["cube"]], s["objects"][world["objects"]["block"]]
    assert list(s["objects"]) == [world["objects"]["block"], world["objects"]["cube"]]
    assert (cube["n"], cube["success_rate"]) == (4, 0.5)
    assert (cube["ci_low"], cube["ci_high"]) == pytest.approx(wilson_interval(2, 4))
    assert (block["n"], block["successes"], block["ci_low"]) == (2, 0, 0.0)
    assert set(cube["scales"]) == {"0.04", "0.05"} and list(block["scales"]) == ["0.04"]
    for scale in cube["scales"].values():
        assert (scale["n"], scale["success_rate"]) == (2, 0.5)
        assert (scale["ci_low"], scale["ci_high"]) == pytest.approx(wilson_interval(1, 2))
    assert s["causes"] == {"no_contact": 2, "penetration": 2}
    # the away and penetrating grasps miss the object; the block's chunk (all missing) warned
    check = s["pose_check"]
    assert check["n_missing"] == 4 and check["share"] == pytest.approx(4 / 6)
    assert "root offset" in check["warning"]
    assert any("root offset" in str(w.message) for w in run["warnings"])  # shown as well


def test_figures_and_the_printed_table(run):
    figs = run["out"] / "figures"
    for name in ("success_per_object.png", "motion_histograms.png"):
        assert (figs / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    strips = [figs / "phases_held.png", figs / "phases_dropped.png"]
    if all(p.exists() for p in strips):  # OpenGL (EGL, OSMesa) here
        assert "2 phase strips" in run["stderr"]
    else:  # none: skipped with the sweep's kind of warning
        assert not any(p.exists() for p in strips)
        assert any(issubclass(w.category, RuntimeWarning) and "no phase pictures" in
                   str(w.message) for w in run["warnings"])
    table = run["stdout"]
    assert "all" in table and "33.3%" in table and "cube" in table and "block" in table
    assert "top causes: no_contact 2, penetration 2" in table
    assert "6 grasps in" in table


def test_strips_are_skipped_with_a_warning_without_opengl(run, world, tmp_path, monkeypatch):
    out = _copy(run, tmp_path)
    for p in (out / "figures").glob("phases_*.png"):
        p.unlink()

    def no_gl(width, height):
        raise offscreen.RenderError("no OpenGL context (test)")

    monkeypatch.setattr(offscreen, "gl_context", no_gl)
    meta = json.loads((out / "chunks" / "meta.json").read_text())
    grasps = read_grasps(world["grasps"], object_root=world["root"])
    with pytest.warns(RuntimeWarning, match="no phase pictures.*no OpenGL"):
        summary = study_poses.finish_folder(out, grasps, world["hand"],
                                            PoseConfig(seeds=2, multiccd=True),
                                            meta, say=lambda *a: None)
    assert not list((out / "figures").glob("phases_*.png"))
    assert (out / "figures" / "success_per_object.png").exists() and summary["n"] == 6


def test_resume_fills_in_deleted_rows_and_leaves_the_others(run, world, tmp_path):
    out = _copy(run, tmp_path)
    chunk = out / "chunks" / "chunk_00000.csv"  # the one chunk: every grasp, as results.csv
    lines = chunk.read_text().splitlines(keepends=True)
    assert lines == (out / "results.csv").read_text().splitlines(keepends=True)
    # rows 3 and 4 (the cube at scale 0.04) go; the rest stays as it was
    kept, gone = lines[:3] + lines[5:], lines[3:5]
    chunk.write_text("".join(kept))
    code, _, stderr, _ = _main(_argv(world, out, "--seeds", "2", "--resume", "--no-render"))
    assert code == 0, stderr
    assert "4 already saved, 2 to evaluate" in stderr
    now = (out / "results.csv").read_text().splitlines(keepends=True)
    assert now[:5] == kept and sorted(now[5:]) == sorted(gone)  # the same values again
    runs = json.loads((out / "sweep_runs.json").read_text())
    assert len(runs) == 2 and runs[-1]["sim_rollouts"] == 2 and runs[-1]["completed"]
    s = json.loads((out / "summary.json").read_text())
    assert (s["n"], s["successes"], s["sessions"]) == (6, 2, 2)


def test_resume_drops_a_line_cut_short(run, world, tmp_path):
    out = _copy(run, tmp_path)
    # the former layout: the fingerprint in config.json, results.csv appended to, no chunks
    (out / "chunks" / "meta.json").rename(out / "config.json")
    shutil.rmtree(out / "chunks")
    text = (out / "results.csv").read_text()
    lines = text.splitlines(keepends=True)
    # the cube at 0.05: its first row gone, the second cut mid-line as a crash would leave it
    cut = "".join(lines[:5]) + lines[6][:40]
    (out / "results.csv").write_text(cut)
    code, _, stderr, _ = _main(_argv(world, out, "--seeds", "2", "--resume", "--no-render"))
    assert code == 0, stderr
    assert (out / "results.csv").read_text() == text  # whole again, in the same order


def test_a_former_folder_of_other_columns_is_refused_saying_what_to_do(run, world, tmp_path,
                                                                       capsys):
    out = _copy(run, tmp_path)
    (out / "chunks" / "meta.json").rename(out / "config.json")
    shutil.rmtree(out / "chunks")
    text = (out / "results.csv").read_text()
    (out / "results.csv").write_text(text.replace("passed_nx", "passed_-x", 1))
    code = main(_argv(world, out, "--seeds", "2", "--resume", "--no-render"))
    err = capsys.readouterr().err
    assert code == 2 and "columns" in err and "another folder (--out)" in err, err


def test_resume_with_another_config_is_refused(run, world, tmp_path, capsys):
    out = _copy(run, tmp_path)
    before = (out / "results.csv").read_text()
    with pytest.raises(ResumeError, match=r"config\.seeds.*saved 2, now 3"):
        study_poses.evaluate_folder(world["grasps"], world["hand"],
                                    PoseConfig(seeds=3, multiccd=True), out,
                                    object_root=world["root"], resume=True, say=lambda *a: None)
    code = main(_argv(world, out, "--seeds", "2", "--mass", "0.2", "--resume"))
    err = capsys.readouterr().err
    assert code == 2 and "config.object_mass" in err and "seeds" not in err.split("differ")[1]
    # the contact model is part of the settings (recorded resolved: saved true, now false)
    assert json.loads((out / "summary.json").read_text())["config"]["multiccd"] is True
    code = main(_argv(world, out, "--seeds", "2", "--multiccd", "off", "--resume"))
    assert code == 2 and "config.multiccd: saved True, now False" in capsys.readouterr().err
    assert (out / "results.csv").read_text() == before
    # how worlds are stepped changes no result: threads and batch sizes do not count
    code, _, stderr, _ = _main(_argv(world, out, "--seeds", "2", "--c-threads", "1",
                                     "--batch-size", "8", "--resume", "--no-render"))
    assert code == 0 and "6 already saved, 0 to evaluate" in stderr, stderr
    assert (out / "results.csv").read_text() == before


def test_a_folder_with_results_needs_resume(run, world, capsys):
    with pytest.raises(SystemExit) as e:
        main(_argv(world, run["out"], "--seeds", "2"))
    assert e.value.code == 2 and "--out" in capsys.readouterr().err


def test_an_interrupted_run_keeps_its_chunks(world, tmp_path, monkeypatch):
    calls = []
    real = study_poses.evaluate_poses

    def second_interrupts(*a, **kw):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt("test")
        return real(*a, **kw)

    monkeypatch.setattr(study_poses, "evaluate_poses", second_interrupts)
    out = tmp_path / "cut"
    # chunks of 2: the first holds the block's two grasps (chunks follow the groups' order)
    code, _, stderr, _ = _main(_argv(world, out, "--seeds", "2", "--no-render",
                                     "--chunk-size", "2"))
    assert code == 130 and "--resume" in stderr and "To finish it:" in stderr
    assert [r["source"] for r in _rows(out)] == [world["files"]["block/0.npy"],
                                                 world["files"]["block/1.npy"]]
    assert not (out / "summary.json").exists()


@pytest.mark.parametrize("more, option", [
    (["--seeds", "0"], "--seeds"),
    (["--mass", "-1"], "--mass"),
    (["--friction", "-1"], "--friction"),
    (["--friction", "11"], "--friction"),
    (["--torsional-friction", "-1"], "--torsional-friction"),
    (["--root-offset", "0", "0", "0", "0", "0", "0", "0"], "--root-offset"),
    (["--c-threads", "-1"], "--c-threads"),
    (["--batch-size", "0"], "--batch-size"),
    (["--chunk-size", "0"], "--chunk-size"),
    (["--protocol", "push"], "--protocol"),
    (["--impl", "gpu"], "--impl"),
    (["--hand", "/no/such/hand.xml"], "--hand"),
    (["--object-root", "/no/such/folder"], "--object-root"),
])
def test_bad_arguments_are_argparse_errors(world, tmp_path, capsys, more, option):
    out = tmp_path / "never"
    with pytest.raises(SystemExit) as e:
        main(_argv(world, out) + more)
    err = capsys.readouterr().err
    assert e.value.code == 2 and option in err, err
    assert not out.exists()


def test_resume_needs_out_and_grasps_must_exist(world, capsys):
    with pytest.raises(SystemExit) as e:
        main([world["grasps"], "--hand", world["hand"], "--resume"])
    assert e.value.code == 2 and "--resume needs --out" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        main(["/no/such/grasps", "--hand", world["hand"]])
    assert e.value.code == 2 and "GRASPS" in capsys.readouterr().err


def test_chunks_span_groups_in_the_groups_order():
    g = read_grasps(EXAMPLE, object_root=ROOT)
    parts = study_poses.chunks(g, 4)
    assert [len(c) for c in parts] == [4, 4, 1]
    assert np.array_equal(np.concatenate(parts), np.concatenate(groups(g)))
    assert len({g.obj_path[i] for i in parts[0]}) == 2  # one call, two objects
