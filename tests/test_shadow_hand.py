"""The Shadow Hand by name: "shadow" resolves to the copy of MuJoCo Menagerie's Shadow Hand
that the mujoco-mjx wheel ships (skipped where it is absent), and a missing or altered copy is
a HandFileError naming the file, in evaluate_poses's resolver and as an argparse error of
python -m mjxgrasp.evaluate. No JAX, no simulation."""

import dataclasses
import shutil

import pytest

from mjxgrasp.errors import HandFileError, SceneError
from mjxgrasp.hands import shadow
from mjxgrasp.hands.resolve import POSE_HANDS, pose_hand_mjcf
from mjxgrasp.study import poses_cli

HERE = shadow.locate(shadow.SHADOW)
needs_copy = pytest.mark.skipif(not HERE.is_file(), reason="mujoco-mjx's Shadow Hand is absent")


@pytest.fixture(autouse=True)
def _fresh():
    shadow._checked.cache_clear()
    yield
    shadow._checked.cache_clear()


def _moved(monkeypatch, folder):
    """SHADOW looked for under `folder` (a stand-in for mujoco.mjx's package folder)."""
    monkeypatch.setattr(shadow, "package_dir", lambda package: folder)


@needs_copy
def test_shadow_resolves_to_the_wheels_copy():
    path = pose_hand_mjcf("shadow")
    assert path == str(HERE) and path.endswith("mjx/test_data/shadow_hand/right_hand.xml")
    assert POSE_HANDS["shadow"] is shadow.SHADOW
    assert pose_hand_mjcf("my_hand.xml") == "my_hand.xml"  # a path is passed through
    assert pose_hand_mjcf("dexhand").endswith("hand.xml")


def test_a_missing_copy_is_a_hand_file_error(monkeypatch, tmp_path):
    _moved(monkeypatch, tmp_path)
    with pytest.raises(HandFileError, match="right_hand.xml") as e:
        pose_hand_mjcf("shadow")
    assert "no file" in str(e.value) and isinstance(e.value, SceneError)


@needs_copy
@pytest.mark.parametrize("edit,match", [
    (lambda t: t.replace('name="rh_THJ1"', 'name="rh_THJ1x"'), "rh_THJ1"),  # a joint renamed
    (lambda t: t.replace('kp="10"', 'kp="11"'), "sha256"),                  # a gain changed
])
def test_an_altered_copy_is_a_hand_file_error(monkeypatch, tmp_path, edit, match):
    copy = tmp_path / shadow.SHADOW.path
    shutil.copytree(HERE.parent, copy.parent)
    copy.write_text(edit(HERE.read_text()))
    _moved(monkeypatch, tmp_path)
    with pytest.raises(HandFileError, match=match) as e:
        pose_hand_mjcf("shadow")
    assert str(copy) in str(e.value)


@needs_copy
def test_the_copy_unaltered_elsewhere_is_accepted(monkeypatch, tmp_path):
    copy = tmp_path / shadow.SHADOW.path
    shutil.copytree(HERE.parent, copy.parent)
    _moved(monkeypatch, tmp_path)
    assert pose_hand_mjcf("shadow") == str(copy)


def test_a_missing_package_is_a_hand_file_error():
    ghost = dataclasses.replace(shadow.SHADOW, package="no_such_package_mjxgrasp")
    with pytest.raises(HandFileError, match="no_such_package_mjxgrasp"):
        shadow.packaged_mjcf(ghost)


def _check(argv):
    p = poses_cli.build_parser()
    args = p.parse_args(argv)
    poses_cli.check_paths(p, args)
    return args


@needs_copy
def test_cli_hand_shadow(tmp_path):
    assert _check([str(tmp_path), "--hand", "shadow"]).hand == "shadow"


def test_cli_hand_shadow_missing_is_an_argparse_error(monkeypatch, tmp_path, capsys):
    _moved(monkeypatch, tmp_path)
    with pytest.raises(SystemExit) as e:
        _check([str(tmp_path), "--hand", "shadow"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "--hand" in err and "right_hand.xml" in err
