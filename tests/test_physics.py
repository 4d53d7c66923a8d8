"""Physics profiles: one function edits the model that MJX (JAX, Warp) and MuJoCo C integrate."""

import copy

import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import mjxgrasp as mg
from mjxgrasp.errors import ConfigError
from mjxgrasp.grasp.planner import strategy_scene
from mjxgrasp.model.c_model import c_model
from mjxgrasp.sim.world import jax_model
from mjxgrasp.model.physics import (GEOM_EDITS, PHYSICS, PROFILES, apply_physics,
                                    physics_mj_model)


@pytest.fixture(scope="module")
def scene():
    return mg.load_scene()


def test_paper_is_the_scene_as_written(scene):
    assert physics_mj_model(scene, "paper") is scene.mj_model
    assert jax_model(scene, "paper") is scene.mjx_model
    assert mg.GraspConfig().physics == "paper"


@pytest.mark.parametrize("physics", [p for p in PHYSICS if p != "paper"])
def test_every_engine_gets_the_profile(scene, physics):
    if physics == "point":  # its options on the mount it holds (and geom edits: below)
        scene = strategy_scene(scene, "opposition")
    m = physics_mj_model(scene, physics)
    assert m is not scene.mj_model  # the scene's own model is never edited
    assert PROFILES[physics], physics
    for k, v in PROFILES[physics].items():
        assert getattr(m.opt, k) == pytest.approx(v)
        assert getattr(scene.mj_model.opt, k) != pytest.approx(v)  # a real change
        assert float(getattr(jax_model(scene, physics).opt, k)) == pytest.approx(v)
        assert getattr(c_model(scene, mg.CRACKER_BOX_SIZE, 0.4, 1.0, physics).opt, k) == \
            pytest.approx(v)
    # everything else (contact model, solver type, timestep) is the paper's
    assert m.opt.solver == scene.mj_model.opt.solver
    assert m.opt.timestep == scene.mj_model.opt.timestep
    if physics not in GEOM_EDITS:
        assert m.opt.cone == scene.mj_model.opt.cone
        np.testing.assert_array_equal(m.geom_condim, scene.mj_model.geom_condim)


def test_unknown_profile_is_refused(scene):
    with pytest.raises(ConfigError, match="physics"):
        mg.GraspConfig(physics="turbo")
    with pytest.raises(ConfigError, match="physics"):
        mg.GraspConfig(physics="turbo", grasp_strategy="opposition")
    with pytest.raises(ConfigError, match="physics"):
        apply_physics(scene.mj_model, "turbo")
    assert mg.config.PHYSICS == PHYSICS  # the config's list is the profiles'
    assert set(PROFILES) == set(PHYSICS)


# --- "point": point contacts for force-closure grasps (grasp_strategy="opposition")

def _check_point_model(scene, m):
    """m has the point profile: condim 3 on the hand and object geoms only, pyramidal cones, the
    palm colliding with nothing, everything else the scene's."""
    gf = np.asarray(scene.geom_finger)
    ho = np.flatnonzero(gf >= 0).tolist() + [scene.object_geom]
    palm = np.flatnonzero(gf == scene.hand.palm_index)
    others = np.setdiff1d(np.arange(scene.mj_model.ngeom), ho)  # the table
    assert len(palm) >= 1 and len(others) >= 1
    assert GEOM_EDITS["point"] == {"condim": 3, "palm_collides": False}
    np.testing.assert_array_equal(np.asarray(m.geom_condim)[ho], 3)
    np.testing.assert_array_equal(np.asarray(m.geom_condim)[others],
                                  scene.mj_model.geom_condim[others])
    np.testing.assert_array_equal(np.asarray(m.geom_contype)[palm], 0)
    np.testing.assert_array_equal(np.asarray(m.geom_conaffinity)[palm], 0)
    rest = np.setdiff1d(np.arange(scene.mj_model.ngeom), palm)
    assert np.all(scene.mj_model.geom_contype[palm] | scene.mj_model.geom_conaffinity[palm])
    np.testing.assert_array_equal(np.asarray(m.geom_contype)[rest],
                                  scene.mj_model.geom_contype[rest])
    np.testing.assert_array_equal(np.asarray(m.geom_conaffinity)[rest],
                                  scene.mj_model.geom_conaffinity[rest])
    assert int(m.opt.cone) == int(mujoco.mjtCone.mjCONE_PYRAMIDAL)
    # the solver as the paper has it (iteration caps broke the screen)
    assert (int(m.opt.iterations), int(m.opt.ls_iterations)) == (
        scene.mj_model.opt.iterations, scene.mj_model.opt.ls_iterations)
    assert int(m.opt.solver) == scene.mj_model.opt.solver


def test_point_profile_edits_every_engines_model(scene):
    # the mount the profile is for: the hand of the opposition grasp (the scene the rollout steps)
    opp = strategy_scene(scene, "opposition")
    for s in (scene, opp):
        _check_point_model(s, physics_mj_model(s, "point"))
        # MuJoCo C replays: the object compiled at its size, the profile on the same geoms
        _check_point_model(s, c_model(s, mg.CRACKER_BOX_SIZE, 0.4, 1.0, "point", 0.005, 1e-4))
    # MJX-JAX (put_model only: no rollout is compiled); its collision pairs lose the palm's
    mjx_point, mjx_paper = jax_model(opp, "point"), jax_model(opp, "paper")
    _check_point_model(opp, mjx_point)
    assert mjx_point.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL  # static: read by the rollout
    from mujoco import mjx
    assert (mjx.make_data(mjx_point)._impl.contact.dist.shape[0]
            < mjx.make_data(mjx_paper)._impl.contact.dist.shape[0])
    # the mount survives: the profile's model is the strategy scene's, not the file's
    palm = mujoco.mj_name2id(opp.mj_model, mujoco.mjtObj.mjOBJ_BODY, opp.hand.palm)
    np.testing.assert_allclose(physics_mj_model(opp, "point").body_quat[palm],
                               opp.mj_model.body_quat[palm])
    assert not np.allclose(opp.mj_model.body_quat[palm], scene.mj_model.body_quat[palm])
    # the scenes' own models are not edited
    for s in (scene, opp):
        assert set(s.mj_model.geom_condim.tolist()) == {6}
        assert s.mj_model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
        assert s.mj_model.geom_contype[s.geom_finger == s.hand.palm_index].all()


def test_condim_profile_needs_the_geoms(scene):
    with pytest.raises(ValueError, match="geoms"):
        apply_physics(copy.copy(scene.mj_model), "point")


def test_point_refuses_thumb_over():
    with pytest.raises(ConfigError, match="physics='point'.*grasp_strategy='thumb_over'"):
        mg.GraspConfig(physics="point")
    with pytest.raises(ConfigError, match="grasp_strategy"):
        mg.GraspConfig(physics="point", grasp_strategy="thumb_over")
    with pytest.raises(ConfigError, match="physics"):
        mg.GraspConfig(grasp_strategy="opposition", physics="point").replace(
            grasp_strategy="thumb_over")
    cfg = mg.GraspConfig(grasp_strategy="opposition", physics="point")
    assert cfg.physics == "point"
    for other in ("paper", "fast", "cold"):  # the other profiles hold either grasp
        mg.GraspConfig(physics=other)


@pytest.mark.parametrize("table_condim", [None, 3, 4])
def test_normal_force_of_pyramidal_contacts(scene, table_condim):
    """hand_contacts' normal force under the point profile's pyramidal cone is the contact's
    normal force (MuJoCo C's mj_contactForce), not its first edge row; the elliptic cone's
    first row. A box resting on the table: condim 6 (the table's), or 3 / 4."""
    from mjxgrasp.model.scene import resting_object_qpos
    from mjxgrasp.sim.contacts import _normal_force

    for physics, pyramidal in (("point", True), ("paper", False)):
        m = c_model(scene, mg.CRACKER_BOX_SIZE, 0.411, 1.0, physics)
        if table_condim is not None:
            m.geom_condim[:] = table_condim
        d = mujoco.MjData(m)
        d.qpos[:] = scene.home_qpos
        oq = scene.object_qpos
        d.qpos[oq:oq + 7] = np.asarray(resting_object_qpos(jnp.asarray(mg.CRACKER_BOX_SIZE)))
        d.qpos[oq + 2] -= 0.001
        mujoco.mj_forward(m, d)
        assert d.ncon >= 3
        want = []
        for i in range(d.ncon):
            f = np.zeros(6)
            mujoco.mj_contactForce(m, d, i, f)
            want.append(f[0])
        adr = np.append(d.contact.efc_address, -1)  # and an empty slot
        dim = np.append(d.contact.dim, 3)
        got = np.asarray(_normal_force(jnp.asarray(d.efc_force), adr, dim, pyramidal))
        np.testing.assert_allclose(got[:-1], want, rtol=1e-5)
        assert got[-1] == 0 and min(want) > 0.5  # the box's weight on a few contacts
        if pyramidal:  # the first row alone is a fraction of it
            assert np.all(d.efc_force[d.contact.efc_address] < 0.5 * np.asarray(want))
