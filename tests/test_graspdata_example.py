"""The shipped example grasp set (examples/graspdata/, written by examples/make_graspdata.py):
it loads with read_grasps as the README's first "Grasps you bring" command reads it, with the
counts and kinds the script says, and two of its grasps get the verdicts the script names."""

import pathlib

import numpy as np
import pytest

import mjxgrasp as mg
from mjxgrasp.hands.resolve import hand_mjcf

pytestmark = pytest.mark.xdist_group("poses")
ROOT = pathlib.Path(__file__).resolve().parents[1]
DATA = ROOT / "examples" / "graspdata"
OBJECTS = ("box_50.0x158.0x210.0mm", "box_70.0x158.0x210.0mm", "cylinder_60.0x60.0x120.0mm")
KINDS = ["held", "dropped", "penetrating"]


def _kinds(grasps) -> list[str]:
    return [str(np.load(f, allow_pickle=True).item()["example"]) for f in grasps.source]


def test_example_set_loads_with_its_counts():
    g = mg.read_grasps(DATA, object_root=ROOT)
    assert len(g) == 9 and g.n_joints == 16 and not g.derived.any()
    assert sorted({pathlib.Path(p).name for p in g.obj_path}) == list(OBJECTS)
    assert all(pathlib.Path(p).is_dir() for p in g.obj_path)
    assert _kinds(g) == KINDS * 3
    assert np.allclose(g.obj_scale, 1.0)
    size = sum(f.stat().st_size for f in DATA.rglob("*") if f.is_file())
    assert size < 100_000  # bytes: well under the 1 MB the repository allows it


def test_two_example_grasps_held_and_dropped():
    g = mg.read_grasps(DATA / OBJECTS[0], object_root=ROOT).take([0, 1])
    assert _kinds(g) == ["held", "dropped"]
    r = mg.evaluate_poses(g, str(hand_mjcf("fourfinger")),
                          mg.PoseConfig(impl="c", drop_joints=("wrist_x", "wrist_y", "wrist_z"),
                                        all_directions=False))
    assert r.success.tolist() == [True, False]
    assert r.cause[1].startswith("slip")


def test_evaluate_takes_a_shipped_hand_by_name():
    """--hand fourfinger (the README's command): its MJCF, its wrist slides dropped unless
    --drop-joints says otherwise."""
    from mjxgrasp.study import poses_cli

    p = poses_cli.build_parser()
    args = p.parse_args([str(DATA), "--hand", "fourfinger"])
    poses_cli.check_paths(p, args)
    assert args.hand == hand_mjcf("fourfinger") and args.hand.is_file()
    assert poses_cli.pose_config(p, args).drop_joints == ("wrist_x", "wrist_y", "wrist_z")
    args = p.parse_args([str(DATA), "--hand", "fourfinger", "--drop-joints", "wrist_z"])
    poses_cli.check_paths(p, args)
    assert list(args.drop_joints) == ["wrist_z"]
