"""impl="warp" (MJX's MuJoCo Warp backend) on the CPU: the physical verdicts, agreement with
impl="jax", the per-world contact gathering and the overflow reporting.

Skipped without warp-lang. The end-to-end tests (marked slow: warp's own rollout compile) run
impl="warp" on the shared batches of tests/batches.py and compare with their impl="jax" results;
one compiled function serves both (object_mass is traced). The unit tests of the contact buffer
step a few worlds directly and compile in seconds once warp's kernels are cached.
"""

import dataclasses
import os
import warnings

import numpy as np
import pytest

pytest.importorskip("warp")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
from mujoco import mjx  # noqa: E402

import mjxgrasp as mg  # noqa: E402
from mjxgrasp.sim import warp_backend as wb  # noqa: E402
from mjxgrasp.sim.contacts import hand_contacts  # noqa: E402

from batches import NOMINAL, THICK  # noqa: E402
from scripts import load_script  # noqa: E402

SORTED = load_script("benchmarks", "sorted_contacts")  # the sort-based gather it replaced


@pytest.fixture(scope="module")
def scene():
    if not wb.warp_available():
        pytest.skip("MJX cannot use warp here")
    return mg.load_scene()


@pytest.fixture(scope="module")
def results(scene, batches):
    """{(impl, case): result} for the shared mixed and heavy batches (tests/batches.py) with the
    force test: impl jax as recorded there (mixed: run again with the test) and impl warp run
    here on the same sizes, seeds and config."""
    out = {}
    for case in ("mixed", "heavy"):
        b = batches(case)
        cfg = b["cfg"].replace(force_test=True)  # the shared mixed batch has no force test
        out["jax", case] = (b["res"] if b["cfg"].force_test else mg.evaluate_grasp(
            scene, b["sizes"], b["seeds"], cfg).to_numpy())
        out["warp", case] = mg.evaluate_grasp(scene, b["sizes"], b["seeds"],
                                              cfg.replace(impl="warp")).to_numpy()
        out["sizes", case] = b["sizes"]
    return out


@pytest.mark.slow  # warp's own rollout compile and executions (2 x 8 worlds): minutes
def test_nominal_box_is_lifted_and_held(results):
    res = results["warp", "mixed"]
    nominal = np.all(results["sizes", "mixed"] == NOMINAL, axis=1)
    assert res["success"][nominal].all(), res["failure"]
    assert res["lift_passed"][nominal].all()
    assert np.all(res["object_rise"][nominal] > 0.08)  # it really left the table
    assert np.all(res["max_displacement"][nominal] <= 0.02)
    assert np.all(res["contact_count"][nominal] >= 4)
    assert not res["diverged"].any() and not res["overflow"].any()
    assert res["wrench_test_passed"][nominal].all()


@pytest.mark.slow
def test_impossible_grasps_fail_for_their_reason(results):
    mixed, heavy = results["warp", "mixed"], results["warp", "heavy"]
    thick = np.all(results["sizes", "mixed"] == THICK, axis=1)
    assert np.all(mixed["failure"][thick] == mg.FAILURE_CAUSES.index("ik"))
    assert not heavy["success"].any() and not heavy["lift_passed"].any()
    assert np.all(heavy["failure"] == mg.FAILURE_CAUSES.index("lift_slip")), heavy["failure"]
    assert np.all(heavy["object_rise"] < 0.05)


@pytest.mark.slow
def test_verdicts_agree_with_jax(results):
    """Same sizes and seeds: the same verdict and failure cause in every rollout, and metrics of
    the same grasp close (the two backends' solvers differ, so not bit for bit)."""
    for case in ("mixed", "heavy"):
        w, j = results["warp", case], results["jax", case]
        np.testing.assert_array_equal(w["failure"], j["failure"], err_msg=case)
        np.testing.assert_array_equal(w["success"], j["success"], err_msg=case)
        np.testing.assert_array_equal(w["ik_converged"], j["ik_converged"], err_msg=case)
        # the IK and the plan run on the MJX-JAX model under both backends
        np.testing.assert_array_equal(w["ik_residual"], j["ik_residual"], err_msg=case)
        np.testing.assert_allclose(w["object_rise"], j["object_rise"], atol=0.01, err_msg=case)
        np.testing.assert_allclose(w["fingertip_error"], j["fingertip_error"], atol=0.003,
                                   err_msg=case)
    w, j = results["warp", "mixed"], results["jax", "mixed"]
    held = w["success"]
    # Force margins of the held boxes: the ramp's slip step differs between the solvers by a
    # few of its 0.5 N steps, but +z (pushing the box into the palm) depends on the box's size
    # (the 0.8 x and 0.7 boxes hold about 25 N, the nominal one the cap): each world's six
    # copies stepped with that world's own object.
    dw, dj = w["force_margin"][held], j["force_margin"][held]
    assert np.median(np.abs(dw - dj)) <= 1.0, (dw, dj)
    np.testing.assert_allclose(dw[:, 4], dj[:, 4], atol=1.5)
    assert np.ptp(dj[:, 4]) > 10  # the sizes do give different +z margins


def _worlds(scene, heights, naconmax, hand_slots=None):
    """Step len(heights) worlds once with the object centre at those heights (m): on the table
    (0.105 rests on it) it has no hand contacts, raised into the open hand it has some."""
    m = wb.warp_model(scene)
    d0 = wb.empty_data(scene, naconmax, 252)
    cap = wb.Capacity(nworld=len(heights), contact_slots=naconmax, njmax=252,
                      hand_slots=hand_slots or wb.capacity(scene, 1).hand_slots)
    q = jnp.asarray(scene.home_qpos, jnp.float32)
    oz = scene.object_qpos + 2

    def one(z, w):
        d = mjx.step(m, d0.replace(qpos=q.at[oz].set(z), ctrl=jnp.asarray(scene.home_ctrl)))
        wc = SORTED.world_contacts(scene, d, w, cap)
        con = hand_contacts(scene, d, wc.slots)
        rows = wb.world_contacts_rows(scene, d, cap)  # what the rollout uses
        return (wc.slots, wc.truncated, wb.buffer_overflow(d), con.mask, d,
                (rows.slots, rows.truncated, wb.world_usage(d, cap)))

    return jax.jit(jax.vmap(one))(jnp.asarray(heights, jnp.float32),
                                  jnp.arange(len(heights), dtype=jnp.int32))


# m: 1 mm into the table (4 box-table contacts), in the hand, in the table, in the hand
HEIGHTS = [0.104, 0.26, 0.104, 0.245]


@pytest.mark.slow  # warp's contact kernels compile on the CPU: minutes
def test_each_world_gathers_its_own_hand_contacts(scene):
    slots, truncated, overflow, mask, d, (rows, rows_truncated, usage) = _worlds(
        scene, HEIGHTS, 38 * len(HEIGHTS))
    slots, mask, rows = np.asarray(slots), np.asarray(mask), np.asarray(rows)
    i = d._impl
    n = int(i.nacon[0])
    worldid, geom = np.asarray(i.contact__worldid)[:n], np.asarray(i.contact__geom)[:n]
    dist = np.asarray(i.contact__dist)[:n]
    obj = scene.object_geom
    other = np.where(geom[:, 0] == obj, geom[:, 1], geom[:, 0])
    hand = (geom == obj).any(axis=1) & (scene.geom_finger[other] >= 0) & (dist < 0)
    assert not np.asarray(overflow).any() and not np.asarray(truncated).any()
    for w, z in enumerate(HEIGHTS):
        want = np.flatnonzero(hand & (worldid == w))
        got = slots[w][slots[w] >= 0]
        np.testing.assert_array_equal(np.sort(got), want, err_msg=f"world {w}")
        # the same contacts found through the world's own constraint rows, without the sort
        np.testing.assert_array_equal(np.sort(rows[w][rows[w] >= 0]), want, err_msg=f"world {w}")
        # usage: every active contact of the world (table ones too); rows: 6 each (condim 6)
        # and any joint-limit rows
        n_all = np.sum((worldid == w) & (dist < 0))
        assert int(usage[0][w]) == n_all and int(usage[1][w]) >= 6 * n_all, (w, usage)
        assert mask[w].sum() == len(want)
        assert (len(want) > 0) == (z > 0.2), (w, len(want))  # raised boxes touch the hand


@pytest.mark.slow  # warp's contact kernels compile on the CPU: a minute
def test_overflow_is_detected(scene):
    # 12 contacts (4 per box on the table, 2 per box in the hand) in 8 slots
    _, truncated, overflow, _, d, _ = _worlds(scene, HEIGHTS, 8)
    assert int(d._impl.nacon[0]) > 8
    assert np.asarray(overflow).all()  # one buffer for all worlds: every world is flagged
    # enough slots, but room for one hand contact per world: only the worlds in the hand
    _, truncated, overflow, _, _, rows = _worlds(scene, HEIGHTS, 38 * len(HEIGHTS), hand_slots=1)
    assert not np.asarray(overflow).any()
    np.testing.assert_array_equal(np.asarray(truncated), np.array(HEIGHTS) > 0.2)
    np.testing.assert_array_equal(np.asarray(rows[1]), np.array(HEIGHTS) > 0.2)


def test_overflow_warning():
    """evaluate_grasp warns with the count of overflowed rollouts, and stays quiet without."""
    from mjxgrasp.batch.engines.mjx import warn_overflow

    cfg = mg.GraspConfig(impl="warp", warp_contacts=2)
    required = [f.name for f in dataclasses.fields(mg.GraspResult)
                if f.default is dataclasses.MISSING]
    res = mg.GraspResult(**{f: np.zeros(2) for f in required}, overflow=np.array([True, False]))
    with pytest.warns(RuntimeWarning, match="1 of 2 rollouts overflowed"):
        warn_overflow(res, cfg)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warn_overflow(dataclasses.replace(res, overflow=np.zeros(2, bool)), cfg)


def test_force_test_overflow_folds_into_the_verdicts():
    """A world whose force test overflowed (the test is its own compiled stage) gets a diverged
    world's verdicts; the others keep theirs (batched arrays, as evaluate folds them)."""
    from mjxgrasp.sim.force_test import fold_force_overflow

    ok = np.array([True, True, True])
    out = dict(overflow=np.zeros(3, bool), diverged=np.array([False, False, True]),
               success=ok, perturbation_passed=ok, lift_passed=ok, wrench_test_passed=ok,
               failure=np.zeros(3, np.int32), q1=np.full(3, 0.1), force_margin=np.ones((3, 6)))
    got = {k: np.asarray(v) for k, v in
           fold_force_overflow(out, np.array([True, False, True])).items()}
    np.testing.assert_array_equal(got["overflow"], [True, False, False])  # 2 diverged before
    np.testing.assert_array_equal(got["success"], [False, True, True])
    assert got["failure"][0] == mg.FAILURE_CAUSES.index("diverged") and got["failure"][1] == 0
    np.testing.assert_array_equal(got["force_margin"][:, 0], [0, 1, 1])
    assert got["q1"][0] == 0 and got["q1"][1] == 0.1


@pytest.mark.skipif(not os.environ.get("MJXGRASP_SLOW_TESTS"),
                    reason="compiles a second warp rollout (minutes); set MJXGRASP_SLOW_TESTS=1")
def test_too_few_contact_slots_make_rollouts_diverged(scene):
    short = dict(approach_steps=20, close_steps=20, settle_steps=5, lift_steps=5, hold_steps=5,
                 perturb_steps=5, force_steps=10, ik_iterations=5)
    with pytest.warns(RuntimeWarning, match="overflowed"):
        res = mg.evaluate_grasp(scene, np.tile(NOMINAL, (2, 1)), np.arange(2), mg.GraspConfig(
            impl="warp", warp_contacts=2, **short)).to_numpy()
    assert res["overflow"].all() and res["diverged"].all() and not res["success"].any()
    assert np.all(res["failure"] == mg.FAILURE_CAUSES.index("diverged"))


@pytest.mark.parametrize("kw, match", [(dict(warp_contacts=-1), "warp_contacts"),
                                       (dict(warp_njmax=1.5), "warp_njmax")])
def test_bad_warp_config_raises(kw, match):
    with pytest.raises(ValueError, match=match):
        mg.GraspConfig(impl="warp", **kw)
