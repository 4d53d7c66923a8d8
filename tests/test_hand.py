"""The hand as a value (hands/table.py): the DexHand's table, its checks, and the same IK,
kinematics and planner on another table over the same MJCF (a four-finger hand: the DexHand
without its pinky), against MuJoCo C."""

import dataclasses

import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import mjxgrasp as mg
from mjxgrasp.hands.dexhand import DEXHAND, FINGER_JOINTS, FINGERS, TIP_SITES
from mjxgrasp.errors import SceneError
from mjxgrasp.grasp import planner
from mjxgrasp.grasp.finger_kinematics import tip_kinematics
from mjxgrasp.hands.table import OppositionTable

# the DexHand's MJCF read as a four-finger hand: its pinky is no finger (it stays at home)
FOUR = dataclasses.replace(
    DEXHAND, name="dexhand_no_pinky", fingers=FINGERS[:4], joints=DEXHAND.joints[:4],
    tips=TIP_SITES[:4], roots=DEXHAND.roots[:4], pivots=DEXHAND.pivots[:4],
    open_pose=DEXHAND.open_pose[:4],
    opposition=OppositionTable(DEXHAND.opposition.w, DEXHAND.opposition.x,
                               DEXHAND.opposition.z, DEXHAND.opposition.pose[:4]))


@pytest.fixture(scope="module")
def four():
    return mg.load_scene(hand=FOUR)


def test_the_dexhand_table_is_the_contracts_names():
    assert DEXHAND.fingers == FINGERS and DEXHAND.joint_names == FINGER_JOINTS
    assert DEXHAND.tips == TIP_SITES and DEXHAND.n_joints == 21
    assert DEXHAND.slices == (slice(0, 5), slice(5, 9), slice(9, 13), slice(13, 17), slice(17, 21))
    assert DEXHAND.opposing_index == 0 and list(DEXHAND.others) == [1, 2, 3, 4]
    np.testing.assert_array_equal(DEXHAND.per_joint(jnp.arange(5.0)),
                                  np.repeat(np.arange(5.0), [5, 4, 4, 4, 4]))
    assert DEXHAND.columns("total_movement")[0] == "total_movement_thumb"
    assert mg.load_scene().hand is DEXHAND
    assert DEXHAND.strategies == ("thumb_over", "opposition")
    assert DEXHAND.default_strategy == "thumb_over"


@pytest.mark.parametrize("change, match", [
    (dict(tips=TIP_SITES[:4]), "tips must give one entry per finger"),
    (dict(opposing="palm"), "opposing must be one of"),
    (dict(pivots=("thumb_yaw",) + ("index_yaw",) * 4), "pivot of middle"),
    (dict(open_pose=((0.0,),) * 5), "open_pose of thumb"),
    (dict(joints=(FINGER_JOINTS[:5],) * 5), "listed twice"),
])
def test_a_table_that_does_not_add_up_is_refused(change, match):
    with pytest.raises(SceneError, match=match):
        dataclasses.replace(DEXHAND, **change)


def test_a_scene_without_the_tables_names_is_refused():
    renamed = dataclasses.replace(DEXHAND, joints=(("thumb_twist",) + DEXHAND.joints[0][1:],
                                                   *DEXHAND.joints[1:]))
    with pytest.raises(SceneError, match="no joint named 'thumb_twist'"):
        mg.load_scene(hand=renamed)
    with pytest.raises(SceneError, match="hand must be"):
        mg.load_scene(hand="allegro")


def test_four_fingers_index_maps(four):
    assert four.hand is FOUR and len(four.tip_site) == 4 and len(four.finger_qpos) == 17
    m = four.mj_model
    pinky = [g for g in range(m.ngeom) if m.body(m.geom_bodyid[g]).name.startswith("pinky")]
    assert pinky and np.all(four.geom_finger[pinky] == -1)  # no finger of this hand
    assert set(np.unique(four.geom_finger)) == {-1, 0, 1, 2, 3, 4}  # 4: the palm
    assert FOUR.palm_index == 4


def test_four_finger_kinematics_match_mujoco_c(four):
    """Tip positions and the (4, 3, 17) Jacobian of the chains against mj_kinematics and
    mj_jacSite; each tip depends on its own finger's joints only."""
    m, d = four.mj_model, mujoco.MjData(four.mj_model)
    rng = np.random.default_rng(3)
    jacp = np.zeros((3, m.nv))
    for _ in range(3):
        q = rng.uniform(four.finger_lower, four.finger_upper)
        d.qpos[:] = four.home_qpos
        d.qpos[four.finger_qpos] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        p, J = tip_kinematics(four, jnp.asarray(four.home_qpos), jnp.asarray(q))
        np.testing.assert_allclose(p, d.site_xpos[four.tip_site], atol=2e-6)
        for k, s in enumerate(four.tip_site):
            mujoco.mj_jacSite(m, d, jacp, None, s)
            np.testing.assert_allclose(J[k], jacp[:, four.finger_dof], atol=2e-5)
            other = np.ones(17, bool)
            other[FOUR.slices[k]] = False
            assert np.all(np.asarray(J[k])[:, other] == 0)


@pytest.mark.slow  # the four-finger IK compiles
def test_four_finger_ik_reaches_mujoco_c_tips(four):
    """solve_ik on the four-finger hand: targets (B, 4, 3) that MuJoCo C's kinematics put the
    tips at are solved to the tolerance; a (B, 5, 3) target is refused by name."""
    m, d = four.mj_model, mujoco.MjData(four.mj_model)
    rng = np.random.default_rng(5)
    lo, hi = four.finger_lower, four.finger_upper
    q = lo + (hi - lo) * rng.uniform(0.2, 0.8, (4, 17))
    targets = []
    for qi in q:
        d.qpos[:] = four.home_qpos
        d.qpos[four.finger_qpos] = qi
        mujoco.mj_kinematics(m, d)
        targets.append(d.site_xpos[four.tip_site].copy())
    res = mg.solve_ik(four, np.stack(targets))
    assert res.q.shape == (4, 17) and res.tip_error.shape == (4, 4)
    assert bool(np.all(res.converged)), np.asarray(res.residual)
    with pytest.raises(ValueError, match="targets"):
        mg.solve_ik(four, np.zeros((2, 5, 3)))


def test_four_finger_opposition_plan(four):
    """The planner reads the table: the opposing finger alone on the +x face, the three others
    on the -x face, all at one height; the IK start has the hand's 17 joints."""
    cfg = mg.GraspConfig(grasp_strategy="opposition")
    s = planner.strategy_scene(four, "opposition")
    size = jnp.asarray([0.06, 0.158, 0.21])
    plan = planner.plan_grasp(s, size, cfg)
    c = np.asarray(plan["contact"])
    assert c.shape == (4, 3) and plan["q_open"].shape == (17,)
    np.testing.assert_allclose(c[0, 0], 0.03 + four.pad_radius[0], atol=1e-6)
    np.testing.assert_allclose(c[1:, 0], -0.03 - four.pad_radius[1:], atol=1e-6)
    np.testing.assert_allclose(c[:, 2], c[0, 2], atol=1e-7)
    np.testing.assert_allclose(np.asarray(plan["inward"])[:, 0], [-1, 1, 1, 1])
    without = dataclasses.replace(FOUR, opposition=None)
    with pytest.raises(mg.errors.ConfigError, match="supports \\('thumb_over',\\)"):
        planner.plan_grasp(planner.strategy_scene(mg.load_scene(hand=without), "opposition"),
                           size, cfg)


# boxes the four-finger hand (models/fourfinger_hand.xml) can span (30-90 mm) and one it
# cannot (200 mm), for the opposition grasp
FOUR_SIZES = np.array([[w, 0.158, 0.21] for w in (0.03, 0.045, 0.06, 0.075, 0.09, 0.06, 0.2,
                                                   0.2)])


def _holds_what_it_spans(scene, res):
    assert scene.hand.name == "fourfinger" and res["fingertip_error"].shape == (8, 4)
    assert res["success"][:6].all(), res["failure"]  # 30-90 mm: lifted and held
    assert np.all(res["q1"][:6] > 0.05)  # opposed contacts in force closure
    assert not res["success"][6:].any()
    assert np.all(res["failure"][6:] == mg.FAILURE_CAUSES.index("ik"))  # 200 mm: unspannable


@pytest.mark.slow  # the four-finger hand's plan stage compiles: a minute
def test_the_four_finger_hand_holds_what_it_spans_in_mujoco_c():
    """The closed-loop rollout stepped by MuJoCo C (impl c: the plan and verdicts compile, not
    the MJX simulation), the same worlds as the MJX test below."""
    scene = mg.load_scene(hand="fourfinger")
    cfg = mg.GraspConfig(grasp_strategy="opposition", force_test=False, impl="c")
    _holds_what_it_spans(scene, mg.evaluate_grasp(scene, FOUR_SIZES, np.arange(8), cfg).to_numpy())


@pytest.mark.slow  # the four-finger hand's MJX simulation compiles (about 75 s, then 30 s for C)
def test_the_four_finger_hand_holds_what_it_spans_and_refuses_what_it_cannot():
    """One recorded MJX-JAX call of the 8 worlds, then the same controls replayed in MuJoCo C."""
    from mjxgrasp.batch.evaluate import record_rollouts
    from mjxgrasp.replay.crosscheck import crosscheck_recorded

    scene = mg.load_scene(hand="fourfinger")
    cfg = mg.GraspConfig(grasp_strategy="opposition", force_test=False)
    res, rec = record_rollouts(scene, FOUR_SIZES, np.arange(8), cfg)
    res = res.to_numpy()
    _holds_what_it_spans(scene, res)
    check = crosscheck_recorded(scene, FOUR_SIZES, cfg, res, rec)
    assert check.agreement == 1.0, check.summary()  # MuJoCo C replays give the same verdicts
    assert check.max_object_deviation < 0.005, check.deviation


def test_the_four_finger_hand_has_no_thumb_over_grasp():
    from mjxgrasp.hands.resolve import HANDS

    assert HANDS["fourfinger"][1].default_strategy == "opposition"
    with pytest.raises(mg.errors.ConfigError, match="supports \\('opposition',\\)"):
        mg.evaluate_grasp(mg.load_scene(hand="fourfinger"), [[0.06, 0.158, 0.21]], [0])


def test_hand_arguments_pick_the_hands_strategy():
    import argparse

    from mjxgrasp.model.options import add_hand_arguments, hand_strategy

    p = argparse.ArgumentParser()
    add_hand_arguments(p)
    assert hand_strategy(p.parse_args([])) == "thumb_over"
    assert hand_strategy(p.parse_args(["--hand", "fourfinger"])) == "opposition"
    assert hand_strategy(p.parse_args(["--strategy", "opposition"])) == "opposition"
    with pytest.raises(SystemExit):
        p.parse_args(["--hand", "allegro"])
