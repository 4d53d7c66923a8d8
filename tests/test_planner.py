"""The grasp planner: targets on the right faces, clearances, and the home keyframe."""

import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import mjxgrasp as mg
from mjxgrasp import planner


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
