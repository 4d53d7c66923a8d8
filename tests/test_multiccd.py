"""The fc scene's contact model: multi-contact convex collision off by default (mjDSBL_MULTICCD,
MuJoCo 3.3's and the field's), on where asked (PoseConfig.multiccd, --multiccd), and what the
bit changes in MuJoCo C: the gripper's two box fingers squeezing a mesh cube touch it at one
point each without multiccd, at a face's corners with it. MuJoCo C only, no JAX."""

import mujoco
import pytest
from pose_fixtures import GRIPPER, write_cube

import mjxgrasp as mg
from mjxgrasp.batch.poses import scene_of
from mjxgrasp.errors import ConfigError
from mjxgrasp.model import floating, pieces
from mjxgrasp.study import poses_cli
from mjxgrasp.study.poses import fingerprint

DSBL = int(mujoco.mjtDisableBit.mjDSBL_MULTICCD)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("multiccd")
    (d / "gripper.xml").write_text(GRIPPER)
    return str(d / "gripper.xml"), str(write_cube(d / "cube"))


def _flag(scene) -> bool:
    return bool(scene.mj_model.opt.disableflags & DSBL)


def test_fc_sets_the_bit_unless_multiccd_is_asked_for(files):
    hand, cube = files
    assert _flag(scene_of(hand, cube, 0.04, mg.PoseConfig()))
    assert not _flag(scene_of(hand, cube, 0.04, mg.PoseConfig(multiccd=True)))
    assert _flag(scene_of(hand, cube, 0.04, mg.PoseConfig(protocol="lift", multiccd=False)))
    assert not _flag(scene_of(hand, cube, 0.04, mg.PoseConfig(protocol="lift")))
    obj = pieces.load_object(cube)
    assert _flag(floating.compile_scene(hand, obj, 0.04))  # FcPhysics(): the field's
    assert mg.PoseConfig().multiccd_on is False and mg.PoseConfig(protocol="lift").multiccd_on


def _finger_contacts(scene, q=0.028) -> int:
    """Contacts between the fingers and the cube with both fingers q m closed (3 mm into the
    4 cm cube's faces)."""
    m, d = scene.mj_model, mujoco.MjData(scene.mj_model)
    d.qpos[:] = m.qpos0
    d.qpos[scene.hand_qpos] = q
    mujoco.mj_forward(m, d)
    obj = set(scene.object_geoms.tolist())
    return sum((int(c.geom1) in obj) != (int(c.geom2) in obj) for c in d.contact[:d.ncon])


def test_the_bit_leaves_one_contact_per_convex_pair(files):
    hand, cube = files
    off = _finger_contacts(scene_of(hand, cube, 0.04, mg.PoseConfig()))
    on = _finger_contacts(scene_of(hand, cube, 0.04, mg.PoseConfig(multiccd=True)))
    assert off == 2 and on > off, (off, on)


def test_config_and_command_line():
    for bad in (1, "on", 0.0):
        with pytest.raises(ConfigError, match="multiccd"):
            mg.PoseConfig(multiccd=bad)
    p = poses_cli.build_parser()
    for argv, want in (([], None), (["--multiccd", "on"], True), (["--multiccd", "off"], False)):
        cfg = poses_cli.pose_config(p, p.parse_args(["g", "--hand", "h.xml", *argv]))
        assert cfg.multiccd is want
    # results folders record the resolved setting
    assert fingerprint(mg.PoseConfig(), "h.xml", "g")["config"]["multiccd"] is False
    assert fingerprint(mg.PoseConfig(multiccd=True), "h.xml", "g")["config"]["multiccd"] is True
