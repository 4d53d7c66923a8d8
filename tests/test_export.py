"""--export-grasps (mjxgrasp.study.export): the sweep's grasps written as DexGraspBench files of
the hand as a floating hand, read back by read_grasps and judged by evaluate_poses.

The 16 worlds are the suite's shared "nominal" batch (tests/batches.py: the cracker box, seeds
0..15, the default thumb_over grasp), so exporting them plans through the plan stage that batch
compiled. The floating verdict is not the sweep's: the sweep holds the box by its closed-loop
grasp (fingers driven until they touch, up to max_overshoot past the squeeze) on the table,
lifts it under gravity and perturbs it, with the paper's contact model (friction 1.0, torsional
and rolling 0.1, condim 6); the floating test (DexGraspBench's fc protocol) starts from the
fixed pregrasp pose, servos to the fixed grasp and squeeze targets, switches gravity off and
pushes the object with 10 x its mass N along each of +-x, +-y, +-z, with friction 0.6 / 0.02
and condim 4 (no rolling friction). The thumb_over grasp holds by rolling friction (Q1 = 0 of
its contacts: docs/design.md), so the floating test lets it slip: on these 16 the sweep held
all 16 and the floating test none ("slip -x"), 0 of 16 verdicts the same (docs/poses.md has
two more sweeps, and the four-finger hand's opposition grasp, held in both).
"""

import mujoco
import numpy as np
import pytest

import mjxgrasp as mg
from mjxgrasp.model import floating, pieces
from mjxgrasp.model.options import add_export_option
from mjxgrasp.study import export

pytestmark = pytest.mark.xdist_group("default_rollout")


@pytest.fixture(scope="module")
def exported(batches, tmp_path_factory):
    b = batches("nominal")
    out = tmp_path_factory.mktemp("export")
    scene = mg.load_scene()
    files = export.export_grasps(out, scene, b["sizes"], b["cfg"], seeds=b["seeds"],
                                 success=b["res"]["success"])
    return dict(b, out=out, files=files, scene=scene)


def test_sixteen_worlds_read_back_as_sixteen_grasps(exported):
    g = mg.read_grasps(exported["out"])
    assert len(g) == 16 and not g.derived.any()
    assert g.grasp.shape == (16, 7 + 21) and np.allclose(g.obj_scale, 1.0)
    assert all(f.parent.parent.name == "box_60.0x158.0x210.0mm" for f in exported["files"])
    d = np.load(exported["files"][3], allow_pickle=True).item()
    assert d["seed"] == 3 and d["sweep_success"] == bool(exported["res"]["success"][3])
    assert d["drop_joints"] == ["wrist_x", "wrist_y", "wrist_z"]
    obj = pieces.load_object(g.obj_path[0])
    assert obj.info["mass"] == pytest.approx(0.411)


def test_floating_hand_puts_the_tips_where_the_sweep_planned_them(exported):
    """The floating hand's fingertips at the exported poses are the sweep scene's fingertips
    at the plan's wrist and joint angles (MuJoCo C kinematics, both models)."""
    scene, g = exported["scene"], mg.read_grasps(exported["out"])
    s = floating.compile_scene(str(export.hand_mjcf(scene.hand)),
                               pieces.load_object(g.obj_path[0]), 1.0,
                               drop_joints=scene.hand.wrist)
    assert s.joint_names == export.floating_joints(scene)
    m, d = s.mj_model, mujoco.MjData(s.mj_model)
    d.qpos[:7], d.qpos[s.hand_qpos] = g.grasp[0, :7], g.grasp[0, 7:]
    mujoco.mj_kinematics(m, d)
    tips = np.array([d.site_xpos[m.site(floating.PREFIX + t).id] for t in scene.hand.tips])
    sm, sd = scene.mj_model, mujoco.MjData(scene.mj_model)
    sd.qpos[:] = scene.home_qpos
    sd.qpos[scene.wrist_qpos] = g.grasp[0, :3]  # thumb_over: the root is the wrist, unturned
    names = export.floating_joints(scene)
    sd.qpos[[sm.jnt_qposadr[sm.joint(n).id] for n in names]] = g.grasp[0, 7:]
    mujoco.mj_kinematics(sm, sd)
    assert np.allclose(g.grasp[0, 3:7], [1, 0, 0, 0], atol=1e-9)
    assert np.allclose(tips, sd.site_xpos[scene.tip_site], atol=1e-9)
    # the plan's contacts: thumb on the +x face, the fingertips on the -x face, a pad off
    assert tips[0, 0] == pytest.approx(0.03 + scene.pad_radius[0], abs=1e-3)
    assert np.allclose(tips[1:, 0], -0.03 - scene.pad_radius[1:], atol=1e-3)


def test_export_study_reads_the_sweeps_results(exported, tmp_path):
    """export_study (the sweep's --export-grasps): one file per results.csv row, in its order,
    with its seed and verdict; relative obj_paths under object_root."""
    x, y, z = exported["sizes"][0]
    (tmp_path / "results.csv").write_text(
        f"size_x,size_y,size_z,seed,success\n{x},{y},{z},7,True\n{x},{y},{z},9,False\n")
    files = export.export_study(tmp_path, tmp_path / "g", exported["scene"], exported["cfg"],
                                object_root=tmp_path)
    ds = [np.load(f, allow_pickle=True).item() for f in files]
    assert [f.name for f in files] == ["0.npy", "1.npy"]
    assert [(d["seed"], d["sweep_success"]) for d in ds] == [(7, True), (9, False)]
    assert ds[0]["obj_path"] == "g/objects/box_60.0x158.0x210.0mm" and ds[0]["plan_usable"]
    g = mg.read_grasps(tmp_path / "g", object_root=tmp_path)
    assert np.allclose(g.grasp, mg.read_grasps(exported["out"]).grasp[:2])


@pytest.mark.slow
def test_evaluate_poses_judges_the_export(exported):
    scene, g = exported["scene"], mg.read_grasps(exported["out"])
    r = mg.evaluate_poses(g, str(export.hand_mjcf(scene.hand)),
                          mg.PoseConfig(impl="c", drop_joints=tuple(scene.hand.wrist),
                                        object_mass=0.411))
    assert r.success.shape == (16,)
    # the docstring's why: the sweep holds (test_evaluate allows one drop), the field's test not
    assert exported["res"]["success"].sum() >= 15 and not r.success.any()
    assert set(r.cause.tolist()) == {"slip -x"}


def test_export_option_on_sweep_and_search():
    from mjxgrasp.search import build_search_parser
    from mjxgrasp.study.cli import build_parser

    for p in (build_parser(), build_search_parser()):
        assert p.parse_args(["--export-grasps", "g"]).export_grasps.name == "g"
        assert p.parse_args([]).export_grasps is None
    import argparse
    p = argparse.ArgumentParser()
    add_export_option(p, what="x")
    assert "DexGraspBench" in p.format_help()


@pytest.mark.slow
def test_search_exports_its_best_grasp(exported, tmp_path):
    """python -m mjxgrasp.search --export-grasps (on the fake evaluator: the export plans the
    best grasp's params itself): one file, its root moved by the best's lateral offset."""
    import json

    from fakes import fake_search_evaluate

    from mjxgrasp import search as cli

    argv = ["--out", str(tmp_path / "s"), "--budget", "64", "--population", "4", "--seeds",
            "4", "--holdout", "8", "--no-progress", "--no-render",
            "--export-grasps", str(tmp_path / "g")]
    assert cli.main(argv, evaluate=fake_search_evaluate) == 0
    g = mg.read_grasps(tmp_path / "g")
    best = json.loads((tmp_path / "s" / "search.json").read_text())["best"]
    default = mg.read_grasps(exported["out"]).grasp[0]  # the same box, today's grasp
    assert len(g) == 1 and "sweep_success" not in np.load(g.source[0], allow_pickle=True).item()
    assert g.grasp[0, 1] - default[1] == pytest.approx(best["lateral"], abs=1e-5)
