"""The protocols' checks, in one ordered registry: the source of `success`, the failure codes,
the C replay's verdicts, the failure counts and the picture captions, for planned grasps
(evaluate_grasp) and for the grasps people bring (evaluate_poses: pose_checks, judge_poses).

A check reads the quantities of one or more rollouts ({GraspResult field: array}, the fields
every rollout computes before it is judged: diverged, plan_usable, ik_converged, contact_count,
contact_spread, normal_sum_norm, normal_sum_norm_force, lift_passed, perturbation_passed,
object_rise, max_displacement, hold_contacts, q1, ...) and says where it fails. A rollout
succeeds when no check of its protocol fails; its `failure` code is 1 + the index of the first
check (in `checks_of(cfg)` order) that fails it, 0 for success.

Adding a check is one call: define it, `register_check` it, and name it in
`GraspConfig.checks` (which is part of the compile key):

    register_check(Check("tilt", "the object tilted in the hand", ("lift",),
                         lambda q, cfg: q["max_displacement"] > 0.01))
    cfg = GraspConfig(checks=(*DEFAULT_CHECKS, "tilt"))

The functions use only operators (~ | & < ==) and so run on jax arrays inside the compiled
rollout and on numpy arrays in the MuJoCo C replay (crosscheck.c_verdicts) alike.

The grasps people bring are judged by the same rule (the first failing check names the cause)
with their own checks (pose_checks), in numpy: the start's penetration, divergence, no contact
after the approach, then a slip per force direction in the order the protocol pushes.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Mapping, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp import directions as dirs
from mjxgrasp.config import PROTOCOLS, GraspConfig
from mjxgrasp.errors import ConfigError
from mjxgrasp.metrics import fc, thresholds
from mjxgrasp.pose_config import POSE_PROTOCOLS, PoseConfig

ALL_PROTOCOLS = tuple(dict.fromkeys(PROTOCOLS + POSE_PROTOCOLS))  # a Check's protocols, of either


@dataclasses.dataclass(frozen=True)
class Check:
    """One check of the grasp protocol.

    name: the failure cause it names (a key of the failure counts, summary.json's failures).
    text: what its failure means, in words (picture titles).
    protocols: the protocols it applies under (GraspConfig's "lift", "paper"; PoseConfig's).
    failed: (quantities, cfg) -> bool array (...): where the check fails the grasp (cfg: a
        GraspConfig, or a PoseConfig for the pose checks).
    suspect: optional (quantities, cfg) -> bool array: where this check is named the cause of a
        grasp that failed anyway, without failing a grasp that held (the IK's tolerance under
        "lift": a held grasp whose IK missed 1e-5 m is a success).
    margin: optional (quantities, cfg) -> float array (numpy): the check's quantity as a signed,
        normalised distance from its threshold, positive where it passes (1 is far); None: a
        boolean check, +-1. Its sign is `failed`'s wherever the two disagree (check_margin), so
        the verdict margin cannot contradict the verdict.
    """

    name: str
    text: str
    protocols: tuple[str, ...]
    failed: Callable[[Mapping, GraspConfig | PoseConfig], object]
    suspect: Callable[[Mapping, GraspConfig | PoseConfig], object] | None = None
    margin: Callable[[Mapping, GraspConfig | PoseConfig], object] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.isidentifier() or self.name == "success":
            raise ConfigError(f"Check.name must be an identifier other than 'success', got "
                              f"{self.name!r}")
        bad = [p for p in self.protocols if p not in ALL_PROTOCOLS]
        if not self.protocols or bad:
            raise ConfigError(f"Check.protocols must be a non-empty subset of {ALL_PROTOCOLS}, "
                              f"got {self.protocols!r}")
        if not callable(self.failed) or not all(f is None or callable(f)
                                                 for f in (self.suspect, self.margin)):
            raise ConfigError(f"Check {self.name!r}: failed (and suspect, margin) must be "
                              "callables (quantities, cfg) -> array")


def _normal_sum(q, cfg):
    return q["normal_sum_norm_force" if cfg.normal_weighting == "force" else "normal_sum_norm"]


def _f(q, key):
    return np.asarray(q[key], np.float64)


BOTH = ("lift", "paper")
# nothing else about a rollout is trusted: the first check of both paths
DIVERGED = Check("diverged", "the simulation diverged", ALL_PROTOCOLS, lambda q, cfg: q["diverged"])
# Under "lift" Algorithm 1 is reported, not required; under "paper" the verdict is Algorithm 1
# and Algorithm 2 only (no ik, no lift).
_DEFAULT = (
    DIVERGED,
    # the plan is unusable (a contact target beyond a pad radius of where the IK put the tip),
    # or the IK missed ik_tolerance and the grasp failed too
    Check("ik", "the grasp plan is out of the hand's reach", ("lift",),
          lambda q, cfg: ~q["plan_usable"], suspect=lambda q, cfg: ~q["ik_converged"]),
    Check("no_contact", "no hand-object contact when judged", BOTH,
          lambda q, cfg: q["contact_count"] == 0,
          margin=lambda q, cfg: (_f(q, "contact_count") - 0.5) / cfg.min_contacts),
    Check("too_few_contacts", "too few contacts when judged", BOTH,
          lambda q, cfg: q["contact_count"] < cfg.min_contacts,
          margin=lambda q, cfg: ((_f(q, "contact_count") - cfg.min_contacts + 0.5)
                                 / cfg.min_contacts)),
    Check("spread", "contacts spread too wide (Algorithm 1)", ("paper",),
          lambda q, cfg: q["contact_spread"] > cfg.max_spread,
          margin=lambda q, cfg: (cfg.max_spread - _f(q, "contact_spread")) / cfg.max_spread),
    Check("normal_sum", "contact normals do not cancel (Algorithm 1)", ("paper",),
          lambda q, cfg: _normal_sum(q, cfg) > cfg.max_normal_sum,
          margin=lambda q, cfg: ((cfg.max_normal_sum - np.asarray(_normal_sum(q, cfg), float))
                                 / cfg.max_normal_sum)),
    Check("lift_slip", "the object slipped out during the lift", ("lift",),
          lambda q, cfg: ~q["lift_passed"],
          margin=lambda q, cfg: ((_f(q, "object_rise") - thresholds.lift_floor(cfg))
                                 / cfg.max_lift_slip)),
    Check("perturbation", "the perturbation displaced the object (Algorithm 2)", BOTH,
          lambda q, cfg: ~q["perturbation_passed"],
          margin=lambda q, cfg: ((thresholds.displacement_limit(cfg) - _f(q, "max_displacement"))
                                 / thresholds.displacement_limit(cfg))),
)
_REGISTRY: dict[str, Check] = {c.name: c for c in _DEFAULT}
DEFAULT_CHECKS = tuple(c.name for c in _DEFAULT)  # GraspConfig.checks=None means these
FAILURE_CAUSES = ("success", *DEFAULT_CHECKS)  # code -> name under the default checks
FAILURE_CODES = {name: code for code, name in enumerate(FAILURE_CAUSES)}


def register_check(check: Check) -> Check:
    """Make `check` nameable in GraspConfig.checks (in this process; a worker process that runs
    the config registers it too). A name registers once: ConfigError for another check of a
    name already taken (a compiled rollout keys on the names)."""
    if not isinstance(check, Check):
        raise ConfigError(f"register_check takes a Check, got {type(check).__name__}")
    old = _REGISTRY.get(check.name)
    if old is not None and old is not check:
        raise ConfigError(f"a check named {check.name!r} is already registered")
    _REGISTRY[check.name] = check
    return check


# Optional, not in DEFAULT_CHECKS: name it in GraspConfig.checks to fail a held grasp that lost
# every hand-object contact for GraspConfig.let_go_steps consecutive steps after it was judged
# (let go and caught again): a grip float32 MJX may keep where MuJoCo C drops it
# (docs/engine_agreement.md has the agreement it gives).
LET_GO = register_check(Check(
    "let_go", "the hand let go of the object after the grasp and caught it again", ("lift",),
    lambda q, cfg: thresholds.let_go(cfg, q["contact_lost_steps"]),
    margin=lambda q, cfg: ((cfg.let_go_steps - 0.5 - _f(q, "contact_lost_steps"))
                           / cfg.let_go_steps)))


def checks_of(cfg: GraspConfig) -> tuple[Check, ...]:
    """The ordered checks of cfg (cfg.checks, or DEFAULT_CHECKS), of every protocol."""
    names = DEFAULT_CHECKS if cfg.checks is None else cfg.checks
    unknown = [n for n in names if n not in _REGISTRY]
    if unknown:
        raise ConfigError(f"GraspConfig.checks names unregistered checks {unknown}; registered: "
                          f"{sorted(_REGISTRY)} (mjxgrasp.metrics.failures.register_check)")
    return tuple(_REGISTRY[n] for n in names)


def active_checks(cfg: GraspConfig) -> tuple[Check, ...]:
    """The checks of cfg that apply under its protocol, in order."""
    return tuple(c for c in checks_of(cfg) if cfg.protocol in c.protocols)


# a failed check's margin is at most this far below 0, a passed one's at least 0
_FAILED_AT_MOST = -1e-6


def check_margin(check: Check, quantities: Mapping, cfg: GraspConfig) -> np.ndarray:
    """float32 array: `check`'s signed margin in [-1, 1] (Check.margin clipped, or +-1), < 0
    exactly where check.failed fails (numpy, outside the compiled rollout)."""
    failed = np.asarray(check.failed(quantities, cfg), bool)
    if check.margin is None:
        return np.where(failed, -1.0, 1.0).astype(np.float32)
    m = np.clip(np.asarray(check.margin(quantities, cfg), np.float32), -1.0, 1.0)
    return np.where(failed, np.minimum(m, _FAILED_AT_MOST), np.maximum(m, 0.0)).astype(np.float32)


def cause_names(cfg: GraspConfig) -> tuple[str, ...]:
    """failure code -> cause name under cfg ("success" is 0)."""
    return ("success", *(c.name for c in checks_of(cfg)))


def cause_text(cfg: GraspConfig) -> dict[str, str]:
    """{cause name: what it means}, for captions."""
    return {c.name: c.text for c in checks_of(cfg)}


def judge(quantities: Mapping, cfg: GraspConfig):
    """(success, failure) of rollouts from their quantities (see the module docstring): bool and
    int32 arrays of the quantities' shape, jax arrays if any check returns one, else numpy."""
    active = [(code, c) for code, c in enumerate(checks_of(cfg), 1) if cfg.protocol in c.protocols]
    return _first_failure(active, quantities, cfg)


def _first_failure(coded, quantities: Mapping, cfg):
    """judge's rule on the (code, Check) pairs `coded`: (success, code of the first failing
    check or 0)."""
    failed = [(code, c.failed(quantities, cfg), c) for code, c in coded]
    is_jax = any(isinstance(f, jax.Array) for _, f, _ in failed)
    xp = jnp if is_jax else np
    shape = np.shape(quantities["diverged"])
    fails = xp.zeros(shape, bool)
    for _, f, _ in failed:
        fails = fails | f
    success = ~fails
    code = xp.zeros(shape, xp.int32)
    for c, f, check in reversed(failed):  # the first failing check wins
        if check.suspect is not None:
            f = f | (check.suspect(quantities, cfg) & fails)
        code = xp.where(f, c, code).astype(xp.int32)
    return success, code


def failure_code(protocol: str, *, diverged, ik_converged, plan_usable, count, min_contacts,
                 spread_ok, normal_ok, lift_passed, perturbation_passed):
    """Per-world int32 code of FAILURE_CAUSES under the default checks (0 exactly when the
    protocol's verdict is success), from the checks' outcomes; arrays of one shape."""
    cfg = GraspConfig(protocol=protocol, min_contacts=int(min_contacts))
    q = dict(diverged=diverged, ik_converged=ik_converged, plan_usable=plan_usable,
             contact_count=count, contact_spread=np.where(spread_ok, 0.0, np.inf),
             normal_sum_norm=np.where(normal_ok, 0.0, np.inf),
             lift_passed=lift_passed, perturbation_passed=perturbation_passed)
    return judge({k: np.asarray(v) for k, v in q.items()}, cfg)[1]


# The pose path's checks (evaluate_poses), on numpy quantities of W worlds: start_penetration
# (W,) m, the deeper of the start's hand-object and hand-hand overlaps; diverged (W,), in any
# direction; squeeze_links (W,), hand bodies touching the object after the approach; passed,
# displacement m and rotation degrees (W, D) per direction, at the check it stopped at
# (metrics/fc.py's Verdict; a direction not run is not passed, its displacement NaN).
PENETRATION = Check(
    "penetration", "the start penetrates deeper than max_penetration (not simulated)",
    POSE_PROTOCOLS, lambda q, cfg: q["start_penetration"] > cfg.max_penetration,
    margin=lambda q, cfg: ((cfg.max_penetration - _f(q, "start_penetration"))
                           / fc.MAX_PENETRATION))
# named the cause of a grasp that failed anyway (a grasp held without contact is held)
NO_SQUEEZE_CONTACT = Check(
    "no_contact", "no hand body touches the object after the approach", POSE_PROTOCOLS,
    lambda q, cfg: np.zeros(np.shape(q["squeeze_links"]), bool),
    suspect=lambda q, cfg: np.asarray(q["squeeze_links"]) == 0)


def _slip(j: int, direction: str, name: str) -> Check:
    """Check `name` of direction j: the object held within max_translation m and max_rotation
    degrees at every check; margin: the nearer limit at its stop, a direction not run -1."""
    def margin(q, cfg):
        m = np.minimum((cfg.max_translation - _f(q, "displacement")[..., j]) / cfg.max_translation,
                       (cfg.max_rotation - _f(q, "rotation")[..., j]) / cfg.max_rotation)
        return np.nan_to_num(m, nan=-1.0)

    return Check(name, f"the object slipped out along {direction}",
                 POSE_PROTOCOLS, lambda q, cfg: ~np.asarray(q["passed"], bool)[..., j],
                 margin=margin)


@functools.cache
def pose_checks(directions: tuple[str, ...]) -> tuple[tuple[str, Check], ...]:
    """The pose path's checks in order for worlds judged in `directions` (names of
    directions.py's table in the protocol's order, or the one ("lift",)), each with its cause
    as results.csv names it: penetration, diverged, no_contact, then per direction
    "slip <name>" ("slip" for a single direction). Failure code: 1 + the index here."""
    slips = [("slip", _slip(0, directions[0], "slip"))] if len(directions) == 1 else [
        (f"slip {d}", _slip(j, d, f"slip_{dirs.label(d)}")) for j, d in enumerate(directions)]
    return (("penetration", PENETRATION), ("diverged", DIVERGED),
            ("no_contact", NO_SQUEEZE_CONTACT), *slips)


def judge_poses(quantities: Mapping, cfg: PoseConfig, directions: Sequence[str]):
    """(success (W,) bool, failure code (W,) int32, cause (W,) object: "" where held, else the
    first failing check's cause, verdict margin (W,) float32: the smallest check_margin, >= 0
    exactly where held) of W worlds from their quantities (pose_checks)."""
    checks = pose_checks(tuple(directions))
    success, code = _first_failure([(k, c) for k, (_, c) in enumerate(checks, 1)],
                                   quantities, cfg)
    margin = np.minimum.reduce([check_margin(c, quantities, cfg) for _, c in checks])
    cause = np.array(["", *(name for name, _ in checks)], dtype=object)[code]
    return success, code, cause, margin
