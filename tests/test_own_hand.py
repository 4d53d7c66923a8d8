"""A hand the package does not ship (tests/threefinger.py: two fingers opposing a thumb): its
table read from its MJCF, its opposition table computed, its scene built around it, and the
errors of hand files that do not fit. The shipped hands' tables computed the same way agree
with the ones they ship."""

import dataclasses
import json

import numpy as np
import pytest

import mjxgrasp as mg
from mjxgrasp.errors import SceneError
from mjxgrasp.hand import build_hand_table, main as hand_main
from mjxgrasp.hands.dexhand import DEXHAND
from mjxgrasp.hands.fourfinger import FOURFINGER
from mjxgrasp.hands.opposition import build_table
from mjxgrasp.hands.resolve import resolve_hand
from mjxgrasp.hands.table_file import load_table, save_table, table_path
from tests.threefinger import TIPS, hand_xml


@pytest.fixture(scope="module")
def hand_file(tmp_path_factory):
    return hand_xml(tmp_path_factory.mktemp("three") / "three.xml")


@pytest.fixture(scope="module")
def table(hand_file):
    hand, record = build_hand_table(hand_file, tips=TIPS, palm="palm", opposing="thumb")
    save_table(hand, search=record)
    return hand, record


def test_the_table_is_read_from_the_file(hand_file):
    h = mg.hand_from_mjcf(hand_file, tips=TIPS, palm="palm", opposing="thumb_tip")
    assert h.fingers == ("left", "right", "thumb") and h.opposing == "thumb"
    assert h.joints[2] == ("thumb_pitch", "thumb_flexor", "thumb_dip")  # root first
    assert h.roots == ("left_base", "right_base", "thumb_base")
    assert h.wrist == ("wrist_x", "wrist_y", "wrist_z")  # found: the slides above the palm
    assert h.name == "three" and h.opposition is None and h.strategies == ()
    named = mg.hand_from_mjcf(hand_file, tips={"a": "left_tip", "b": "right_tip",
                                               "t": "thumb_tip"}, palm="palm", opposing="t")
    assert named.fingers == ("a", "b", "t") and named.columns("q1") == ["q1_a", "q1_b", "q1_t"]


@pytest.mark.parametrize("variant, kwargs, match", [
    (dict(drop_site="right_tip"), {},
     r"no site named 'right_tip'; its sites: \['thumb_tip', 'left_tip'\]"),
    (dict(unactuated="left"), {}, r"left_pitch', 'left_flexor', 'left_dip'\] have no position "
                                  r"actuator \(fingers \['left'\]\)"),
    (dict(right_off_palm=True), {}, r"finger 'right'.*does not reach the palm body 'palm'"),
    ({}, dict(palm="hand"), r"no body named 'hand'.*'palm'"),
    ({}, dict(opposing="pinky"), r"opposing must be one of the fingers"),
    ({}, dict(wrist=("wrist_x", "wrist_y", "thumb_pitch")), r"'thumb_pitch' must be a slide"),
])
def test_a_hand_file_that_does_not_fit_is_refused(tmp_path, variant, kwargs, match):
    path = hand_xml(tmp_path / "bad.xml", **variant)
    args = dict(tips=TIPS, palm="palm", opposing="thumb") | kwargs
    with pytest.raises(SceneError, match=match):
        mg.hand_from_mjcf(path, **args)


def test_a_hand_without_its_table_says_how_to_build_it(hand_file, tmp_path):
    bare = hand_xml(tmp_path / "bare.xml")
    with pytest.raises(SceneError, match="python -m mjxgrasp.hand table"):
        mg.load_scene(hand=str(bare))


def test_its_table_is_computed_and_read_back(table, hand_file):
    hand, record = table
    t = hand.opposition
    assert {0.04, 0.05, 0.06} <= set(t.w)  # it spans the test's boxes level
    assert record["rows"]["0.1200"] is None  # and not a 120 mm one (no row)
    assert all(len(rows) == len(t.w) for rows in t.pose)
    back = load_table(table_path(hand_file))
    assert back.opposition == t and back.joints == hand.joints
    assert back.source == str(table_path(hand_file)) and back.key == back.source
    scene = mg.load_scene(hand=str(hand_file))  # finds the table beside the MJCF
    assert scene.hand == back and scene.hand.strategies == ("opposition",)
    assert scene.object_geom >= 0 and scene.table_geom >= 0  # the project's, around the hand
    np.testing.assert_allclose(scene.home_qpos[scene.wrist_qpos], [-0.08, 0, 0.35])
    assert mg.load_scene(hand=back) is scene


def test_a_changed_hand_file_needs_its_table_again(table, tmp_path):
    hand, _ = table
    path = hand_xml(tmp_path / "h.xml")
    moved = dataclasses.replace(hand, mjcf=str(path))
    out = save_table(moved, tmp_path / "t.json")
    assert load_table(out).opposition == hand.opposition
    path.write_text(path.read_text().replace('mass="1.5"', 'mass="1.4"'))
    with pytest.raises(SceneError, match="changed since its table"):
        load_table(out)


def test_a_table_copied_with_a_renamed_hand_is_refused(table, hand_file, tmp_path):
    """cp hand.xml hand_kp17.xml; cp hand.hand.json hand_kp17.hand.json: the copied table still
    names hand.xml, so --hand hand_kp17.xml would simulate the original; it is refused, naming
    the file the table belongs to and the command that builds the variant's own."""
    import shutil

    src = tmp_path / "hand.xml"
    shutil.copy(hand_file, src)
    hand, _ = table
    save_table(dataclasses.replace(hand, mjcf=str(src)))
    assert load_table(table_path(src)).opposition == hand.opposition  # its own table: used
    variant = tmp_path / "hand_kp17.xml"
    variant.write_text(src.read_text().replace('kp="', 'kp="1'))  # other gains, same joints
    shutil.copy(table_path(src), table_path(variant))
    with pytest.raises(SceneError) as e:
        mg.load_scene(hand=str(variant))
    msg = str(e.value)
    assert f"belongs to {str(src.resolve())!r}" in msg and "hand_kp17.xml" in msg
    assert f"python -m mjxgrasp.hand table {variant}" in msg and "--palm palm" in msg
    # an unedited copy is refused too: the table is of another path
    same = tmp_path / "copy.xml"
    shutil.copy(src, same)
    shutil.copy(table_path(src), table_path(same))
    with pytest.raises(SceneError, match="belongs to"):
        mg.load_scene(hand=str(same))
    # and the variant runs once its own table is built from it
    save_table(dataclasses.replace(hand, mjcf=str(variant.resolve())))
    assert mg.load_scene(hand=str(variant)).hand.mjcf == str(variant.resolve())


def test_the_command_writes_the_table(tmp_path, capsys):
    path = hand_xml(tmp_path / "cli.xml")
    out = tmp_path / "tables" / "cli.json"
    assert hand_main(["table", str(path), "--tips", *TIPS, "--palm", "palm",
                      "--opposing", "thumb", "--out", str(out), "--quiet"]) == 0
    assert json.loads(out.read_text())["hand"]["fingers"] == ["left", "right", "thumb"]
    assert mg.load_scene(hand=str(out)).hand.n_fingers == 3
    assert hand_main(["table", str(path), "--tips", "left_tip", "nail", "--palm", "palm",
                      "--opposing", "thumb"]) == 2
    assert "no site named 'nail'" in capsys.readouterr().err


def test_the_shipped_tables_come_out_of_the_same_search():
    """The DexHand's 60 mm row (its thumb pose, its fingers' and where the box sits) and every
    row of the four-finger hand's table are what the search gives."""
    dex, _ = build_table(*resolve_hand("dexhand"), widths=(0.06,))
    k = DEXHAND.opposition.w.index(0.06)
    assert dex.w == (0.06,)
    assert dex.x[0] == pytest.approx(DEXHAND.opposition.x[k], abs=5e-4)
    assert dex.z[0] == pytest.approx(DEXHAND.opposition.z[k], abs=1e-4)
    for mine, shipped in zip(dex.pose, DEXHAND.opposition.pose):
        np.testing.assert_allclose(mine[0], shipped[k], atol=2e-3)
    four, _ = build_table(*resolve_hand("fourfinger"))
    ref = FOURFINGER.opposition
    assert four.w == ref.w
    np.testing.assert_allclose(four.x, ref.x, atol=1e-4)
    np.testing.assert_allclose(four.z, ref.z, atol=1e-4)
    np.testing.assert_allclose(np.array(four.pose, float), np.array(ref.pose, float), atol=2e-3)


# MuJoCo's default friction (sliding 1, torsional 0.005 m, rolling 0.0001 m: --mujoco-friction);
# a two-against-one grasp has three contacts whose unit normals sum to one, so it is judged with
# three contacts and force-weighted normals (GraspConfig's fields for such a hand)
CFG = mg.GraspConfig(impl="c", grasp_strategy="opposition", friction=1.0,
                     torsional_friction=0.005, rolling_friction=0.0001, min_contacts=3,
                     normal_weighting="force")
SIZES = np.array([[0.04, 0.12, 0.15], [0.05, 0.12, 0.15], [0.06, 0.12, 0.15],
                  [0.17, 0.12, 0.15]])  # the last: beyond what the hand spans


@pytest.fixture(scope="module")
def held(table):
    """The four boxes in MuJoCo C's closed loop (impl "c": only the plan stage compiles),
    replayed open loop in MuJoCo C."""
    from mjxgrasp.batch.evaluate import record_rollouts
    from mjxgrasp.replay.crosscheck import crosscheck_recorded

    scene = mg.load_scene(hand=str(table_path(table[0].mjcf)))
    res, rec = record_rollouts(scene, SIZES, np.arange(4), CFG)
    res = res.to_numpy()
    return res, crosscheck_recorded(scene, SIZES, CFG, res, rec)


@pytest.mark.slow  # a new scene: its plan stage compiles (about 45 s without the disk cache)
def test_it_holds_the_boxes_it_spans_and_fails_the_one_it_cannot(held):
    res, check = held
    assert res["success"][:3].all(), res["failure"]
    assert (res["q1"][:3] > 0).all() and (res["object_rise"][:3] > 0.05).all()
    assert mg.FAILURE_CAUSES[res["failure"][3]] == "ik"
    assert res["q1"][3] == 0 and res["object_rise"][3] < 0.01
    assert check.agreement == 1.0, check.summary()  # MuJoCo C's replay gives the same verdicts
    assert check.max_object_deviation < 0.005, check.deviation


@pytest.mark.slow
def test_the_sweep_runs_with_its_table(table, tmp_path):
    """python -m mjxgrasp.sweep --hand PATH end to end: the study, the engine check, the phase
    strips and per-finger columns named by the hand's fingers."""
    from mjxgrasp.report.results import read_results
    from mjxgrasp.sweep import main

    out = tmp_path / "sweep"
    assert main(["--hand", str(table[0].mjcf), "--impl", "c", "--mujoco-friction",
                 "--sizes", "0.05,0.12,0.15", "0.17,0.12,0.15", "--seeds", "2",
                 "--out", str(out), "--no-progress"]) == 0
    rows = read_results(out)
    assert {"total_movement_left", "total_movement_thumb"} <= set(rows)
    assert not any(k.endswith("_index") for k in rows)
    s = json.loads((out / "summary.json").read_text())
    assert s["hand"] == "three" and s["config"]["min_contacts"] == 3
    assert s["engine_check"]["agreement"] == 1.0
    assert list(rows["success"]) == [True, True, False, False]
    assert len(list((out / "figures").glob("phases_*.png"))) == 2  # a held and a failed one


def test_the_shipped_example_and_its_table_agree():
    """examples/threefinger_hand.xml (docs/hands.md) and the table beside it are current: the
    table loads (the MJCF's hash matches) and the search gives it again."""
    import pathlib

    example = pathlib.Path(__file__).resolve().parents[1] / "examples" / "threefinger_hand.xml"
    shipped = load_table(table_path(example))
    fresh, _ = build_hand_table(example, tips=TIPS, palm="palm", opposing="thumb")
    assert shipped.opposition == fresh.opposition and shipped.joints == fresh.joints


def test_a_hand_with_its_own_keyframe_is_refused(tmp_path):
    path = hand_xml(tmp_path / "key.xml")
    path.write_text(path.read_text().replace(
        "</mujoco>", '<keyframe><key name="k" qpos="0 0 0.3 0 0 0 0 0 0 0 0 0"/></keyframe>'
                     "</mujoco>"))
    hand = mg.hand_from_mjcf(path, tips=TIPS, palm="palm", opposing="thumb")
    with pytest.raises(SceneError, match="keyframes of its own"):
        mg.load_scene(hand=hand)


def test_the_sweep_refuses_a_hand_that_is_no_file(capsys):
    from mjxgrasp.sweep import main

    with pytest.raises(SystemExit):
        main(["--hand", "no_such_hand.xml", "--no-progress"])
    assert "neither a shipped hand" in capsys.readouterr().err
