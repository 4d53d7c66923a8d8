"""Each distinct grasp of a batch planned once (mjxgrasp.batch.plans): which rows are distinct,
and the plans WorldPlans hands each world against planning every world on its own (the plan
stage of the default config: the compile the default rollout's tests share)."""

import jax
import numpy as np
import pytest
from batches import NARROW, NOMINAL, QUICK, THICK

import mjxgrasp as mg
from mjxgrasp.batch.plans import WorldPlans, _plan, distinct_rows


def test_distinct_rows_in_order_of_appearance():
    a, b, c = [0.05, 0.158, 0.21], [0.06, 0.158, 0.21], [0.07, 0.158, 0.21]
    size = np.array([b, a, b, c, a, b], np.float32)
    first, grasp = distinct_rows(size)
    np.testing.assert_array_equal(first, [0, 1, 3])  # b, a, c
    np.testing.assert_array_equal(grasp, [0, 1, 0, 2, 1, 0])
    np.testing.assert_array_equal(size[first][grasp], size)


def test_distinct_rows_compare_bits_and_params():
    size = np.array([[0.05, 0.1, 0.2]] * 4, np.float32)
    size[1, 0] = np.nextafter(size[1, 0], np.float32(1))  # one ulp apart: another grasp
    params = np.array([[0.0, 1.0], [0.0, 1.0], [0.0, 1.0], [0.5, 1.0]], np.float32)
    first, grasp = distinct_rows(size, params)
    np.testing.assert_array_equal(first, [0, 1, 3])
    np.testing.assert_array_equal(grasp, [0, 1, 0, 2])
    first, _ = distinct_rows(size)
    np.testing.assert_array_equal(first, [0, 1])


@pytest.fixture(scope="module")
def scene():
    return mg.load_scene()


@pytest.mark.slow  # a plan compile of its own batch shape (11 s)
def test_each_world_gets_the_plan_of_its_own(scene):
    """16 worlds of 4 distinct sizes, in a mixed order: one plan call (not two), and every
    world's plan, path and IK summary bit-identical to planning the 16 worlds one by one (in
    calls of 8, as the CPU's plan stage runs)."""
    dtype = np.dtype(jax.numpy.zeros(()).dtype)
    pick = np.array([0, 1, 0, 2, 3, 1, 0, 0, 2, 2, 1, 3, 0, 1, 3, 0])
    size = np.array([NOMINAL, THICK, QUICK, NARROW])[pick].astype(dtype)
    plans = WorldPlans(scene, size, mg.GraspConfig(), None)
    assert plans.distinct == 4 and plans.calls == 0
    got = plans.of(np.arange(16))
    assert plans.calls == 1
    want = _plan(scene, size, mg.GraspConfig(), None, as_numpy=True)
    for g, w in zip(jax.tree_util.tree_leaves(got), jax.tree_util.tree_leaves(want)):
        np.testing.assert_array_equal(g, w)
    # asked again, or for some rows, nothing is planned anew
    again = plans.of(np.array([15, 3]))
    assert plans.calls == 1
    for g, w in zip(jax.tree_util.tree_leaves(again), jax.tree_util.tree_leaves(want)):
        np.testing.assert_array_equal(g, w[[15, 3]])
