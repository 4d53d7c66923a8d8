"""python -m mjxgrasp.sweep: size parsing, CLI errors, and the CLI end to end with resume.

Every simulating test uses ONE configuration (protocol lift, trajectories on, batch size 4, the
default phase lengths) so evaluate_grasp compiles once per pytest session (~2-3 min on a 2-core
CPU); the parsing and error tests simulate nothing, and the resume tests run the CLI on the fake
rollout of tests/fakes.py.
"""

import dataclasses
import json
import math
import os
import signal
import time

import numpy as np
import pytest
from plots_check import check_png

from mjxgrasp.report.columns import finger_array
from mjxgrasp.constants import CRACKER_BOX_SIZE
from mjxgrasp.hands.dexhand import FINGERS
from mjxgrasp.batch.result import GraspResult
from mjxgrasp.report.results import read_results, read_trajectories
from mjxgrasp.config import GraspConfig
from mjxgrasp.model.sizespec import parse_grid, parse_size, parse_sizes
from mjxgrasp.study.cli import PRESETS, build_parser, resolve
from mjxgrasp.sweep import _resume_command, main, run_study, sigterm_as_interrupt

# ----------------------------------------------------------------------------- parsing (no simulation)


def test_grid_spec_one_axis():
    s = parse_grid("grid:x=0.04:0.10:4,y=0.158,z=0.21")
    np.testing.assert_allclose(s, [[0.04, 0.158, 0.21], [0.06, 0.158, 0.21],
                                   [0.08, 0.158, 0.21], [0.10, 0.158, 0.21]], atol=1e-12)
    assert s.dtype == np.float64


def test_grid_spec_defaults_to_cracker_box_and_lists():
    s = parse_grid("grid:x=0.05/0.07")
    np.testing.assert_allclose(s, [[0.05, *CRACKER_BOX_SIZE[1:]], [0.07, *CRACKER_BOX_SIZE[1:]]])


def test_grid_spec_two_axes_x_major():
    s = parse_grid("grid:x=0.04:0.06:3, y=0.1:0.2:2")
    assert s.shape == (6, 3)
    np.testing.assert_allclose(s[:, 0], [0.04, 0.04, 0.05, 0.05, 0.06, 0.06])
    np.testing.assert_allclose(s[:, 1], [0.1, 0.2] * 3)
    np.testing.assert_allclose(s[:, 2], CRACKER_BOX_SIZE[2])
    # the robustness preset's grid holds the cracker box
    r = parse_sizes(PRESETS["robustness"]["sizes"])
    assert r.shape == (50, 3)
    assert np.any(np.all(np.isclose(r, CRACKER_BOX_SIZE), axis=1))


def test_size_list_parsing_and_dedup():
    s = parse_sizes("0.06,0.158,0.21 cracker 0.05,0.1,0.2 grid:x=0.05/0.06,y=0.1,z=0.2")
    np.testing.assert_allclose(s, [CRACKER_BOX_SIZE, [0.05, 0.1, 0.2], [0.06, 0.1, 0.2]])
    np.testing.assert_array_equal(parse_size("0.06,0.158,0.21"), [0.06, 0.158, 0.21])


@pytest.mark.parametrize("spec", [
    "0.06,0.158", "0.06,0.158,0.21,0.1", "a,b,c", "0.5,0.1,0.1", "0.001,0.1,0.1", "nan,0.1,0.1",
    "-0.06,0.158,0.21", "inf,0.1,0.1",
])
def test_bad_sizes(spec):
    with pytest.raises(ValueError):
        parse_sizes(spec)


@pytest.mark.parametrize("spec", [
    "grid:", "grid:w=0.1", "grid:x", "grid:x=0.1:0.2", "grid:x=0.1:0.2:0", "grid:x=0.1:0.2:x",
    "grid:x=0.1,x=0.2", "grid:x=0.1:0.5:3", "grid:x=0.1:0.2:1", "grid:x=0.1/foo", "grid:x=0.1;y=0.1",
])
def test_bad_grid_specs(spec):
    with pytest.raises(ValueError):
        parse_grid(spec)


@pytest.mark.parametrize("argv, option", [
    (["--seeds", "0"], "--seeds"),
    (["--seeds", "two"], "--seeds"),
    (["--batch-size", "-1"], "--batch-size"),
    (["--sizes", "1,1,1"], "--sizes"),
    (["--sizes", "grid:q=0.1"], "--sizes"),
    (["--protocol", "shake"], "--protocol"),
    (["--impl", "torch"], "--impl"),
    (["--preset", "huge"], "--preset"),
    (["--friction", "-0.5"], "--friction"),
    (["--mass", "0"], "--mass"),
    (["--mass", "nan"], "--mass"),
    (["--first-seed", "-3"], "--first-seed"),
    (["--resume"], "--resume"),
])
def test_bad_cli_input_is_an_argparse_error(argv, option, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    assert option in capsys.readouterr().err


def test_help_explains_every_option(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0
    text = capsys.readouterr().out
    for opt in ("--preset", "--sizes", "--seeds", "--protocol", "--impl", "--batch-size", "--out",
                "--resume", "--friction", "--mass", "--no-trajectory", "grid:", *PRESETS):
        assert opt in text, opt
    assert "--max-chunks" not in text  # hidden, for tests


def test_presets_resolve():
    p = build_parser()
    quick = resolve(p.parse_args([]))
    assert quick["cfg"].protocol == "lift" and quick["cfg"].record_trajectory
    assert np.any(np.all(np.isclose(quick["sizes"], CRACKER_BOX_SIZE), axis=1))
    assert 2 <= len(quick["sizes"]) <= 3 and len(quick["seeds"]) * len(quick["sizes"]) <= 16
    assert quick["out"].parent.name == "results"
    paper = resolve(p.parse_args(["--preset", "paper"]))
    assert paper["cfg"].protocol == "paper" and paper["cfg"].record_trajectory
    np.testing.assert_allclose(paper["sizes"], [CRACKER_BOX_SIZE])
    assert len(paper["seeds"]) >= 100
    rob = resolve(p.parse_args(["--preset", "robustness", "--seeds", "3", "--friction", "0.5",
                                "--mass", "0.2", "--first-seed", "10", "--protocol", "paper"]))
    assert not rob["cfg"].record_trajectory
    assert rob["cfg"].friction == 0.5 and rob["cfg"].object_mass == 0.2
    assert rob["cfg"].protocol == "paper"
    np.testing.assert_array_equal(rob["seeds"], [10, 11, 12])
    assert len(np.unique(rob["sizes"][:, 0])) > 1 and len(np.unique(rob["sizes"][:, 1])) > 1
    q = resolve(p.parse_args(["--no-trajectory", "--sizes", "cracker", "grid:x=0.05/0.06"]))
    assert not q["cfg"].record_trajectory and len(q["sizes"]) == 2
    assert quick["cfg"].grasp_strategy == "thumb_over"
    opp = resolve(p.parse_args(["--strategy", "opposition", "--mujoco-friction"]))
    assert opp["cfg"].grasp_strategy == "opposition" and opp["cfg"].torsional_friction == 0.005
    with pytest.raises(SystemExit):
        p.parse_args(["--strategy", "pinch"])
    assert not quick["cfg"].c_processes
    procs = resolve(p.parse_args(["--impl", "c", "--c-processes", "--c-threads", "3"]))
    assert procs["cfg"].c_processes and procs["cfg"].c_threads == 3


def test_resume_command():
    cmd = _resume_command(["--seeds", "2", "--out", "x", "--max-chunks", "1"], "runs/a")
    assert cmd == "python -m mjxgrasp.sweep --seeds 2 --out runs/a --resume"


def test_sigterm_becomes_keyboard_interrupt():
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt):
        with sigterm_as_interrupt():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)
    assert signal.getsignal(signal.SIGTERM) is before


@pytest.mark.parametrize("kw, word", [
    (dict(batch_size=0), "batch_size"), (dict(seeds=0), "seeds"),
    (dict(sizes=[[0.5, 0.1, 0.1]]), "sizes"), (dict(cfg="lift"), "cfg"),
])
def test_run_study_rejects_bad_arguments_before_writing(tmp_path, kw, word):
    args = dict(sizes=[CRACKER_BOX_SIZE], seeds=2, cfg=GraspConfig(), batch_size=2) | kw
    with pytest.raises(ValueError, match=word):
        run_study(out=tmp_path / "x", progress=False, **args)
    assert not (tmp_path / "x").exists()


def test_warp_without_warp_lang_is_refused_early(tmp_path, monkeypatch, capsys):
    """Where MJX cannot use warp-lang, impl warp fails before anything is written."""
    import mjxgrasp.sim.warp_backend as wb

    monkeypatch.setattr(wb, "warp_available", lambda: False)
    with pytest.raises(SystemExit) as e:
        main(["--impl", "warp", "--out", str(tmp_path / "cli")])
    assert e.value.code == 2 and "--impl" in capsys.readouterr().err
    with pytest.raises(ValueError, match="warp-lang"):
        run_study(sizes=[CRACKER_BOX_SIZE], seeds=2, cfg=GraspConfig(impl="warp"), batch_size=2,
                  out=tmp_path / "lib", progress=False)
    assert not (tmp_path / "cli").exists() and not (tmp_path / "lib").exists()


# ----------------------------------------------------------------------------- end to end (one config)

SIZES = ((0.05, 0.158, 0.21), CRACKER_BOX_SIZE)
N_SEEDS = 2
CLI = ["--sizes", *(",".join(map(str, s)) for s in SIZES), "--seeds", str(N_SEEDS),
       "--batch-size", "4", "--protocol", "lift", "--trajectory"]  # one CPU call of 8 worlds
SCALARS = ("success", "ik_converged", "ik_residual", "contact_count", "contact_spread",
           "normal_sum_norm", "grasp_valid", "perturbation_passed", "max_displacement",
           "lift_passed", "diverged")
PER_FINGER = ("reach_success", "fingertip_error", "total_movement", "movement_efficiency")


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    """The CLI end to end, pictures included; render.render_rollouts (which records rollouts
    anew) is counted: the study's own recording should serve every picture."""
    import mjxgrasp.viz.render

    calls = []
    real = mjxgrasp.viz.render.render_rollouts
    mp = pytest.MonkeyPatch()
    mp.setattr(mjxgrasp.viz.render, "render_rollouts", lambda *a, **k: calls.append(a) or real(*a, **k))
    out = tmp_path_factory.mktemp("sweep") / "full"
    assert main([*CLI, "--out", str(out)]) == 0
    mp.undo()
    (out.parent / "rerecorded.json").write_text(json.dumps(len(calls)))
    return out


@pytest.fixture(scope="module")
def fake_runs(tmp_path_factory):
    """The same CLI study on the fake rollout (tests/fakes.py: the resume logic is what these
    tests test, not the physics): once uninterrupted, once stopped after its first chunk (as on
    Ctrl-C) and resumed. Returns (full, resumed, chunks after the interrupt, their rows)."""
    from fakes import fake_evaluate

    from mjxgrasp.study import run as study

    mp = pytest.MonkeyPatch()
    mp.setattr(study, "_evaluate", fake_evaluate)
    d = tmp_path_factory.mktemp("sweep")
    full, out = d / "full", d / "resumed"
    quiet = ["--no-progress", "--no-render", "--batch-size", "2"]  # two chunks to stop between
    assert main([*CLI, "--out", str(full), *quiet]) == 0
    assert main([*CLI, "--out", str(out), "--max-chunks", "1", *quiet]) == 130
    chunks = sorted(p.name for p in (out / "chunks").glob("chunk_*.csv"))
    partial = read_results(out / "chunks" / chunks[0]) if chunks else None
    assert not (out / "results.csv").exists()
    assert main([*CLI, "--out", str(out), "--resume", *quiet]) == 0
    yield full, out, chunks, partial
    mp.undo()


def test_results_csv(full_run):
    rows = read_results(full_run)
    n = len(SIZES) * N_SEEDS
    assert len(rows["seed"]) == n
    got = {(round(x, 9), round(y, 9), round(z, 9), int(s))
           for x, y, z, s in zip(rows["size_x"], rows["size_y"], rows["size_z"], rows["seed"])}
    assert got == {(*np.round(s, 9), k) for s in SIZES for k in range(N_SEEDS)}
    for c in SCALARS:
        assert c in rows, c
    for f in PER_FINGER:
        assert finger_array(rows, f) is not None, f
    for f in FINGERS:
        for ax in "xyz":
            assert f"fingertip_error_xyz_{f}_{ax}" in rows
    # every GraspResult field but the trajectory is a column, as itself or per finger
    # (overflow and the peaks exist under impl="warp" only: None here)
    for field in dataclasses.fields(GraspResult):
        if field.name not in ("trajectory", "overflow", "peak_contacts", "peak_rows"):
            assert any(c == field.name or c.startswith(field.name + "_") for c in rows), field.name
    assert rows["success"].dtype == bool and rows["contact_count"].dtype == np.int64
    np.testing.assert_array_equal(rows["verdict_margin"] >= 0, rows["success"])
    assert np.all(np.isfinite(rows["ik_residual"]))
    traj = read_trajectories(full_run)
    assert traj["trajectory"].shape[0] == n and traj["trajectory"].shape[2:] == (5, 3)


def test_summary_json(full_run):
    summary = json.loads((full_run / "summary.json").read_text())
    for key in ("config", "versions", "device", "wall_time_s", "rollouts_per_s", "sizes",
                "rollouts_per_s_note"):
        assert key in summary, key
    assert set(summary["versions"]) >= {"mjxgrasp", "mujoco", "mujoco-mjx", "jax"}
    assert all(summary["versions"][k] for k in ("mjxgrasp", "mujoco", "mujoco-mjx", "jax"))
    assert "cpu" in summary["device"].lower()
    assert summary["config"]["protocol"] == "lift" and summary["config"]["record_trajectory"]
    assert summary["wall_time_s"] > 0 and summary["rollouts_per_s"] > 0
    assert math.isfinite(summary["rollouts_per_s"])
    assert summary["compile_time_s"] >= 0 and summary["simulation_time_s"] > 0
    rows = read_results(full_run)
    assert len(summary["sizes"]) == len(SIZES)
    for e in summary["sizes"]:
        assert e["n"] == N_SEEDS
        assert 0 <= e["ci_low"] <= e["success_rate"] <= e["ci_high"] <= 1
        sel = np.isclose(rows["size_x"], e["size"][0]) & np.isclose(rows["size_y"], e["size"][1])
        assert e["success_rate"] == pytest.approx(rows["success"][sel].mean())
        assert "failures" in e and "means" in e
    assert "Table I" in (full_run / "table1.md").read_text()


def test_figures_are_pngs(full_run):
    names = {p.name for p in (full_run / "figures").glob("*.png")}
    assert names >= {"per_finger_metrics.png", "trajectories.png", "errors.png",
                     "success_vs_size.png"}
    for name in names:
        check_png(full_run / "figures" / name)


def test_phase_pictures(full_run):
    """One strip per size and outcome that occurred (mjxgrasp.viz.render.render_study)."""
    from mjxgrasp.viz.render import size_tag

    rows = read_results(full_run)
    want = set()
    for s in SIZES:
        sel = np.isclose(rows["size_x"], s[0])
        for outcome, ok in (("success", True), ("failure", False)):
            if np.any(rows["success"][sel] == ok):
                want.add(f"phases_{size_tag(s)}_{outcome}.png")
    got = {p.name for p in (full_run / "figures").glob("phases_*.png")}
    assert got == want and want
    # the pictures replayed the study's own recordings: nothing was recorded (compiled) again
    assert json.loads((full_run.parent / "rerecorded.json").read_text()) == 0
    for name in got:
        assert (full_run / "figures" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_engine_check_in_summary(full_run):
    """The sweep replays its pictures' rollouts (and the most fragile others, up to one
    recording batch of 8) in MuJoCo C and writes the verdict agreement into summary.json."""
    summary = json.loads((full_run / "summary.json").read_text())
    check = summary["engine_check"]
    assert check["n"] == len(SIZES) * N_SEEDS  # 4 rollouts: all fit the one batch
    assert check["agreement"] == 1.0 and check["disagreeing"] == []
    assert check["max_object_deviation_m"] < 0.005
    assert (check["mjx_only_held"], check["c_only_held"], check["bias_p_value"]) == (0, 0, 1.0)
    assert summary["fragile"]["n"] == check["fragile"] >= 0
    rows = read_results(full_run)
    assert rows["fragile"].dtype == bool
    assert np.all((rows["verdict_margin"] >= 0) == rows["success"])


def test_rendering_failure_only_warns(tmp_path, monkeypatch):
    import mjxgrasp.viz.render
    from mjxgrasp.viz.offscreen import RenderError
    from mjxgrasp.study.finish import _render_pictures

    def no_gl(*a, **k):
        raise RenderError("no OpenGL context")

    monkeypatch.setattr(mjxgrasp.viz.render, "render_study", no_gl)
    with pytest.warns(RuntimeWarning, match="no phase pictures"):
        _render_pictures(tmp_path, {}, GraspConfig(), None)


def test_resume_gives_the_uninterrupted_rows(fake_runs):
    full_run, out, chunks_after_interrupt, partial = fake_runs
    assert len(chunks_after_interrupt) == 1 and len(partial["seed"]) == 2
    assert len(list((out / "chunks").glob("chunk_*.csv"))) == 2  # only the missing pairs ran
    assert (out / "results.csv").read_text() == (full_run / "results.csv").read_text()
    rows = read_results(out)
    keys = list(zip(rows["size_x"], rows["size_y"], rows["size_z"], rows["seed"]))
    assert len(keys) == len(set(keys)) == len(SIZES) * N_SEEDS
    a = json.loads((full_run / "summary.json").read_text())
    b = json.loads((out / "summary.json").read_text())
    assert a["sizes"] == b["sizes"] and a["overall"] == b["overall"]
    assert b["sessions"] == 2
    np.testing.assert_array_equal(read_trajectories(out)["trajectory"],
                                  read_trajectories(full_run)["trajectory"])


def test_existing_folder_needs_resume(full_run, capsys):
    with pytest.raises(SystemExit) as e:
        main([*CLI, "--out", str(full_run)])
    assert e.value.code == 2 and "--resume" in capsys.readouterr().err


def test_resume_refuses_other_settings(full_run, capsys):
    before = (full_run / "results.csv").read_text()
    assert main([*CLI, "--out", str(full_run), "--resume", "--friction", "0.5"]) == 2
    assert "settings differ" in capsys.readouterr().err
    assert (full_run / "results.csv").read_text() == before


def test_resume_of_a_finished_study_runs_nothing(full_run):
    before = (full_run / "results.csv").read_text()
    n_chunks = len(list((full_run / "chunks").glob("chunk_*.csv")))
    assert main([*CLI, "--out", str(full_run), "--resume", "--no-progress", "--no-render"]) == 0
    assert len(list((full_run / "chunks").glob("chunk_*.csv"))) == n_chunks
    assert (full_run / "results.csv").read_text() == before


def test_a_cylinder_study_names_its_shape_and_parameters(tmp_path, monkeypatch, capsys):
    """--object cylinder --sizes r=...,h=...: the sizes are the cylinders' extents, results.csv
    has radius and height columns, summary.json and the resume fingerprint name the shape (on
    the fake rollout: the bookkeeping is what this tests)."""
    from fakes import fake_evaluate

    from mjxgrasp.study import run as study

    monkeypatch.setattr(study, "_evaluate", fake_evaluate)
    out = tmp_path / "cyl"
    argv = ["--object", "cylinder", "--sizes", "r=0.03/0.035,h=0.12", "--seeds", "2",
            "--no-progress", "--no-render", "--no-engine-check", "--no-force-test",
            "--batch-size", "4", "--out", str(out)]
    assert main(argv) == 0
    rows = read_results(out / "results.csv")
    np.testing.assert_allclose(sorted(set(rows["radius"])), [0.03, 0.035])
    np.testing.assert_allclose(rows["height"], 0.12)
    np.testing.assert_allclose(rows["size_x"], 2 * rows["radius"])
    np.testing.assert_allclose(rows["size_y"], rows["size_x"])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["object"] == {"shape": "cylinder", "parameters": ["radius", "height"]}
    assert json.loads((out / "chunks" / "meta.json").read_text())["object"] == "cylinder"
    capsys.readouterr()
    assert main([*argv, "--object", "capsule", "--resume"]) == 2
    assert "['object']" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--object", "cylinder", "--sizes", "0.06,0.07,0.12", "--out", str(tmp_path / "b")])
    assert "x and y extents" in capsys.readouterr().err


def test_shape_size_specs():
    from mjxgrasp.model.objects import SHAPES
    from mjxgrasp.model.sizespec import parse_shape_sizes

    cyl = parse_shape_sizes("r=0.02:0.03:3,h=0.1/0.15", SHAPES["cylinder"])
    np.testing.assert_allclose(cyl[:, 0], [0.04, 0.04, 0.05, 0.05, 0.06, 0.06])  # radius slowest
    np.testing.assert_allclose(cyl[:, 2], [0.1, 0.15] * 3)
    np.testing.assert_allclose(parse_shape_sizes("radius=0.03", SHAPES["sphere"]), [[0.06] * 3])
    np.testing.assert_allclose(parse_shape_sizes("h=0.2", SHAPES["capsule"]), [[0.05, 0.05, 0.2]])
    for spec, shape, match in (("r=0.02,w=3", "cylinder", "parameters"),
                               ("r=0.05,h=0.05", "capsule", "at least"),
                               ("r=0.2", "sphere", "outside"), ("r=1:2:0", "sphere", "count")):
        with pytest.raises(ValueError, match=match):
            parse_shape_sizes(spec, SHAPES[shape])


def test_a_mesh_study_has_the_hulls_one_size(tmp_path, monkeypatch):
    from fakes import fake_evaluate

    from mjxgrasp.study import run as study
    from mjxgrasp.model.scene import load_scene

    monkeypatch.setattr(study, "_evaluate", fake_evaluate)
    out = tmp_path / "mug"
    assert main(["--object", "mug", "--scale", "0.9", "--seeds", "2", "--no-progress",
                 "--no-render", "--no-engine-check", "--batch-size", "2", "--out", str(out)]) == 0
    rows = read_results(out / "results.csv")
    size = load_scene(object="mug", scale=0.9).nominal_size
    np.testing.assert_allclose(np.stack([rows[c] for c in ("size_x", "size_y", "size_z")], 1),
                               np.tile(size, (2, 1)), atol=1e-9)
    np.testing.assert_allclose(rows["scale"], 0.9)
    assert json.loads((out / "chunks" / "meta.json").read_text())["object"] == "mesh:mug@0.9"
    assert json.loads((out / "summary.json").read_text())["object"]["shape"] == "mug"


@pytest.mark.slow  # a study per shipped shape, end to end
def test_the_shapes_preset_runs_a_study_per_object(tmp_path, monkeypatch):
    """--preset shapes: one results folder per shipped object (shapes at their preset sizes with
    their parameter columns, meshes at their own size), the opposition grasp, and shapes.json /
    shapes.md over all of them (on the fake rollout: the bookkeeping is what this tests)."""
    from fakes import fake_evaluate

    from mjxgrasp.sim.warp_backend import warp_available
    from mjxgrasp.study import run as study

    monkeypatch.setattr(study, "_evaluate", fake_evaluate)
    out = tmp_path / "shapes"
    assert main(["--preset", "shapes", "--seeds", "3", "--batch-size", "4", "--no-progress",
                 "--no-render", "--no-engine-check", "--out", str(out)]) == 0
    table = json.loads((out / "shapes.json").read_text())
    objects = set(PRESETS["shapes"]["objects"])
    ran = set(table["objects"])
    assert ran | set(table["skipped"]) == objects
    assert ("cylinder" in ran) == warp_available()  # MJX-JAX cannot collide it: warp or skip
    for name in ran:
        summary = json.loads((out / name / "summary.json").read_text())
        assert summary["config"]["grasp_strategy"] == "opposition"
        assert table["objects"][name]["n"] == 3 * len(summary["sizes"])
        assert table["objects"][name]["success_rate"] == pytest.approx(2 / 3)  # seeds 0, 1, 2
        assert (out / name / "figures" / "success_vs_size.png").exists()
    sphere = read_results(out / "sphere" / "results.csv")
    np.testing.assert_allclose(sorted(set(np.round(sphere["radius"], 6))),
                               [0.03, 0.035, 0.04, 0.045])
    entry = json.loads((out / "sphere" / "summary.json").read_text())["sizes"][0]
    assert entry["parameters"] == {"radius": pytest.approx(0.03)}
    assert "scale" in read_results(out / "mug" / "results.csv")
    assert "| mug |" in (out / "shapes.md").read_text()
    if "cylinder" in ran:
        cfg = json.loads((out / "cylinder" / "summary.json").read_text())["config"]
        assert cfg["impl"] == "warp"
    with pytest.raises(SystemExit):  # the preset sets the objects and sizes
        main(["--preset", "shapes", "--object", "sphere", "--out", str(tmp_path / "x")])


def test_a_four_finger_hand_study_names_its_hand_and_fingers(tmp_path, monkeypatch):
    """--hand fourfinger: the opposition grasp by default (the hand has no other), per-finger
    columns and figures with its four fingers, the hand in summary.json and the resume
    fingerprint; --merge reloads it (on the fake rollout: the bookkeeping is what this tests)."""
    from fakes import fake_evaluate

    from mjxgrasp.study import run as study

    def four_fingers(scene, sizes, seeds, cfg):  # the fake's (B, 5) fields cut to the hand's
        out = fake_evaluate(scene, sizes, seeds, cfg)
        return {k: v[:, :4] if v.ndim > 1 and v.shape[1] == 5 else
                (v[:, :, :4] if v.ndim == 4 else v) for k, v in out.items()}

    monkeypatch.setattr(study, "_evaluate", four_fingers)
    out = tmp_path / "four"
    argv = ["--hand", "fourfinger", "--seeds", "3", "--batch-size", "4", "--no-progress",
            "--no-render", "--no-engine-check", "--out", str(out)]
    assert main(argv) == 0
    rows = read_results(out / "results.csv")
    assert "fingertip_error_ring" in rows and "fingertip_error_pinky" not in rows
    summary = json.loads((out / "summary.json").read_text())
    assert summary["hand"] == "fourfinger"
    assert summary["config"]["grasp_strategy"] == "opposition"
    assert json.loads((out / "chunks" / "meta.json").read_text())["hand"] == "fourfinger"
    assert "| ring |" in (out / "table1.md").read_text()
    assert {p.name for p in (out / "figures").glob("*.png")} >= {"per_finger_metrics.png",
                                                                  "errors.png"}
    (out / "summary.json").unlink()
    assert main(["--merge", str(out)]) == 0
    assert json.loads((out / "summary.json").read_text())["hand"] == "fourfinger"
    assert main([*argv, "--hand", "dexhand", "--resume"]) == 2  # another hand's study
