"""Physics profiles: one function edits the model that MJX (JAX, Warp) and MuJoCo C integrate."""

import numpy as np
import pytest

import mjxgrasp as mg
from mjxgrasp.replay.crosscheck import c_model
from mjxgrasp.sim.world import jax_model
from mjxgrasp.model.physics import PHYSICS, PROFILES, apply_physics, physics_mj_model


@pytest.fixture(scope="module")
def scene():
    return mg.load_scene()


def test_paper_is_the_scene_as_written(scene):
    assert physics_mj_model(scene, "paper") is scene.mj_model
    assert jax_model(scene, "paper") is scene.mjx_model
    assert mg.GraspConfig().physics == "paper"


@pytest.mark.parametrize("physics", [p for p in PHYSICS if p != "paper"])
def test_every_engine_gets_the_profile(scene, physics):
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
    assert m.opt.cone == scene.mj_model.opt.cone and m.opt.solver == scene.mj_model.opt.solver
    np.testing.assert_array_equal(m.geom_condim, scene.mj_model.geom_condim)
    assert m.opt.timestep == scene.mj_model.opt.timestep


def test_unknown_profile_is_refused(scene):
    with pytest.raises(ValueError, match="physics"):
        mg.GraspConfig(physics="turbo")
    with pytest.raises(ValueError, match="physics"):
        apply_physics(scene.mj_model, "turbo")
