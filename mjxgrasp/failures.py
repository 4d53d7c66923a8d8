"""Failure codes: the first reason a rollout failed, in the order the protocol checks them."""

from __future__ import annotations

import jax.numpy as jnp

# code -> name; 0 is success. Under "lift" the codes spread and normal_sum never occur (Algorithm
# 1 is reported, not required); under "paper" ik and lift_slip never occur (the paper's verdict
# is Algorithm 1 and Algorithm 2 only).
FAILURE_CAUSES = (
    "success",
    "diverged",  # non-finite or runaway state: nothing else about the rollout is trusted
    "ik",  # the plan is unusable (a contact target beyond a pad radius of where the IK put the
    # tip), or the IK missed ik_tolerance and the grasp failed too (lift protocol)
    "no_contact",  # no hand-object contact when the grasp was judged
    "too_few_contacts",  # fewer than min_contacts
    "spread",  # Algorithm 1: contacts spread wider than max_spread (paper protocol)
    "normal_sum",  # Algorithm 1: normal sum above max_normal_sum (paper protocol)
    "lift_slip",  # the object did not rise with the hand (lift protocol)
    "perturbation",  # Algorithm 2: displaced more than max_displacement
)
FAILURE_CODES = {name: code for code, name in enumerate(FAILURE_CAUSES)}


def failure_code(protocol: str, *, diverged, ik_converged, plan_usable, count, min_contacts,
                 spread_ok, normal_ok, lift_passed, perturbation_passed):
    """Per-world int32 code of FAILURE_CAUSES (0 exactly when the protocol's verdict is success).

    protocol is static; the other arguments are arrays of one shape (bools, `count` int).
    Under "lift" the verdict is physical: an IK that missed its tolerance (~ik_converged) does
    not fail a grasp that held, but is named as the cause ("ik") of one that failed for another
    reason (diverged excepted); an unusable plan (~plan_usable) fails the grasp as "ik".
    """
    checks = [("diverged", diverged)]
    if protocol == "lift":
        physical = ((count < min_contacts) | ~lift_passed | ~perturbation_passed)
        checks += [("ik", ~plan_usable | (~ik_converged & physical)), ("no_contact", count == 0),
                   ("too_few_contacts", count < min_contacts), ("lift_slip", ~lift_passed)]
    else:
        checks += [("no_contact", count == 0), ("too_few_contacts", count < min_contacts),
                   ("spread", ~spread_ok), ("normal_sum", ~normal_ok)]
    checks.append(("perturbation", ~perturbation_passed))
    code = jnp.zeros(jnp.shape(diverged), jnp.int32)
    for name, failed in reversed(checks):  # the first failed check wins
        code = jnp.where(failed, FAILURE_CODES[name], code)
    return code
