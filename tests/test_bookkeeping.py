"""One definition of each phase rule (mjxgrasp/sim/bookkeeping.py): moving one moves the MJX
scan's bookkeeping (its per-step forms, rollout.after_step), impl c's (sim/c_world.py: the
trajectory forms over its recorded readings) and the MuJoCo C replay's (crosscheck.c_verdicts).

The quick tests compile nothing: the still world of tests/test_thresholds.py (a hand that stays
open above the box: no contact after the judgement, every step of the hold is contact-free),
stepped by impl c; the MJX scan's per-step rules run eagerly over impl c's own readings of its
steps, and the replay reads the same kind of trajectory. The slow test runs the MJX rollout
itself (one compile of a 50-step rollout) with the rule moved.
"""

import types

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import mjxgrasp as mg
from mjxgrasp.replay import crosscheck
from mjxgrasp.sim import bookkeeping as bk
from mjxgrasp.sim import rollout as ro
from mjxgrasp.sim.contacts import HandContacts
from test_thresholds import CFG, _still_inputs, _world

TL = ro.Timeline.of(CFG)
HOLD_STEPS = TL.total - TL.lift0  # steps after the judgement: all contact-free here
LATE = TL.total - TL.pert0  # the perturbation's steps


def _late_hold(tl, t):
    """A moved `holding` window: the hold's counts from the perturbation on."""
    return t >= tl.pert0


@pytest.fixture(scope="module")
def scene():
    return mg.load_scene()


def _c_run(scene, monkeypatch):
    """(impl c's run of the still world, the Readings and tips0 its bookkeeping read)."""
    seen = {}
    real = bk.carry_over

    def spy(cfg, tl, r, tips0):
        seen.update(r=r, tips0=tips0)
        return real(cfg, tl, r, tips0)

    with monkeypatch.context() as mp:
        mp.setattr(bk, "carry_over", spy)
        run = _world(scene, CFG).run()
    return run, seen["r"], seen["tips0"]


def _scan(r: bk.Readings, tips0: np.ndarray, n_fingers: int):
    """The MJX scan's per-step bookkeeping (bookkeeping.*_step, as rollout.after_step calls
    them) over recorded Readings, eagerly; the carry starts as rollout.initial_state's."""
    T, N = r.con.mask.shape
    f = jnp.float32
    s = types.SimpleNamespace(
        alpha=jnp.zeros(n_fingers, f), first_valid=jnp.array(-1, jnp.int32),
        tip_prev=jnp.asarray(tips0, f), tip_start=jnp.asarray(tips0, f),
        path_len=jnp.zeros(n_fingers, f), tip_judge=jnp.asarray(tips0, f),
        judge_pos=jnp.zeros((N, 3), f), judge_normal=jnp.zeros((N, 3), f),
        judge_mask=jnp.zeros(N, bool), judge_force=jnp.zeros(N, f), judge_center=jnp.zeros(3, f),
        z_lift0=jnp.zeros((), f), rise=jnp.zeros((), f), ref=jnp.zeros(3, f),
        max_disp=jnp.zeros((), f), hold_contacts=jnp.array(N, jnp.int32),
        lost_run=jnp.zeros((), jnp.int32), lost_steps=jnp.zeros((), jnp.int32))
    for t in range(T):
        x = jax.tree_util.tree_map(
            lambda a: jnp.asarray(a[t], f if a.dtype == np.float64 else None), r)
        tj = jnp.int32(t)
        s = types.SimpleNamespace(**{**vars(s), **bk.close_step(CFG, TL, n_fingers, s, x, tj),
                                     **bk.judge_step(TL, s, x, tj),
                                     **bk.perturb_step(CFG, TL, s, x, tj),
                                     **bk.hold_step(TL, s, x, tj)})
    return s


def _replay(scene):
    """The replay's verdicts of the still world (the box at rest, the hand at home)."""
    m = scene.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = _still_inputs(scene, CFG)["qpos0"]
    mujoco.mj_forward(m, d)
    qpos = np.tile(d.qpos, (1, TL.total + 1, 1))
    return crosscheck.c_verdicts(scene, CFG, [m], qpos, np.ones(1, bool),
                                 qvel=np.zeros(qpos.shape[:2] + (m.nv,)))


def _all(scene, monkeypatch):
    run, r, tips0 = _c_run(scene, monkeypatch)
    s = _scan(r, tips0, scene.hand.n_fingers)
    rep = _replay(scene)
    return run["state"], s, rep


def test_the_scan_and_c_forms_agree_on_recorded_readings(scene, monkeypatch):
    """The per-step forms (MJX) and the trajectory forms (C) give one carry from the same
    readings (float32 against float64)."""
    c, s, _ = _all(scene, monkeypatch)
    assert int(s.first_valid) == c["first_valid"]
    assert int(s.hold_contacts) == c["hold_contacts"] and int(s.lost_steps) == c["lost_steps"]
    for k in ("tip_start", "path_len", "tip_judge", "judge_center", "rise", "max_disp"):
        np.testing.assert_allclose(np.asarray(getattr(s, k)), c[k], atol=1e-5, err_msg=k)


def test_one_hold_window_moves_every_engine(scene, monkeypatch):
    c, s, rep = _all(scene, monkeypatch)
    # the hand never touches the box: every step after the judgement is contact-free
    assert c["hold_contacts"] == 0 and int(s.hold_contacts) == 0 and rep["hold_contacts"][0] == 0
    assert c["lost_steps"] == int(s.lost_steps) == rep["contact_lost_steps"][0] == HOLD_STEPS
    monkeypatch.setattr(bk, "holding", _late_hold)
    c, s, rep = _all(scene, monkeypatch)
    assert c["lost_steps"] == int(s.lost_steps) == rep["contact_lost_steps"][0] == LATE


def test_the_longest_run_has_one_definition():
    """longest_free_run (the trajectory form) is the largest of free_run's per-step values."""
    rng = np.random.default_rng(0)
    for _ in range(50):
        free = rng.random(rng.integers(0, 40)) < 0.6
        run, longest = 0, 0
        for f in free:
            run = int(bk.free_run(np.int64(run), np.bool_(f)))
            longest = max(longest, run)
        assert bk.longest_free_run(free) == longest


def test_every_reader_returns_the_contact_record(scene):
    """The replay's contact reader returns HandContacts, normals into the object."""
    m = scene.mj_model
    c = crosscheck.c_contacts(scene, m, np.asarray(scene.home_qpos, np.float64))
    assert isinstance(c, HandContacts) and c.pos.shape[1:] == (3,) and c.mask.all()


def _still_plan(scene, dt=jnp.float32):
    """plan_and_solve's output of the still world (hand held at its home pose)."""
    q0 = np.asarray(scene.home_qpos)
    fingers, wrist = q0[scene.finger_qpos], q0[np.asarray(scene.wrist_qpos)]
    F = scene.hand.n_fingers
    plan = dict(wrist_start=wrist, wrist=wrist, q_open=fingers, contact=np.zeros((F, 3)))
    ik = dict(q_overshoot=fingers, converged=np.array(True), residual=np.array(0.0),
              usable=np.array(True))
    cast = lambda a: jnp.asarray(a, dt if np.asarray(a).dtype.kind == "f" else None)  # noqa
    return (jax.tree_util.tree_map(cast, plan), cast(np.tile(fingers, (3, 1))),
            jax.tree_util.tree_map(cast, ik))


@pytest.mark.slow
def test_the_mjx_rollout_moves_with_the_hold_window(scene, monkeypatch):
    """The MJX rollout itself (its lax.scan, one compile) with the moved window counts the
    contact-free run impl c and the replay count with it."""
    from mujoco import mjx

    monkeypatch.setattr(bk, "holding", _late_hold)
    m = mjx.put_model(scene.mj_model)
    size = jnp.asarray(mg.CRACKER_BOX_SIZE, jnp.float32)
    planned = _still_plan(scene)
    out = jax.jit(lambda p: ro.rollout(scene, m, size, jnp.uint32(0), CFG, planned=p))(planned)
    c, _, rep = _all(scene, monkeypatch)
    assert int(out["contact_lost_steps"]) == c["lost_steps"] == rep["contact_lost_steps"][0] \
        == LATE
