"""impl c's one pool on the pose path (sim/c_pose_pool.py): every world of every (object, scale)
group on one pool of threads or of worker processes gives the same bits as the groups run one
by one (CEngine.run_poses each), and a worker imports MuJoCo and numpy, not JAX. Two cube objects
(one at two scales: three groups), held, marginal and missing grasps of the test gripper.
MuJoCo C only, no JAX."""

import dataclasses
import warnings

import numpy as np
import pytest
from pose_fixtures import GRIPPER, grasp_set, write_cube

import mjxgrasp as mg
from mjxgrasp.batch.poses import _start_group, prepare, scene_of
from mjxgrasp.grasp.poses import concat
from mjxgrasp.metrics import fc
from mjxgrasp.sim import c_pose_pool
from mjxgrasp.batch.engines.c import CEngine

CFG = mg.PoseConfig(seeds=2, multiccd=True)  # the pads' face contacts (test_poses.py)
FIELDS = ("checks", "diverged", "ran", "approach_qpos", "approach_qvel")


@pytest.fixture(scope="module")
def started(tmp_path_factory):
    d = tmp_path_factory.mktemp("pool")
    (d / "gripper.xml").write_text(GRIPPER)
    hand = str(d / "gripper.xml")
    out = []
    for name, scale in (("cube", 0.04), ("block", 0.04), ("block", 0.045)):
        obj = d / name
        if not obj.exists():
            write_cube(obj)
        g = grasp_set(str(obj), ["held", "away", "held", "held"], scale=scale)
        shift = np.zeros((4, 9))
        shift[2:, 0] = [0.012, -0.024]  # roots moved along the pads: marginal and slipping
        g = dataclasses.replace(g, **{k: getattr(g, k) + shift
                                      for k in ("pregrasp", "grasp", "squeeze")})
        scene = scene_of(hand, str(obj), scale, CFG)
        out.append(dict(_start_group(scene, prepare(g, scene), CFG), hand=hand))
    return out


def _same(a, b):
    for k in FIELDS:
        x, y = getattr(a, k), getattr(b, k)
        assert x.shape == y.shape and np.array_equal(x, y), k
    assert a.steps == b.steps


# processes: worker processes that import MuJoCo and a model pickle each (slow: 11 s of start)
@pytest.mark.parametrize("processes", [False, pytest.param(True, marks=pytest.mark.slow)])
def test_one_pool_gives_the_per_group_bits(started, processes):
    limits = (CFG.max_translation, CFG.max_rotation)
    holds = lambda r, p: bool(fc.holds(r, p, *limits))  # noqa: E731
    for all_directions in (True, False):
        one = CEngine(threads=1, all_directions=all_directions)
        alone = [one.run_poses(r["scene"], r["sub"], holds) for r in started]
        pool = CEngine(threads=2, all_directions=all_directions, processes=processes)
        together = pool.run_groups([(r["scene"], r["sub"]) for r in started], limits)
        for a, b in zip(alone, together):
            _same(a, b)
    assert sum(int(t.ran.all(axis=1).sum()) for t in alone) < sum(len(r["run"]) for r in started)
    held = [fc.judge(r["sub"].qpos[:, r["scene"].obj_qpos:r["scene"].obj_qpos + 7],
                     t.checks, t.diverged, *limits, t.ran).passed.all(axis=1)
            for r, t in zip(started, together)]
    assert 0 < np.concatenate(held).sum() < len(np.concatenate(held))  # both verdicts occur


def test_a_worker_imports_no_jax():
    w = c_pose_pool.Worker((0.05, 15.0))
    try:
        mods = w.call(("modules",))
        with pytest.raises(c_pose_pool.WorkerError, match="unknown message"):
            w.call(("nonsense",))
    finally:
        w.close()
    assert "mujoco" in mods and "mjxgrasp.sim.c_worlds" in mods
    assert not [m for m in mods if m == "jax" or m.startswith(("jax.", "jaxlib"))]
    assert "mjxgrasp.batch" not in mods and w.proc.returncode == 0


def test_config_and_command_line():
    from mjxgrasp.errors import ConfigError
    from mjxgrasp.study import poses_cli

    with pytest.raises(ConfigError, match="processes"):
        mg.PoseConfig(c_processes=1)
    p = poses_cli.build_parser()
    assert poses_cli.pose_config(p, p.parse_args(["g", "--hand", "h", "--c-processes"])).c_processes
    assert CEngine.of(mg.PoseConfig(c_processes=True, c_threads=3)).device(None) == \
        "CPU (MuJoCo C, 3 processes)"


@pytest.mark.slow  # evaluate_poses's Q1 program compiles once (JAX)
def test_evaluate_poses_with_processes_gives_the_threads_results(started):
    g = concat([r["g"] for r in started])
    hand = started[0]["hand"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # most of these grasps miss on purpose
        a = mg.evaluate_poses(g, hand, dataclasses.replace(CFG, c_threads=2))
        b = mg.evaluate_poses(g, hand, dataclasses.replace(CFG, c_threads=2, c_processes=True))
    assert a.success.tolist() == b.success.tolist() and a.cause.tolist() == b.cause.tolist()
    assert np.array_equal(a.displacement, b.displacement, equal_nan=True)
    assert np.array_equal(a.seed_success, b.seed_success) and 0 < a.success.sum() < len(a)
