"""failure_code and the failure counts on arrays: the physical verdict under "lift" (no physics)."""

import numpy as np

import mjxgrasp as mg
from mjxgrasp.failures import failure_code
from mjxgrasp.report import failure_counts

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
