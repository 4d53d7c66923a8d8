"""Verdict margins and the fragility flag (mjxgrasp.metrics.margin) on hand-made results."""

import numpy as np
import pytest

import mjxgrasp as mg
from mjxgrasp.metrics import thresholds
from mjxgrasp.metrics.failures import DEFAULT_CHECKS, Check, judge, register_check
from mjxgrasp.metrics.margin import (FRAGILE_MARGIN, HOLD_CONTACTS, fragile, verdict_margin,
                                     verdict_terms)

CFG = mg.GraspConfig()  # lift: rise >= 0.08 m, displacement <= 0.02 m, >= 4 contacts


def result(**kw):
    """Four lift-protocol rollouts: held with room, held at the rise threshold, dropped, IK
    failure; fields overridden by kw."""
    r = dict(success=np.array([True, True, False, False]),
             ik_converged=np.array([True, True, True, False]),
             plan_usable=np.array([True, True, True, False]),
             diverged=np.zeros(4, bool),
             contact_count=np.array([5, 5, 5, 5]),
             object_rise=np.array([0.0995, 0.0805, 0.003, 0.099]),
             max_displacement=np.array([0.001, 0.001, 0.0, 0.001]),
             hold_contacts=np.array([4, 4, 0, 4]),
             contact_lost_steps=np.array([0, 0, 50, 0]))
    r.update(kw)
    # the verdict's booleans as the rollout computes them (metrics/thresholds.py)
    r.setdefault("lift_passed", thresholds.lift_passed(CFG, r["object_rise"], r["diverged"]))
    r.setdefault("perturbation_passed", thresholds.perturbation_passed(
        CFG, r["max_displacement"], r["diverged"]))
    return r


def test_margin_sign_is_the_verdict_and_size_is_the_distance():
    r = result()
    m = np.asarray(verdict_margin(r, CFG))
    assert np.all((m >= 0) == r["success"])
    # held with room: the smallest term is the contact count (5 of 4: 1.5 / 4)
    assert m[0] == pytest.approx(1.5 / 4)
    # held 0.5 mm above the rise threshold of 80 mm: 0.5 / 20 of the slip allowance
    assert m[1] == pytest.approx(0.0005 / CFG.max_lift_slip, rel=1e-4)
    assert m[2] == -1.0  # rise 3 mm: the lift term clips at -1
    assert m[3] == -1.0  # IK failure: a boolean check
    terms = verdict_terms(r, CFG)
    assert set(terms) == {"diverged", "ik", "no_contact", "too_few_contacts", "lift_slip",
                          "perturbation"}


def test_margin_is_the_registry_verdict():
    """Each check's term has the sign of its own verdict, so (margin >= 0) == judge's success,
    also where a quantity and its boolean part (the booleans decide)."""
    r = result(ik_converged=np.array([False, True, True, False]))  # held, IK missed 1e-5 m
    success, _ = judge(r, CFG)
    m = verdict_margin(r, CFG)
    np.testing.assert_array_equal(m >= 0, success)
    assert success[0] and m[0] == pytest.approx(1.5 / 4)  # the ik check reads plan_usable
    # the rise says held, the lift's boolean says dropped: a failure, just below 0
    odd = result(lift_passed=np.array([False, True, False, True]),
                 success=np.array([False, True, False, False]))
    m = verdict_margin(odd, CFG)
    np.testing.assert_array_equal(m >= 0, judge(odd, CFG)[0])
    assert -FRAGILE_MARGIN < m[0] < 0


def test_optional_and_users_checks_enter_the_margin():
    let_go = CFG.replace(checks=(*DEFAULT_CHECKS, "let_go"))
    r = result(contact_lost_steps=np.array([0, 3, 50, 0]))  # the second held, then let go
    success, _ = judge(r, let_go)
    assert not success[1] and judge(r, CFG)[0][1]
    np.testing.assert_array_equal(verdict_margin(r, let_go) >= 0, success)
    assert "let_go" in verdict_terms(r, let_go) and "let_go" not in verdict_terms(r, CFG)
    register_check(TILT)
    tilt = CFG.replace(checks=(*DEFAULT_CHECKS, "margin_test_tilt"))
    r = result(max_displacement=np.array([0.001, 0.015, 0.0, 0.001]))
    success, _ = judge(r, tilt)
    assert not success[1]
    m = verdict_margin(r, tilt)
    np.testing.assert_array_equal(m >= 0, success)
    assert m[1] == -1.0  # a check without a margin of its own counts +-1


TILT = Check("margin_test_tilt", "the object moved over 1 cm", ("lift",),
             lambda q, cfg: q["max_displacement"] > 0.01)


def test_fragile_near_a_threshold_or_after_a_lost_grip():
    f = np.asarray(fragile(result(), CFG))
    np.testing.assert_array_equal(f, [False, True, False, False])
    # a held object that lost its grip on the way (issue 16's float32 regrip) is fragile
    lost = result(hold_contacts=np.array([HOLD_CONTACTS - 1, 4, 0, 4]))
    np.testing.assert_array_equal(np.asarray(fragile(lost, CFG)), [True, True, False, False])
    # a displacement just past the perturbation threshold: a fragile failure
    near = result(success=np.array([False, True, False, False]),
                  max_displacement=np.array([0.0201, 0.001, 0.0, 0.001]))
    assert not near["perturbation_passed"][0]
    m = np.asarray(verdict_margin(near, CFG))
    assert -FRAGILE_MARGIN < m[0] < 0
    assert bool(np.asarray(fragile(near, CFG))[0])


def test_paper_protocol_terms():
    cfg = mg.GraspConfig(protocol="paper")
    r = result(success=np.array([False, False, False, False]), contact_spread=np.full(4, 0.114),
               normal_sum_norm=np.full(4, 3.08), normal_sum_norm_force=np.full(4, 0.18))
    terms = verdict_terms(r, cfg)
    assert set(terms) == {"diverged", "no_contact", "too_few_contacts", "perturbation", "spread",
                          "normal_sum"}
    np.testing.assert_allclose(terms["spread"], -0.14, rtol=1e-5)
    np.testing.assert_allclose(terms["normal_sum"], -1.0)
    w = verdict_terms(r, cfg.replace(normal_weighting="force"))
    np.testing.assert_allclose(w["normal_sum"], (0.5 - 0.18) / 0.5, rtol=1e-5)


def test_engine_check_sample_takes_picks_then_the_most_fragile():
    """render.study_sample: one success and one failure per size first (the pictures), then the
    fragile and smallest-margin others, up to one recording batch (8)."""
    from mjxgrasp.viz.render import MAX_WORLDS, study_sample

    size = np.repeat([[0.05, 0.158, 0.21], [0.06, 0.158, 0.21]], 6, axis=0)
    rows = dict(size_x=size[:, 0], size_y=size[:, 1], size_z=size[:, 2],
                seed=np.tile(np.arange(6), 2), success=np.array([True] * 5 + [False] + [True] * 6),
                verdict_margin=np.array([0.4, 0.3, 0.05, 0.4, 0.4, -1.0,
                                         0.4, 0.4, 0.4, 0.2, 0.4, 0.4]),
                fragile=np.array([False, False, True, False, False, False,
                                  False, False, False, False, False, True]))
    sizes, seeds, n_picks = study_sample(rows)
    assert n_picks == 3 and len(seeds) == MAX_WORLDS
    assert seeds[:3].tolist() == [0, 5, 0]  # success, failure of size 1; success of size 2
    np.testing.assert_allclose(sizes[:3, 0], [0.05, 0.05, 0.06])
    # then the fragile ones (size 1 seed 2, size 2 seed 5), then the smallest |margin|
    assert [(round(s, 3), k) for s, k in zip(sizes[3:6, 0], seeds[3:6])] == [
        (0.05, 2), (0.06, 5), (0.06, 3)]
    # every pick is a distinct world of the rows
    picked = {(round(float(s), 3), int(k)) for s, k in zip(sizes[:, 0], seeds)}
    assert len(picked) == len(seeds)
    assert picked <= {(round(float(s), 3), int(k)) for s, k in zip(rows["size_x"], rows["seed"])}
