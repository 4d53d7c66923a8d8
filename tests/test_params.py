"""The grasp's free numbers as per-world inputs (mjxgrasp.grasp.params): their checks, and what a
changed row does to the plan (the planner alone, not compiled)."""

import jax.numpy as jnp
import numpy as np
import pytest

import mjxgrasp as mg
from mjxgrasp.errors import InputError
from mjxgrasp.grasp import planner
from mjxgrasp.grasp.params import BOUNDS, NAMES, GraspParams, as_dict, validate_params


@pytest.fixture(scope="module")
def scene():
    return mg.load_scene()


def _plan(scene, strategy, **changes):
    cfg = mg.GraspConfig(grasp_strategy=strategy)
    sc = planner.strategy_scene(scene, strategy)
    size = jnp.asarray(mg.CRACKER_BOX_SIZE, jnp.float32)
    row = GraspParams.default(cfg).replace(**changes).row()
    return planner.plan_grasp(sc, size, cfg, params=as_dict(jnp.asarray(row, jnp.float32)))


def test_rows_broadcast_and_check_every_bound():
    row = GraspParams().row()
    assert validate_params(row, 3).shape == (3, len(NAMES))
    assert validate_params(None, 3) is None
    assert validate_params([GraspParams(), GraspParams(squeeze=0.01)], 2)[1, 2] == 0.01
    for j, name in enumerate(NAMES):
        lo, hi = BOUNDS[name]
        for bad in (lo - 1e-3, hi + 1e-3, np.nan):
            r = row.copy()
            r[j] = bad
            with pytest.raises(InputError, match=f"{name} must be in \\[{lo}, {hi}\\]"):
                validate_params(r, 2)
    with pytest.raises(InputError, match="shape"):
        validate_params(np.zeros((2, 3)), 2)


def test_evaluate_grasp_refuses_bad_params_before_compiling(scene):
    sizes = np.tile(mg.CRACKER_BOX_SIZE, (2, 1))
    bad = GraspParams().row()
    bad[NAMES.index("squeeze")] = 0.5
    with pytest.raises(InputError, match="squeeze must be in"):
        mg.evaluate_grasp(scene, sizes, [0, 1], mg.GraspConfig(impl="c"), params=bad)
    with pytest.raises(InputError, match="shape"):
        mg.evaluate_grasp(scene, sizes, [0, 1], mg.GraspConfig(), params=np.zeros((3, 7)))


@pytest.mark.parametrize("strategy", ["thumb_over", "opposition"])
def test_the_default_row_is_todays_plan(scene, strategy):
    cfg = mg.GraspConfig(grasp_strategy=strategy)
    sc = planner.strategy_scene(scene, strategy)
    size = jnp.asarray(mg.CRACKER_BOX_SIZE, jnp.float32)
    today = planner.plan_grasp(sc, size, cfg)
    row = _plan(scene, strategy)
    for k in today:
        np.testing.assert_array_equal(np.asarray(row[k]), np.asarray(today[k]), err_msg=k)


@pytest.mark.parametrize("strategy", ["thumb_over", "opposition"])
def test_changed_rows_move_the_plan_the_way_they_say(scene, strategy):
    base = _plan(scene, strategy)
    k0 = scene.hand.opposing_index
    deeper = _plan(scene, strategy, depth_offset=0.01)
    # deeper contacts: the thumb's (thumb_over) or every target (opposition) 1 cm lower
    moved = slice(None) if strategy == "opposition" else k0
    np.testing.assert_allclose(np.asarray(base["contact"][moved, 2] - deeper["contact"][moved, 2]),
                               0.01, atol=1e-6)
    side = _plan(scene, strategy, lateral=0.005)
    np.testing.assert_allclose(np.asarray(side["wrist"] - base["wrist"]), [0, 0.005, 0],
                               atol=1e-6)
    high = _plan(scene, strategy, approach=0.1)
    assert float(high["wrist_start"][2] - base["wrist_start"][2]) == pytest.approx(0.04, abs=1e-6)
    hard = _plan(scene, strategy, squeeze=0.016)
    inward = np.asarray(base["inward"])
    push = np.sum((np.asarray(hard["squeeze"]) - np.asarray(base["squeeze"])) * inward, axis=1)
    assert push[k0] == pytest.approx(0.008, abs=1e-6)  # the thumb's target 8 mm further in
    assert np.all(push > 0.004)  # every finger pressed further (the fingers along their arcs)


@pytest.mark.slow
def test_params_reach_the_mujoco_c_rollout(scene):
    """impl c: the default row holds as params=None does, and a row with the contacts 2 cm
    deeper puts the fingertips 2 cm lower (the targets travel through the plan stage's outputs
    into the C rollout)."""
    cfg = mg.GraspConfig(impl="c", force_test=False, grasp_strategy="opposition",
                         record_trajectory=True)
    sizes = np.tile(mg.CRACKER_BOX_SIZE, (4, 1))
    seeds = np.array([0, 1, 0, 1])
    none = mg.evaluate_grasp(scene, sizes[:2], seeds[:2], cfg)
    rows = np.stack([GraspParams.default(cfg).row()] * 2
                    + [GraspParams.default(cfg).replace(depth_offset=0.02).row()] * 2)
    res = mg.evaluate_grasp(scene, sizes, seeds, cfg, params=rows)
    np.testing.assert_array_equal(np.asarray(res.success[:2]), np.asarray(none.success))
    tips = np.asarray(res.trajectory)[:, -1, :, 2]  # (B, F) fingertip heights, end of the close
    np.testing.assert_allclose(tips[:2] - tips[2:], 0.02, atol=0.006)
