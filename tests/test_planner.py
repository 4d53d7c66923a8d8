"""The grasp planner: targets on the right faces, clearances, and the home keyframe."""

import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import mjxgrasp as mg
from mjxgrasp.grasp import planner
from mjxgrasp.hands.opposition import OPPOSITION_DEPTH, OPPOSITION_TILT


@pytest.fixture(scope="module")
def scene():
    return mg.load_scene()


SIZES = [mg.CRACKER_BOX_SIZE, (0.04, 0.10, 0.15), (0.09, 0.25, 0.28), (0.02, 0.03, 0.05)]


@pytest.mark.parametrize("size", SIZES)
def test_targets_lie_on_the_opposed_faces(scene, size):
    cfg = mg.GraspConfig()
    w, d, h = size
    p = {k: np.asarray(v) for k, v in planner.plan_grasp(scene, jnp.asarray(size), cfg).items()}
    pad = scene.pad_radius
    c = p["contact"]
    np.testing.assert_allclose(c[0, 0], w / 2 + pad[0], atol=1e-6)  # thumb on +x face
    np.testing.assert_allclose(c[1:, 0], -w / 2 - pad[1:], atol=1e-6)  # fingers on -x face
    assert np.all(np.abs(c[:, 1]) <= d / 2 - pad + 1e-9)  # within the face's width
    assert np.all(c[:, 2] >= pad)  # pads above the table
    assert np.all(c[:, 2] <= h)  # not above the top
    # pre-grasp outside, squeeze and overshoot inside, along the inward normal's x
    sign = p["inward"][:, 0]
    gap = sign * (c[:, 0] - p["pregrasp"][:, 0])
    assert np.all(gap > cfg.pregrasp_clearance / 2)
    np.testing.assert_allclose(gap.mean(), cfg.pregrasp_clearance, atol=2e-3)
    assert np.all(sign * (p["squeeze"][:, 0] - c[:, 0]) > 0)
    assert np.all(sign * (p["overshoot"][:, 0] - p["squeeze"][:, 0]) > 0)
    np.testing.assert_allclose(np.abs(p["squeeze"][:, 0] - c[:, 0]), cfg.squeeze, atol=1e-6)
    # the hand starts above its pre-grasp pose, which is above the box
    assert p["wrist_start"][2] > p["wrist"][2] > h


def test_home_keyframe_is_the_nominal_plan(scene):
    p = planner.plan_grasp(scene, jnp.asarray(mg.CRACKER_BOX_SIZE), mg.GraspConfig())
    np.testing.assert_allclose(scene.home_qpos[scene.wrist_qpos], np.asarray(p["wrist_start"]),
                               atol=1e-6)
    np.testing.assert_allclose(scene.home_fingers, np.asarray(p["q_open"]), atol=1e-6)
    np.testing.assert_allclose(scene.home_ctrl[scene.finger_act], scene.home_fingers, atol=1e-9)


def test_open_hand_clears_the_box_at_the_pregrasp_pose(scene):
    """With the wrist at its pre-grasp pose and the hand open, nothing touches the box."""
    m = scene.mj_model
    d = mujoco.MjData(m)
    p = planner.plan_grasp(scene, jnp.asarray(mg.CRACKER_BOX_SIZE), mg.GraspConfig())
    d.qpos[:] = scene.home_qpos
    d.qpos[scene.wrist_qpos] = np.asarray(p["wrist"])
    mujoco.mj_forward(m, d)
    for g in np.flatnonzero(scene.geom_finger >= 0):
        dist = mujoco.mj_geomDistance(m, d, int(g), scene.object_geom, 0.1, None)
        assert dist > 0.0, m.geom(int(g)).name


# ----------------------------------------------------------------------------- "opposition"

OPP = mg.GraspConfig(grasp_strategy="opposition")
OPP_SIZES = [mg.CRACKER_BOX_SIZE, (0.03, 0.158, 0.25), (0.09, 0.158, 0.12), (0.045, 0.10, 0.18)]


@pytest.fixture(scope="module")
def opp_scene(scene):
    return planner.strategy_scene(scene, "opposition")


def _plan(scene, size, cfg):
    return {k: np.asarray(v) for k, v in planner.plan_grasp(
        scene, jnp.asarray(size), cfg, planner.plan_depths(scene, cfg)[0]).items()}


def test_strategy_is_validated_and_mounts_the_hand(scene, opp_scene):
    with pytest.raises(ValueError, match="grasp_strategy"):
        mg.GraspConfig(grasp_strategy="pinch")
    assert planner.strategy_scene(scene, "thumb_over") is scene
    assert planner.strategy_scene(opp_scene, "opposition") is opp_scene
    with pytest.raises(ValueError, match="strategy_scene"):
        planner.plan_grasp(scene, jnp.asarray(mg.CRACKER_BOX_SIZE), OPP)
    # the palm turned OPPOSITION_TILT about world y, nothing else of the model changed
    palm = mujoco.mj_name2id(scene.mj_model, mujoco.mjtObj.mjOBJ_BODY, "palm")
    q0, q1 = scene.mj_model.body_quat[palm], opp_scene.mj_model.body_quat[palm]
    angle = 2 * np.arccos(np.clip(abs(np.dot(q0, q1)), 0, 1))
    np.testing.assert_allclose(angle, OPPOSITION_TILT, atol=1e-9)
    np.testing.assert_array_equal(np.delete(scene.mj_model.body_quat, palm, 0),
                                  np.delete(opp_scene.mj_model.body_quat, palm, 0))


@pytest.mark.parametrize("size", OPP_SIZES)
def test_opposition_targets_are_opposed_and_level(opp_scene, size):
    w, d, h = size
    p = _plan(opp_scene, size, OPP)
    c, pad = p["contact"], opp_scene.pad_radius
    np.testing.assert_allclose(c[0, 0], w / 2 + pad[0], atol=1e-6)  # thumb on the +x face
    np.testing.assert_allclose(c[1:, 0], -w / 2 - pad[1:], atol=1e-6)  # fingers on the -x face
    np.testing.assert_allclose(p["inward"][:, 0], [-1, 1, 1, 1, 1])
    # the thumb at the height of the fingers' centroid, below the top
    np.testing.assert_allclose(c[0, 2], c[1:, 2].mean(), atol=1e-6)
    np.testing.assert_allclose(c[:, 2], h - OPPOSITION_DEPTH, atol=1e-6)
    assert np.all(np.abs(c[:, 1]) <= d / 2 - pad + 1e-9)
    sign = p["inward"][:, 0]
    np.testing.assert_allclose(sign * (c[:, 0] - p["pregrasp"][:, 0]), OPP.pregrasp_clearance,
                               atol=1e-6)
    assert p["wrist_start"][2] > p["wrist"][2] > h  # the hand comes down from above


def _q1(scene, size, p, friction):
    c, n = p["contact"], p["inward"]
    surface = c + n * scene.pad_radius[:, None]  # the pads touch the faces there
    return float(mg.ferrari_canny(surface, n, np.ones(5, bool), friction=friction,
                                  center=np.array([0, 0, size[2] / 2]),
                                  radius=np.linalg.norm(size) / 2))


@pytest.mark.slow  # two plan compiles and Q1
def test_opposition_contacts_are_in_force_closure(scene, opp_scene):
    """Q1 > 0 from the planned contacts with Coulomb friction alone (no torsional or rolling
    friction enters Q1); the thumb-over plan, thumb above the fingers, has none."""
    size = np.array(mg.CRACKER_BOX_SIZE)
    assert _q1(opp_scene, size, _plan(opp_scene, size, OPP), 1.0) > 0.05
    assert _q1(opp_scene, size, _plan(opp_scene, size, OPP), 0.5) > 0.02
    assert _q1(scene, size, _plan(scene, size, mg.GraspConfig()), 1.0) == 0.0


@pytest.mark.parametrize("size", [mg.CRACKER_BOX_SIZE, (0.03, 0.158, 0.21), (0.09, 0.158, 0.25)])
def test_opposition_start_pose_clears_the_box(opp_scene, size):
    """At the wrist's pre-grasp position in the IK's start pose (OPPOSITION_TABLE, its tips
    within about a centimetre of the targets), only the fingertip pads reach the box: no
    palm or inner phalanx sinks into it by more than 1 mm (MuJoCo C)."""
    from mjxgrasp.model.c_model import c_model

    m = c_model(opp_scene, size, 0.4, 1.0)
    d = mujoco.MjData(m)
    p = _plan(opp_scene, size, OPP)
    d.qpos[:] = opp_scene.home_qpos
    d.qpos[opp_scene.wrist_qpos] = p["wrist"]
    d.qpos[opp_scene.finger_qpos] = p["q_open"]
    oq = opp_scene.object_qpos
    d.qpos[oq:oq + 7] = [0, 0, size[2] / 2, 1, 0, 0, 0]
    mujoco.mj_forward(m, d)
    assert np.all(np.linalg.norm(d.site_xpos[opp_scene.tip_site] - p["contact"], axis=1) < 0.012)
    for c in d.contact[:d.ncon]:
        g = {int(c.geom1), int(c.geom2)}
        if opp_scene.object_geom in g:
            other = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, (g - {opp_scene.object_geom}).pop())
            assert other.endswith("distal") or c.dist > -0.001, (other, c.dist)
