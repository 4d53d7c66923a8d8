"""MJX against MuJoCo C: the same rollouts replayed in C give the same verdicts."""

import numpy as np
import pytest

import mjxgrasp as mg
from mjxgrasp.model.c_model import c_model
from mjxgrasp.replay.crosscheck import crosscheck, crosscheck_recorded

NOMINAL = np.array(mg.CRACKER_BOX_SIZE)


@pytest.fixture(scope="module")
def scene():
    return mg.load_scene()


@pytest.fixture(scope="module")
def check(scene, batches):
    """The shared mixed recording (tests/batches.py: held cracker, narrow, short and 70 mm boxes,
    and two the hand cannot span) replayed in MuJoCo C; crosscheck() itself, which records
    first, is what the marginal fixture runs."""
    b = batches("mixed")
    return crosscheck_recorded(scene, b["sizes"], b["cfg"], b["res"], b["rec"])


def test_c_model_resizes_and_sets_friction(scene):
    m = c_model(scene, [0.05, 0.1, 0.2], 0.3, 0.7)
    g, b = scene.object_geom, scene.object_body
    np.testing.assert_allclose(m.geom_size[g], [0.025, 0.05, 0.1])
    assert m.body_mass[b] == pytest.approx(0.3)
    assert m.geom_friction[g, 0] == pytest.approx(0.7)
    hand = np.flatnonzero(scene.geom_finger >= 0)
    np.testing.assert_allclose(m.geom_friction[hand, 0], 0.7)
    # torsional and rolling friction scale with the sliding coefficient
    np.testing.assert_allclose(m.geom_friction[hand, 1:], 0.7 * scene.mj_model.geom_friction[hand, 1:])
    assert m.geom_friction[scene.table_geom, 0] == pytest.approx(scene.mj_model.geom_friction[scene.table_geom, 0])


def test_mjx_and_c_agree(check):
    assert check.n == 8
    assert check.agreement == 1.0, check.summary()
    assert check.field_agreement["contact_count"] == 1.0
    assert (~check.c["success"]).sum() >= 2  # and real failures (the boxes it cannot span)
    assert check.field_agreement["lift_passed"] == 1.0
    assert check.c["success"].sum() >= 4  # the check compares real grasps, not failures only
    # the object follows the same path in both engines (within a few mm over 632 steps)
    assert check.max_object_deviation < 0.005, check.deviation
    assert not check.mjx["fragile"].any(), check.mjx["verdict_margin"]


ISSUE16 = np.array([0.065, 0.17, 0.20])  # held by float32 MJX, dropped by MuJoCo C (issue 16)


@pytest.fixture(scope="module")
def marginal(scene):
    """Issue 16's box twice and a thinner box that holds firmly, at friction 0.8 and 0.9 kg
    (the mixed batch's compiled recording: friction and mass are traced)."""
    sizes = np.array([ISSUE16, ISSUE16, [0.05, 0.218, 0.19]])
    return crosscheck(scene, sizes, np.arange(3), mg.GraspConfig(friction=0.8, object_mass=0.9))


def test_marginal_grip_disagreement_is_reported(marginal):
    """Issue 16: on the box the hand barely holds, MuJoCo C (the reference: float64 MJX follows
    it to 0.00 mm) drops the object; float32 MJX may hold it, and no MJX-side quantity flags
    that (mjxgrasp.metrics.margin's docstring). Whatever MJX says, a disagreement is reported per
    rollout, which is what the sweep's engine check writes into summary.json. The firm grip
    beside it gets the same verdict and path from both engines."""
    c, m = marginal.c, marginal.mjx
    assert not c["success"][:2].any(), c["object_rise"]
    assert c["object_rise"][:2].max() < 0.02  # dropped, not a threshold case
    dis = np.flatnonzero(m["success"] != c["success"])
    assert marginal.summary()["disagreeing"] == dis.tolist()
    assert set(dis) <= {0, 1}
    assert bool(m["success"][2]) and bool(c["success"][2]) and not bool(m["fragile"][2])
    assert marginal.deviation[2] < 0.005, marginal.deviation
    assert np.all((m["verdict_margin"] >= 0) == m["success"])


def test_c_verdict_sees_a_dropped_object(scene, batches):
    """The C-side checks are not a copy of MJX's numbers: a rollout whose recorded controls are
    replayed with an object far too heavy for the grasp fails in C (the shared mixed batch's
    first row: the cracker box, held in MJX)."""
    from mjxgrasp.replay.crosscheck import c_verdicts, replay_states

    b = batches("mixed")
    cfg, rec, res = b["cfg"], b["rec"], b["res"]
    heavy = [c_model(scene, b["sizes"][0], 8.0, cfg.friction)]
    q, diverged = replay_states(scene, heavy, rec["qpos0"][:1], rec["ctrl"][:1],
                                rec["force"][:1])
    c = c_verdicts(scene, cfg, heavy, q, res["plan_usable"][:1], diverged)
    assert bool(res["success"][0]) and not c["success"][0]
    assert c["object_rise"][0] < cfg.lift_height - cfg.max_lift_slip
    # dropped: C counts no hand contact in some step of the lift (the let_go check's count)
    assert c["hold_contacts"][0] == 0 and res["hold_contacts"][0] >= 1
    # the longest contact-free run agrees with that count: >= 1 step in C, none in MJX
    assert c["contact_lost_steps"][0] >= 1 and res["contact_lost_steps"][0] == 0


def test_mjx_and_c_models_agree(scene):
    """Issue 16: the MJX model evaluate_grasp integrates (batch.stages.compiled_simulation: with_friction,
    then batch_models) and mjx.put_model of crosscheck.c_model have the same physics fields for
    a resized, reweighted box at another friction. The C drop of the 0.065 x 0.17 x 0.20 m box
    (friction 0.8, 0.9 kg) that float32 MJX holds is not a model difference: MJX in float64
    follows the tightly converged C path to 0.00 mm (experiments/engine_agreement.py)."""
    import jax.numpy as jnp
    from mujoco import mjx

    from mjxgrasp.sim.world import jax_model, with_friction
    from mjxgrasp.model.scene import BATCHED_FIELDS, batch_models

    size, mass, friction = np.array([0.065, 0.17, 0.20]), 0.9, 0.8
    base = with_friction(scene, jax_model(scene, "paper"), jnp.float32(friction))
    m, _ = batch_models(scene, jnp.asarray(size[None], jnp.float32), jnp.float32(mass), "fixed",
                        m=base)
    c = mjx.put_model(c_model(scene, size, mass, friction))
    for f in ("geom_size", "geom_rbound", "geom_aabb", "geom_friction", "geom_solref",
              "geom_solimp", "geom_condim", "geom_margin", "geom_gap", "geom_priority",
              "geom_solmix", "body_mass", "body_subtreemass", "body_inertia", "body_iquat",
              "body_ipos", "body_invweight0", "dof_invweight0", "dof_damping", "dof_armature",
              "qpos0"):
        a = np.asarray(getattr(m, f))
        a = a[0] if f in BATCHED_FIELDS else a
        np.testing.assert_allclose(a, np.asarray(getattr(c, f)), rtol=1e-6, atol=1e-7,
                                   err_msg=f)
    for f in ("timestep", "tolerance", "ls_tolerance", "impratio", "gravity", "iterations",
              "ls_iterations", "cone", "solver", "integrator", "disableflags", "enableflags"):
        np.testing.assert_allclose(np.asarray(getattr(m.opt, f)), np.asarray(getattr(c.opt, f)),
                                   err_msg=f"opt.{f}")


def test_torsional_and_rolling_friction_reach_both_engines(scene):
    """GraspConfig.torsional_friction / rolling_friction set the same coefficients in the MJX
    model (evaluate.with_friction, traced) and in MuJoCo C's (c_model); None scales the MJCF's
    with the sliding friction."""
    import jax.numpy as jnp

    from mjxgrasp.model.c_model import friction_geoms
    from mjxgrasp.sim.world import contact_friction, with_friction

    hand = friction_geoms(scene)
    for cfg in (mg.GraspConfig(friction=0.6), mg.GraspConfig(friction=0.6, torsional_friction=0.005,
                                                                rolling_friction=0.0001)):
        m = with_friction(scene, scene.mjx_model, jnp.asarray(contact_friction(cfg), jnp.float32))
        c = c_model(scene, NOMINAL, 0.4, cfg.friction, "paper", cfg.torsional_friction,
                    cfg.rolling_friction)
        np.testing.assert_allclose(np.asarray(m.geom_friction)[hand], c.geom_friction[hand],
                                   rtol=1e-6)
        want_t = 0.6 * 0.1 if cfg.torsional_friction is None else 0.005
        want_r = 0.6 * 0.1 if cfg.rolling_friction is None else 0.0001
        np.testing.assert_allclose(c.geom_friction[hand, 1:], [[want_t, want_r]] * len(hand),
                                   rtol=1e-6)
    with pytest.raises(ValueError, match="torsional_friction"):
        mg.GraspConfig(torsional_friction=-0.1)


def test_c_replay_names_the_same_failure_causes(check):
    np.testing.assert_array_equal(check.c["failure"], check.mjx["failure"])


def test_a_check_defined_in_a_test_judges_the_c_replay(scene, batches):
    """tests/custom_check.py's check, named in the config, fails the C replay's rollouts whose
    object moved more than its limit, with its own failure code (or "ik" where the IK missed
    its tolerance), and no others."""
    from custom_check import LIMIT, WITH_STEADY

    from mjxgrasp.metrics.failures import cause_names

    b = batches("mixed")
    cfg = b["cfg"].replace(checks=WITH_STEADY)
    plain = crosscheck_recorded(scene, b["sizes"], b["cfg"], b["res"], b["rec"]).c
    c = crosscheck_recorded(scene, b["sizes"], cfg, b["res"], b["rec"]).c
    shook = plain["success"] & (plain["max_displacement"] > LIMIT)
    assert shook.any() and (plain["success"] & ~shook).any(), plain["max_displacement"]
    np.testing.assert_array_equal(c["success"], plain["success"] & ~shook)
    names = np.array(cause_names(cfg))
    # an IK that missed its tolerance is named the cause of a grasp that failed (failures.py)
    want = np.where(b["res"]["ik_converged"], "unsteady", "ik")
    np.testing.assert_array_equal(names[c["failure"][shook]], want[shook])
    assert "unsteady" in names[c["failure"]]
    np.testing.assert_array_equal(names[c["failure"][~shook]],
                                  np.array(mg.FAILURE_CAUSES)[plain["failure"][~shook]])


@pytest.mark.slow
def test_float64_mjx_gives_c_verdict_on_the_marginal_box(tmp_path):
    """Issue 16: in float64 MJX's verdict is MuJoCo C's on the box the hand barely holds
    (0.065 x 0.17 x 0.20 m at friction 0.8, 0.9 kg: float32 MJX holds it, C drops it) and on a
    firm grip beside it, whose paths stay within 3 mm (a falling box lands elsewhere in each
    engine). A process of its own: jax_enable_x64 is process-wide."""
    import json
    import subprocess
    import sys

    out = tmp_path / "x64.json"
    subprocess.run([sys.executable, "-m", "mjxgrasp.replay.crosscheck", "--x64", "--sizes",
                    ",".join(map(str, ISSUE16)), "0.05,0.218,0.19", "--seeds", "2",
                    "--friction", "0.8", "--mass", "0.9", "--out", str(out)],
                   check=True, timeout=1800)
    s = json.loads(out.read_text())
    assert s["c_success"] == [False, False, True, True], s
    assert s["mjx_success"] == s["c_success"] and s["agreement"] == 1.0
    assert max(s["deviation_m"][2:]) < 0.003, s["deviation_m"]


def test_the_replay_judges_divergence_by_the_engines_rule(scene, batches, monkeypatch):
    """The replay's diverged flag is metrics/thresholds' rule (states_ok: finite and no speed
    of MAX_SPEED or more) over every replayed step, not finiteness alone: moving MAX_SPEED below
    any speed the hand reaches makes every replayed world diverged, and its verdict follows."""
    from mjxgrasp.metrics import thresholds
    from mjxgrasp.replay.crosscheck import c_verdicts, replay_states

    b = batches("mixed")
    cfg, rec, res = b["cfg"], b["rec"], b["res"]
    models = [c_model(scene, s, cfg.object_mass, cfg.friction) for s in b["sizes"][:2]]
    args = (scene, models, rec["qpos0"][:2], rec["ctrl"][:2], rec["force"][:2])
    qpos, diverged = replay_states(*args)
    assert not diverged.any() and np.isfinite(qpos).all()
    monkeypatch.setattr(thresholds, "MAX_SPEED", 1e-6)
    qpos_fast, diverged = replay_states(*args)
    assert diverged.all()
    np.testing.assert_array_equal(qpos_fast, qpos)  # the same steps, judged otherwise
    c = c_verdicts(scene, cfg, models, qpos, {k: v[:2] for k, v in res.items()}, diverged)
    assert c["diverged"].all() and not c["success"].any()
    assert np.all(c["failure"] == mg.FAILURE_CAUSES.index("diverged"))
