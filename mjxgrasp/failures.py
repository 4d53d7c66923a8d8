"""Failure codes: the first reason a rollout failed, in the order the protocol checks them."""

from __future__ import annotations

import jax.numpy as jnp

# code -> name; 0 is success. Under "lift" the codes spread and normal_sum never occur (Algorithm
# 1 is reported, not required); under "paper" ik and lift_slip never occur (the paper's verdict
# is Algorithm 1 and Algorithm 2 only).
FAILURE_CAUSES = (
    "success",
    "diverged",  # non-finite or runaway state: nothing else about the rollout is trusted
    "ik",  # the fingertip IK missed ik_tolerance (lift protocol)
    "no_contact",  # no hand-object contact when the grasp was judged
    "too_few_contacts",  # fewer than min_contacts
    "spread",  # Algorithm 1: contacts spread wider than max_spread (paper protocol)
    "normal_sum",  # Algorithm 1: normal sum above max_normal_sum (paper protocol)
    "lift_slip",  # the object did not rise with the hand (lift protocol)
    "perturbation",  # Algorithm 2: displaced more than max_displacement
)
FAILURE_CODES = {name: code for code, name in enumerate(FAILURE_CAUSES)}


def failure_code(protocol: str, *, diverged, ik_converged, count, min_contacts, spread_ok,
                 normal_ok, lift_passed, perturbation_passed):
    """Per-world int32 code of FAILURE_CAUSES (0 exactly when the protocol's verdict is success).

    protocol is static; the other arguments are arrays of one shape (bools, `count` int).
    """
    checks = [("diverged", diverged)]
    if protocol == "lift":
        checks += [("ik", ~ik_converged), ("no_contact", count == 0),
                   ("too_few_contacts", count < min_contacts), ("lift_slip", ~lift_passed)]
    else:
        checks += [("no_contact", count == 0), ("too_few_contacts", count < min_contacts),
                   ("spread", ~spread_ok), ("normal_sum", ~normal_ok)]
    checks.append(("perturbation", ~perturbation_passed))
    code = jnp.zeros(jnp.shape(diverged), jnp.int32)
    for name, failed in reversed(checks):  # the first failed check wins
        code = jnp.where(failed, FAILURE_CODES[name], code)
    return code
