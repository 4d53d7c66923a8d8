"""A check defined here, in the tests, and nowhere in mjxgrasp: the object may move at most
0.25 mm under the perturbation (Algorithm 2's own bound is 20 mm; the shared mixed batch's held
grasps move 0.13-0.46 mm, so it fails some of them). test_failures, test_crosscheck
and test_evaluate run it through the registry, the C replay and the compiled rollout."""

import mjxgrasp as mg

LIMIT = 0.00025  # m
STEADY = mg.register_check(mg.Check("unsteady", "the object moved more than 0.25 mm under the "
                                    "perturbation", ("lift", "paper"),
                                    lambda q, cfg: q["max_displacement"] > LIMIT))
# before the perturbation check, so that it names the cause of a grasp both fail
WITH_STEADY = (*mg.DEFAULT_CHECKS[:-1], "unsteady", mg.DEFAULT_CHECKS[-1])
