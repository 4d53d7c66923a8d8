"""impl="c": the closed-loop rollout in MuJoCo C (sim/c_rollout.py) against MJX-JAX on the shared
mixed batch, its independence of the thread count and of the pool (threads or processes), its
open-loop replay and its errors."""

import numpy as np
import pytest

import mjxgrasp as mg
from mjxgrasp.errors import ConfigError

FIELDS = ("success", "failure", "plan_usable", "ik_converged", "lift_passed",
          "perturbation_passed", "contact_count", "diverged")


@pytest.fixture(scope="module")
def scene():
    return mg.load_scene()


@pytest.fixture(scope="module")
def mixed_c(scene, batches):
    """The shared mixed batch (MJX-JAX, float32) and the same worlds under impl="c", recorded."""
    from mjxgrasp.batch.evaluate import record_rollouts

    b = batches("mixed")
    res, rec = record_rollouts(scene, b["sizes"], b["seeds"], b["cfg"].replace(impl="c"))
    return b, res.to_numpy(), rec


@pytest.mark.slow  # impl c's plan and verdict programs compile (about 2 min on 2 cores)
def test_c_gives_mjx_verdicts_and_failure_causes(mixed_c):
    b, c, _ = mixed_c
    mjx = b["res"]
    for f in FIELDS:
        np.testing.assert_array_equal(c[f], mjx[f], err_msg=f)
    assert c["success"].any() and not c["success"].all()  # the batch holds and drops boxes
    # the plan is the same JAX stage: its fields are MJX's exactly
    np.testing.assert_array_equal(c["ik_residual"], mjx["ik_residual"])


@pytest.mark.slow  # impl c's plan and verdict programs compile (about 2 min on 2 cores)
def test_c_paths_of_held_boxes_follow_mjx(mixed_c):
    """A firm grasp's object path in MuJoCo C (float64) stays within millimetres of float32
    MJX's; the fingertips are judged where MJX judges them."""
    b, c, rec = mixed_c
    held = c["success"] & b["res"]["success"]
    assert held.sum() >= 3
    dev = np.linalg.norm(rec["object_pos"] - b["rec"]["object_pos"], axis=-1)[held]
    assert dev.max() < 5e-3, dev.max(axis=1)
    np.testing.assert_allclose(c["object_rise"][held], b["res"]["object_rise"][held], atol=3e-3)
    np.testing.assert_allclose(c["fingertip_error"][held], b["res"]["fingertip_error"][held],
                               atol=2e-3)
    assert c["trajectory"].shape == b["res"]["trajectory"].shape
    assert np.all(c["hold_contacts"][held] >= 1)


@pytest.mark.slow  # impl c's plan and verdict programs compile (about 2 min on 2 cores)
def test_c_replays_its_own_controls_open_loop(scene, mixed_c):
    """The closed-loop rollout's recorded controls and forces, replayed open loop by
    mujoco.rollout (crosscheck), give the same object path and verdicts: the closed loop
    applied exactly what it recorded."""
    from mjxgrasp.model.c_model import c_model
    from mjxgrasp.replay.crosscheck import c_verdicts, replay_states

    b, c, rec = mixed_c
    cfg = b["cfg"]
    models = [c_model(scene, s, cfg.object_mass, cfg.friction) for s in b["sizes"]]
    qpos, diverged = replay_states(scene, models, rec["qpos0"], rec["ctrl"], rec["force"],
                                   threads=2)
    oq = scene.object_qpos
    np.testing.assert_allclose(qpos[:, 1:, oq:oq + 3], rec["object_pos"], atol=1e-6)
    v = c_verdicts(scene, cfg, models, qpos, c, diverged)
    np.testing.assert_array_equal(v["success"], c["success"])
    np.testing.assert_array_equal(v["hold_contacts"], c["hold_contacts"])


@pytest.mark.slow  # the mixed batch stepped again on other thread counts
def test_thread_count_does_not_change_results(scene, batches):
    b = batches("mixed")
    sizes, seeds = b["sizes"][:4], b["seeds"][:4]
    cfg = b["cfg"].replace(impl="c", force_test=True)
    one = mg.evaluate_grasp(scene, sizes, seeds, cfg.replace(c_threads=1)).to_numpy()
    two = mg.evaluate_grasp(scene, sizes, seeds, cfg.replace(c_threads=3)).to_numpy()
    assert one.keys() == two.keys() and "force_margin" in one
    for k in one:
        np.testing.assert_array_equal(one[k], two[k], err_msg=k)
    held = one["success"]
    assert held.any() and np.all(one["force_margin"][held] > 0)
    assert np.all(one["force_margin"][~one["lift_passed"]] == 0)
    # worker processes (their own models, their own GIL) step the same worlds bit for bit,
    # recorded too, and the pool kept for the next call serves it
    from mjxgrasp.batch.evaluate import record_rollouts
    from mjxgrasp.sim import c_pool

    procs = cfg.replace(c_threads=2, c_processes=True)
    try:
        res, rec = record_rollouts(scene, sizes, seeds, procs, force_test=True)
        pool = c_pool._POOL["executor"]
        again = mg.evaluate_grasp(scene, sizes, seeds, procs).to_numpy()
        assert c_pool._POOL["executor"] is pool
        # a call that failed (a worker died, Ctrl-C) stops the kept pool: the next starts anew
        c_pool.ProcessStepper(c_pool._POOL["scene"], procs, 2).close(failed=True)
        assert not c_pool._POOL
    finally:
        c_pool.shutdown_pool()
    _, rec_threads = record_rollouts(scene, sizes, seeds, cfg.replace(c_threads=2), force_test=True)
    for k in one:
        np.testing.assert_array_equal(res.to_numpy()[k], one[k], err_msg=k)
        np.testing.assert_array_equal(again[k], one[k], err_msg=k)
    for k in rec:
        np.testing.assert_array_equal(rec[k], rec_threads[k], err_msg=k)


@pytest.mark.slow  # impl c's plan and verdict programs compile (about 2 min on 2 cores)
def test_a_filled_contact_sensor_reruns_the_world_with_more_slots(scene, batches, monkeypatch):
    """Contact sensors report a fixed number of contacts; a world whose sensor fills is run
    again with twice as many, so what it reports is every contact: with one slot a sensor (a
    finger's two links touching fill it) the results are those of the default."""
    from mjxgrasp.sim import c_world

    b = batches("mixed")
    sizes, seeds = b["sizes"][:4], b["seeds"][:4]
    cfg = b["cfg"].replace(impl="c", force_test=True, c_threads=1)  # the thread test's compiles
    reruns = []
    run = c_world.World._run

    def counted(self, m):
        reruns.append(c_world.Layout.of(scene, m).slots)
        return run(self, m)

    monkeypatch.setattr(c_world.World, "_run", counted)
    ref = mg.evaluate_grasp(scene, sizes, seeds, cfg).to_numpy()
    monkeypatch.setattr(c_world, "FIRST_SLOTS", 1)
    reruns.clear()
    one = mg.evaluate_grasp(scene, sizes, seeds, cfg).to_numpy()
    assert max(reruns) > 1  # some world filled a one-contact sensor and ran again
    for k in ref:
        np.testing.assert_allclose(one[k], ref[k], rtol=1e-6, atol=1e-9, err_msg=k)


@pytest.mark.slow  # impl c's plan and verdict programs compile (about 2 min on 2 cores)
def test_a_diverging_world_is_flagged(scene):
    """A push far beyond what the hand holds flings the box faster than rollout.MAX_SPEED:
    that world is diverged (failure 'diverged'), the other is not."""
    cfg = mg.GraspConfig(impl="c", force_test=False)
    sizes = np.tile(mg.CRACKER_BOX_SIZE, (2, 1))
    calm = mg.evaluate_grasp(scene, sizes, np.arange(2), cfg)
    wild = mg.evaluate_grasp(scene, sizes, np.arange(2), cfg.replace(perturb_force=5e4))
    assert not np.asarray(calm.diverged).any()
    assert np.asarray(wild.diverged).all()
    assert np.all(np.asarray(wild.failure) == mg.FAILURE_CAUSES.index("diverged"))
    assert not np.asarray(wild.success).any() and np.all(np.asarray(wild.q1) == 0)


@pytest.mark.parametrize("threads", [-1, 1.5, True, 5000])
def test_bad_thread_counts_are_refused(threads):
    with pytest.raises(ConfigError, match="c_threads"):
        mg.GraspConfig(impl="c", c_threads=threads)
