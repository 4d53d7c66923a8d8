"""failure_code and the failure counts on arrays: the physical verdict under "lift" (no physics)."""

import dataclasses

import numpy as np

import mjxgrasp as mg
from mjxgrasp.metrics.failures import failure_code
from mjxgrasp.report.tables import failure_counts

CODE = mg.FAILURE_CAUSES.index


def codes(protocol="lift", **change):
    """failure_code of one held grasp (everything passing) with `change` (bool arrays)."""
    args = dict(diverged=False, ik_converged=True, plan_usable=True, count=5, min_contacts=4,
                spread_ok=True, normal_ok=True, lift_passed=True, perturbation_passed=True)
    args.update(change)
    return np.asarray(failure_code(protocol, **{k: np.asarray(v) for k, v in args.items()}))


def test_a_held_grasp_whose_ik_missed_its_tolerance_is_a_success():
    assert codes(ik_converged=False) == CODE("success")


def test_an_unusable_plan_fails_as_ik_even_if_held():
    assert codes(plan_usable=False) == CODE("ik")
    assert codes(plan_usable=False, diverged=True) == CODE("diverged")


def test_a_missed_tolerance_is_named_the_cause_of_a_failed_grasp():
    assert codes(ik_converged=False, lift_passed=False) == CODE("ik")
    assert codes(ik_converged=False, count=0) == CODE("ik")
    assert codes(ik_converged=False, perturbation_passed=False) == CODE("ik")
    assert codes(lift_passed=False) == CODE("lift_slip")
    assert codes(ik_converged=False, diverged=True) == CODE("diverged")


def test_the_paper_protocol_never_reports_ik():
    assert codes("paper", ik_converged=False, plan_usable=False) == CODE("success")
    assert codes("paper", plan_usable=False, normal_ok=False) == CODE("normal_sum")


def test_failure_counts_without_codes_follow_the_physical_verdict():
    rows = dict(success=np.array([True, True, False, False]),
                ik_converged=np.array([False, True, False, True]),
                plan_usable=np.array([True, True, True, False]))
    assert failure_counts(rows)["ik"] == 2  # the held grasp with a missed tolerance is not counted
    assert "ik" not in failure_counts(rows, {"protocol": "paper"})


# ------------------------------------------------------------------ the registry (failures.py)
import itertools  # noqa: E402

import jax  # noqa: E402
import pytest  # noqa: E402

from mjxgrasp.errors import ConfigError  # noqa: E402
from mjxgrasp.metrics.failures import Check, cause_names, cause_text, judge, register_check  # noqa: E402

from custom_check import STEADY, WITH_STEADY  # noqa: E402  (tests/custom_check.py)


def reference(protocol, d, conv, usable, count, spread_ok, normal_ok, lift, pert, min_contacts=4):
    """The verdict and first cause as the paper and the lift protocol state them, written out
    by hand (the code before the registry), for one world of Python bools."""
    if protocol == "lift":
        success = usable and count >= min_contacts and lift and pert and not d
        order = [("diverged", d),
                 ("ik", not usable or (not conv and not (count >= min_contacts and lift and pert))),
                 ("no_contact", count == 0), ("too_few_contacts", count < min_contacts),
                 ("lift_slip", not lift), ("perturbation", not pert)]
    else:
        success = count >= min_contacts and spread_ok and normal_ok and pert and not d
        order = [("diverged", d), ("no_contact", count == 0),
                 ("too_few_contacts", count < min_contacts), ("spread", not spread_ok),
                 ("normal_sum", not normal_ok), ("perturbation", not pert)]
    cause = next((name for name, bad in order if bad), "success")
    return success, cause


@pytest.mark.parametrize("protocol", ["lift", "paper"])
def test_the_default_checks_give_the_protocols_verdicts(protocol):
    rows = list(itertools.product([False, True], [False, True], [False, True], [0, 3, 4],
                                  [False, True], [False, True], [False, True], [False, True]))
    cols = [np.array(c) for c in zip(*rows)]
    d, conv, usable, count, spread_ok, normal_ok, lift, pert = cols
    q = dict(diverged=d, ik_converged=conv, plan_usable=usable, contact_count=count,
             contact_spread=np.where(spread_ok, 0.05, 0.2), normal_sum_norm=np.where(normal_ok, 0.1, 2.0),
             normal_sum_norm_force=np.where(normal_ok, 0.1, 2.0), lift_passed=lift,
             perturbation_passed=pert)
    cfg = mg.GraspConfig(protocol=protocol)
    success, code = judge(q, cfg)
    want = [reference(protocol, *r) for r in rows]
    np.testing.assert_array_equal(success, [w[0] for w in want])
    np.testing.assert_array_equal(np.array(mg.FAILURE_CAUSES)[code], [w[1] for w in want])
    assert np.all((code == 0) == success)
    # the same functions on traced jax arrays, as inside the compiled rollout
    js, jc = jax.jit(lambda q: judge(q, cfg))({k: jax.numpy.asarray(v) for k, v in q.items()})
    np.testing.assert_array_equal(js, success)
    np.testing.assert_array_equal(jc, code)


def test_force_weighting_judges_the_force_weighted_normal_sum():
    q = dict(diverged=np.array([False]), contact_count=np.array([5]),
             contact_spread=np.array([0.01]), normal_sum_norm=np.array([0.1]),
             normal_sum_norm_force=np.array([0.9]), perturbation_passed=np.array([True]))
    assert judge(q, mg.GraspConfig(protocol="paper"))[0][0]
    ok, code = judge(q, mg.GraspConfig(protocol="paper", normal_weighting="force"))
    assert not ok[0] and mg.FAILURE_CAUSES[code[0]] == "normal_sum"


def test_a_check_defined_in_a_test_judges_names_and_captions():
    cfg = mg.GraspConfig(checks=WITH_STEADY)
    names = cause_names(cfg)
    assert names[-2:] == ("unsteady", "perturbation") and names[:-2] == mg.FAILURE_CAUSES[:-1]
    assert cause_text(cfg)["unsteady"] == STEADY.text
    q = dict(diverged=np.zeros(3, bool), ik_converged=np.ones(3, bool),
             plan_usable=np.ones(3, bool), contact_count=np.full(3, 5),
             lift_passed=np.ones(3, bool), perturbation_passed=np.array([True, True, False]),
             max_displacement=np.array([0.0001, 0.01, 0.03]))
    ok, code = judge(q, cfg)
    np.testing.assert_array_equal(ok, [True, False, False])
    assert [names[c] for c in code] == ["success", "unsteady", "unsteady"]  # first failure wins
    assert judge(q, mg.GraspConfig())[0].tolist() == [True, True, False]  # not in the defaults
    rows = dict(failure=code)
    assert failure_counts(rows, failure_names=names) == {"unsteady": 2}


def test_bad_checks_are_refused_by_name():
    with pytest.raises(ConfigError, match="already registered"):
        register_check(Check("unsteady", "other", ("lift",), lambda q, cfg: q["diverged"]))
    assert register_check(STEADY) is STEADY  # the same check again is fine
    with pytest.raises(ConfigError, match="unregistered checks \\['wobble'\\]"):
        cause_names(mg.GraspConfig(checks=("diverged", "wobble")))
    with pytest.raises(ConfigError, match="starting with 'diverged'"):
        mg.GraspConfig(checks=("ik", "diverged"))
    with pytest.raises(ConfigError, match="GraspConfig.checks"):
        mg.GraspConfig(checks="diverged")
    with pytest.raises(ConfigError, match="Check.protocols"):
        Check("x", "x", ("push",), lambda q, cfg: q["diverged"])
    with pytest.raises(ConfigError, match="Check.name"):
        Check("success", "x", ("lift",), lambda q, cfg: q["diverged"])


def test_let_go_is_optional_and_fails_a_held_grasp_that_lost_every_contact():
    """The built-in let_go check (not a default): a grasp held through the lift and the
    perturbation whose hand had no contact with the object for let_go_steps consecutive steps
    after the judgement fails as let_go when the config names it; a shorter gap (chatter) does
    not; the defaults still call it held."""
    from mjxgrasp.metrics.failures import DEFAULT_CHECKS

    assert "let_go" not in DEFAULT_CHECKS
    cfg = mg.GraspConfig(checks=(*DEFAULT_CHECKS, "let_go"), let_go_steps=2)
    q = dict(diverged=np.zeros(4, bool), ik_converged=np.ones(4, bool),
             plan_usable=np.ones(4, bool), contact_count=np.full(4, 5),
             lift_passed=np.array([True, True, False, True]), perturbation_passed=np.ones(4, bool),
             hold_contacts=np.array([0, 2, 0, 0], np.int32),
             contact_lost_steps=np.array([2, 0, 7, 1], np.int32))
    names = cause_names(cfg)
    ok, code = judge(q, cfg)
    assert [names[c] for c in code] == ["let_go", "success", "lift_slip", "success"]
    strict = dataclasses.replace(cfg, let_go_steps=1)  # one contact-free step is enough
    assert [names[c] for c in judge(q, strict)[1]] == ["let_go", "success", "lift_slip", "let_go"]
    assert judge(q, mg.GraspConfig())[0].tolist() == [True, True, False, True]
    default = mg.GraspConfig(checks=cfg.checks)  # let_go_steps 1
    assert judge(q, default)[1].tolist() == judge(q, strict)[1].tolist()
    with pytest.raises(ConfigError, match="let_go_steps"):
        mg.GraspConfig(let_go_steps=0)
    assert "let" in cause_text(cfg)["let_go"]


# ------------------------------------------------------ the pose path's checks (failures.py)
from mjxgrasp.grasp.schedule import DIRECTION_NAMES, direction_names  # noqa: E402
from mjxgrasp.metrics.failures import check_margin, judge_poses, pose_checks  # noqa: E402


def ladder(pen, diverged, passed, squeeze_links):
    """The pose path's causes as batch/poses.py wrote them before the registry, one world at a
    time: penetration, diverged, no contact after the approach, the first failed direction."""
    out = []
    for w in range(len(pen)):
        if pen[w]:
            out.append("penetration")
        elif diverged[w].any():
            out.append("diverged")
        elif not passed[w].all():
            out.append("no_contact" if squeeze_links[w] == 0 else
                       "slip " + DIRECTION_NAMES[int(np.argmin(passed[w]))]
                       if passed.shape[1] == 6 else "slip")
        else:
            out.append("")
    return out


@pytest.mark.parametrize("protocol", ["fc", "lift"])
def test_the_pose_checks_give_the_ladders_causes_and_codes(protocol):
    cfg = mg.PoseConfig(protocol=protocol)
    dirs = direction_names(protocol)
    rng = np.random.default_rng(0)
    W, D = 4000, len(dirs)
    depth = rng.choice([0.0, 0.005, cfg.max_penetration, 0.02], W)
    diverged = rng.uniform(size=(W, D)) < 0.05
    displacement = rng.choice([0.0, 0.02, cfg.max_translation, 0.08, np.nan], (W, D),
                              p=[0.3, 0.3, 0.1, 0.2, 0.1])
    rotation = rng.choice([0.0, 5.0, cfg.max_rotation, 30.0], (W, D), p=[0.4, 0.4, 0.1, 0.1])
    pen = depth > cfg.max_penetration
    passed = (displacement < cfg.max_translation) & (rotation < cfg.max_rotation) & ~diverged \
        & ~pen[:, None]
    links = rng.choice([0, 1, 3], W)
    q = dict(start_penetration=depth, diverged=diverged.any(axis=1), squeeze_links=links,
             passed=passed, displacement=displacement, rotation=rotation)
    success, code, cause, margin = judge_poses(q, cfg, dirs)
    np.testing.assert_array_equal(margin >= 0, success)
    want = ladder(pen, diverged, passed, links)
    assert cause.tolist() == want
    assert len(set(want)) == 4 + D  # every cause occurs, held ("") included
    np.testing.assert_array_equal(success, passed.all(axis=1))
    names = ["", *(c for c, _ in pose_checks(dirs))]
    assert [names[c] for c in code] == want and np.all((code == 0) == success)
    for _, check in pose_checks(dirs):  # the margins never contradict the verdicts
        m = check_margin(check, q, cfg)
        np.testing.assert_array_equal(m < 0, check.failed(q, cfg), err_msg=check.name)
        assert np.all((m >= -1) & (m <= 1)), check.name


def test_the_pose_margins_are_the_distances_from_the_limits():
    cfg = mg.PoseConfig()
    checks = dict(pose_checks(DIRECTION_NAMES))
    q = dict(start_penetration=np.array([0.0, 0.005, 0.015]))
    np.testing.assert_allclose(check_margin(checks["penetration"], q, cfg), [1.0, 0.5, -0.5])
    d = np.zeros((3, 6))
    d[:, 1] = [0.0, 0.04, 0.06]
    a = np.zeros((3, 6))
    a[0, 1] = 7.5
    q = dict(displacement=d, rotation=a, passed=(d < 0.05) & (a < 15.0))
    np.testing.assert_allclose(check_margin(checks["slip +x"], q, cfg), [0.5, 0.2, -0.2],
                               rtol=1e-6)
