"""One definition of each verdict threshold (mjxgrasp/metrics/thresholds.py): changing it moves
the MJX verdicts (rollout.verdicts), impl c's (sim/c_world.py's run, judged by rollout.verdicts),
the MuJoCo C replay's (replay/crosscheck.c_verdicts) and the verdict margins together.

No compile: the worlds are MuJoCo C runs of a hand that stays open above the box (so the box
rests on the table: it never rises and never moves), the MJX verdicts are computed eagerly on
that carry, and the replay reads the same kind of trajectory.
"""

import dataclasses

import jax
import mujoco
import numpy as np
import pytest

import mjxgrasp as mg
from mjxgrasp.metrics import margin, thresholds
from mjxgrasp.replay import crosscheck
from mjxgrasp.sim import c_rollout
from mjxgrasp.sim import rollout as ro
from mjxgrasp.model.c_model import c_model
from mjxgrasp.sim.c_world import World, add_sensors

CFG = mg.GraspConfig(impl="c", force_test=False, approach_steps=10, close_steps=10,
                     settle_steps=5, lift_steps=10, hold_steps=5, perturb_steps=10)


@pytest.fixture(scope="module")
def scene():
    return mg.load_scene()


def _still_inputs(scene, cfg):
    """World inputs that hold the hand at its home pose, with no force on the box."""
    T, q0 = ro.Timeline.of(cfg).total, np.asarray(scene.home_qpos, np.float64)
    fingers, wrist = q0[scene.finger_qpos], q0[np.asarray(scene.wrist_qpos)]
    return dict(qpos0=q0.copy(), wrist_start=wrist, q_open=fingers, q=np.tile(fingers, (T, 1)),
                wrist=np.tile(wrist, (T, 1)), force=np.zeros((T, 3)), q_squeeze=fingers,
                q_overshoot=fingers)


def _world(scene, cfg):
    """impl c's World of the still world (its model: the scene's box with World's sensors)."""
    def model(slots):
        return c_model(scene, np.asarray(mg.CRACKER_BOX_SIZE), cfg.object_mass, cfg.friction,
                       edit=add_sensors(scene, slots))

    return World(scene, cfg, model, _still_inputs(scene, cfg), record=False)


def _verdicts(scene, cfg):
    """(impl c's run, MJX's verdict function on its carry, the C replay) of one still world:
    {engine: {lift_passed, perturbation_passed, success}} and the margin terms."""
    m = scene.mj_model
    run = _world(scene, cfg).run()
    F = scene.hand.n_fingers
    plan = dict(contact=np.zeros((F, 3)))
    ik = dict(converged=np.array(True), residual=np.array(0.0), usable=np.array(True))
    args = c_rollout._verdict_args(scene, ({k: v[None] for k, v in plan.items()}, None,
                                           {k: v[None] for k, v in ik.items()}),
                                   [run["state"]], [run["traj"]], np.ones(1),
                                   np.asarray([mg.CRACKER_BOX_SIZE]), c_rollout.N_SLOTS)
    first = jax.tree_util.tree_map(lambda a: a[0], args)
    names = [f.name for f in dataclasses.fields(ro.SimState)]
    plan1, ik1, carry, traj, friction, size = first
    mjx_out = ro.verdicts(scene, cfg, plan1, ik1, ro.SimState(**{k: carry.get(k) for k in names}),
                          traj, friction, size)
    # the replay reads positions: the box at rest, the hand at home, at every step
    d = mujoco.MjData(m)
    d.qpos[:] = _still_inputs(scene, cfg)["qpos0"]
    mujoco.mj_forward(m, d)
    qpos = np.tile(d.qpos, (1, ro.Timeline.of(cfg).total + 1, 1))
    replay = crosscheck.c_verdicts(scene, cfg, [m], qpos, np.ones(1, bool),
                                   qvel=np.zeros(qpos.shape[:2] + (m.nv,)))
    keys = ("lift_passed", "perturbation_passed", "success")
    out = {"c": {"lift_passed": run["state"]["lift_passed"]},
           "mjx": {k: bool(np.asarray(mjx_out[k])) for k in keys},
           "replay": {k: bool(replay[k][0]) for k in keys}}
    terms = margin.verdict_terms({k: np.asarray(v)[None] for k, v in mjx_out.items()
                                  if k != "judge_contacts"}, cfg)
    return out, terms


@pytest.mark.slow  # three engines' rollouts of their own (16 s)
def test_one_lift_threshold_moves_every_engine(scene, monkeypatch):
    before, terms = _verdicts(scene, CFG)
    # the box stays on the table: no engine sees a lift
    assert before["c"]["lift_passed"] is False
    assert not before["mjx"]["lift_passed"] and not before["replay"]["lift_passed"]
    assert terms["lift_slip"][0] < 0
    monkeypatch.setattr(thresholds, "lift_floor", lambda cfg: -1.0)  # any rise holds now
    after, terms = _verdicts(scene, CFG)
    assert after["c"]["lift_passed"] is True
    assert after["mjx"]["lift_passed"] and after["replay"]["lift_passed"]
    assert terms["lift_slip"][0] > 0


def test_one_perturbation_threshold_moves_every_engine(scene, monkeypatch):
    before, _ = _verdicts(scene, CFG)
    assert before["mjx"]["perturbation_passed"] and before["replay"]["perturbation_passed"]
    monkeypatch.setattr(thresholds, "displacement_limit", lambda cfg: -1e-3)  # nothing passes
    after, _ = _verdicts(scene, CFG)
    assert not after["mjx"]["perturbation_passed"] and not after["replay"]["perturbation_passed"]


def test_one_divergence_test_moves_every_engine(scene, monkeypatch):
    before, _ = _verdicts(scene, CFG)
    assert before["mjx"]["perturbation_passed"]  # nothing diverged
    # a speed limit no state meets: impl c stops at the first step and MJX's verdicts (on its
    # carry) say diverged
    monkeypatch.setattr(thresholds, "MAX_SPEED", -1.0)
    run = _world(scene, CFG).run()
    assert run["state"]["diverged"] is True
    assert not thresholds.state_ok(np.zeros(3), np.zeros(3))
    assert not bool(thresholds.state_ok(jax.numpy.zeros(3), jax.numpy.zeros(3)))
