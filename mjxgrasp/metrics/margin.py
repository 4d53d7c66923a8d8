"""How far a verdict is from flipping: per-rollout verdict margins and the fragility flag.

A float32 MJX verdict and a MuJoCo C replay of the same controls can part where a grip is
marginal: float32 MJX holds the 0.065 x 0.17 x 0.20 m box at friction 0.8, 0.9 kg that C and
float64 MJX drop (experiments/engine_agreement.py). Such verdicts are flagged, not trusted:

  verdict_margin  the smallest normalised distance of a verdict quantity from its threshold,
                  signed so that it is >= 0 for a success and < 0 for a failure (|margin| is how
                  far the verdict is from flipping; 1 is far, a boolean check counts as +-1):
                    lift       (object_rise - (lift_height - max_lift_slip)) / max_lift_slip
                    perturb    (max_displacement threshold - max_displacement) / threshold
                    contacts   (contact_count - min_contacts + 1/2) / min_contacts
                    paper      also (max_spread - spread) / max_spread and the same for the
                               normal sum; ik and diverged count as +-1 (lift protocol: ik)
                  each term clipped to [-1, 1]. A success is the minimum over all terms; a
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

import numpy as np

from mjxgrasp.config import GraspConfig
from mjxgrasp.metrics import thresholds

FRAGILE_MARGIN = 0.1  # |verdict_margin| below this flags the verdict
# a held object with fewer hand contacts at some step after judging is fragile. Robust holds of
# the mixed set keep >= 1 in both engines (a single contact at the lift's start is common)
HOLD_CONTACTS = 1


def verdict_terms(r, cfg: GraspConfig) -> dict:
    """{check: (B,) signed normalised margin in [-1, 1]} of the protocol's checks; r holds the
    GraspResult fields (attributes or a mapping)."""
    get = (lambda k: r[k]) if isinstance(r, dict) else (lambda k: getattr(r, k))

    def clip(x):
        return np.clip(np.asarray(x, np.float32), -1.0, 1.0)  # (B,) float32

    def boolean(ok):
        return np.where(np.asarray(ok), 1.0, -1.0).astype(np.float32)

    count = np.asarray(get("contact_count"))
    limit = thresholds.displacement_limit(cfg)
    terms = {
        "diverged": boolean(~np.asarray(get("diverged"))),
        "contacts": clip((count - cfg.min_contacts + 0.5) / cfg.min_contacts),
        "perturbation": clip((limit - np.asarray(get("max_displacement"))) / limit),
    }
    if cfg.protocol == "lift":
        terms["ik"] = boolean(get("ik_converged"))
        terms["lift"] = clip((np.asarray(get("object_rise")) - thresholds.lift_floor(cfg))
                             / cfg.max_lift_slip)
    else:
        nsn = get("normal_sum_norm_force" if cfg.normal_weighting == "force" else "normal_sum_norm")
        terms["spread"] = clip((cfg.max_spread - np.asarray(get("contact_spread"))) / cfg.max_spread)
        terms["normal_sum"] = clip((cfg.max_normal_sum - np.asarray(nsn)) / cfg.max_normal_sum)
    return terms


def verdict_margin(r, cfg: GraspConfig):
    """(B,) float32: the smallest verdict term (verdict_terms); >= 0 exactly for a success."""
    terms = list(verdict_terms(r, cfg).values())
    out = terms[0]
    for t in terms[1:]:
        out = np.minimum(out, t)
    return out


def fragile(r, cfg: GraspConfig, margin=None):
    """(B,) bool: the verdict may not survive another engine or precision (module docstring)."""
    get = (lambda k: r[k]) if isinstance(r, dict) else (lambda k: getattr(r, k))
    margin = verdict_margin(r, cfg) if margin is None else margin
    lost = np.asarray(get("success")) & (np.asarray(get("hold_contacts")) < HOLD_CONTACTS)
    return (np.abs(margin) < FRAGILE_MARGIN) | lost
