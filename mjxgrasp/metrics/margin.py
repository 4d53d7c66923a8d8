"""How far a verdict is from flipping: per-rollout verdict margins and the fragility flag.

A float32 MJX verdict and a MuJoCo C replay of the same controls can part where a grip is
marginal: float32 MJX holds the 0.065 x 0.17 x 0.20 m box at friction 0.8, 0.9 kg that C and
float64 MJX drop (experiments/engine_agreement.py). Such verdicts are flagged, not trusted:

  verdict_margin  the smallest signed margin of the protocol's checks (the registry that decides
                  the verdict, metrics/failures.py: each Check gives its own term, check_margin),
                  >= 0 exactly for a success and < 0 for a failure (|margin| is how far the
                  verdict is from flipping; 1 is far, a boolean check counts as +-1):
                    lift_slip         (object_rise - (lift_height - max_lift_slip)) / max_lift_slip
                    perturbation      (max_displacement threshold - max_displacement) / threshold
                    too_few_contacts  (contact_count - min_contacts + 1/2) / min_contacts
                    spread, normal_sum (paper) (max - value) / max
                    let_go (optional) (let_go_steps - 1/2 - contact_lost_steps) / let_go_steps
                    diverged, ik      +-1 (ik reads plan_usable, as the verdict does)
                  each term clipped to [-1, 1]; a failed check's term is < 0 and a passed one's
                  >= 0 whatever its quantity says. A success is the minimum over all terms; a
                  failure needs every failed term to flip, so the minimum is its margin too.
  fragile         |verdict_margin| < FRAGILE_MARGIN (a verdict quantity close to its threshold),
                  or a success whose object lost its grip on the way: no hand-object contact
                  at some step after the grasp was judged (GraspResult.hold_contacts <
                  HOLD_CONTACTS), i.e. it was let go and caught again (a single-world float32
                  replay of a marginal box: contacts 5 -> 0 -> 5 during the lift, held).

What the flag cannot see: a float32 verdict that flips on rounding alone. Such a box can look
like every robust hold in float32 MJX (full rise, several contacts throughout the lift, the same
sag) while MuJoCo C and float64 MJX drop it; no MJX-side quantity tells it apart. Only a second
engine or precision does: the sweep's engine check (summary.json "engine_check") and float64
MJX (docs/engine_agreement.md).

The margins are computed in numpy from GraspResult fields, outside the compiled rollout: changing
the constants recompiles nothing, and no eager JAX operation runs after the rollout (jaxlib's
CPU runtime could hang on one, see batching.cpu_chunk).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from mjxgrasp.config import GraspConfig
from mjxgrasp.metrics.failures import active_checks, check_margin

FRAGILE_MARGIN = 0.1  # |verdict_margin| below this flags the verdict
# a held object with fewer hand contacts at some step after judging is fragile. Robust holds of
# the mixed set keep >= 1 in both engines (a single contact at the lift's start is common)
HOLD_CONTACTS = 1


def verdict_terms(r, cfg: GraspConfig) -> dict:
    """{check name: (B,) float32 signed margin in [-1, 1]} of the checks of cfg's protocol
    (failures.check_margin); r: a GraspResult or a mapping of its fields."""
    q = {k: np.asarray(v) for k, v in r.items()} if isinstance(r, Mapping) else r.to_numpy()
    return {c.name: check_margin(c, q, cfg) for c in active_checks(cfg)}


def verdict_margin(r, cfg: GraspConfig):
    """(B,) float32: the smallest verdict term (verdict_terms); >= 0 exactly for a success."""
    terms = list(verdict_terms(r, cfg).values())
    return np.minimum.reduce(terms) if len(terms) > 1 else terms[0]


def fragile(r, cfg: GraspConfig, margin=None):
    """(B,) bool: the verdict may not survive another engine or precision (module docstring)."""
    get = (lambda k: r[k]) if isinstance(r, Mapping) else (lambda k: getattr(r, k))
    margin = verdict_margin(r, cfg) if margin is None else margin
    lost = np.asarray(get("success")) & (np.asarray(get("hold_contacts")) < HOLD_CONTACTS)
    return (np.abs(margin) < FRAGILE_MARGIN) | lost
