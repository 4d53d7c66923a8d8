"""GraspParams: the planner's free numbers as one row of traced inputs per world.

The planners (planner.py) place the wrist and the fingertip targets from a few fixed lengths.
evaluate_grasp(..., params=P) replaces them per world with a row of P, so that one compiled call
scores a whole population of grasps over many seeds (mjxgrasp.study.search). Every column is a
length in m; the order of the columns is NAMES:

  depth_offset  added to the depths below the object's top at which the contacts are planned:
                "opposition": every contact (hands.opposition.OPPOSITION_DEPTH, 0.03 m); "thumb_over":
                each thumb depth the plan tries (hand.thumb_depths). Positive: lower contacts.
  lateral       the hand (wrist and every target) moved along the object's width (world y).
  squeeze       how far the targets sit inside the surface (GraspConfig.squeeze).
  overshoot     how far a finger that found no contact keeps going inward
                (GraspConfig.max_overshoot).
  clearance     the pre-grasp tips' distance outside the surface
                (GraspConfig.pregrasp_clearance).
  approach      the wrist's start above its pre-grasp pose (planner.APPROACH_HEIGHT).
  top_gap       "thumb_over" only: the wrist above the object's top (planner.TOP_GAP); the
                opposition wrist's height comes from its table and does not read it.

params=None is today's grasp through today's compiled program (constants, not traced inputs);
GraspParams.default(cfg) is the same grasp as a row, through the traced program. The mount's tilt
of "opposition" (hands.opposition.OPPOSITION_TILT) is not a parameter: it is the palm's
orientation in the model, which the plan's kinematics and MuJoCo C's models share across worlds.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mjxgrasp.config import GraspConfig
from mjxgrasp.errors import InputError
from mjxgrasp.grasp import planner

NAMES = ("depth_offset", "lateral", "squeeze", "overshoot", "clearance", "approach", "top_gap")
# (low, high) in m, inclusive: the box a search explores. Chosen so that every grasp in it is one
# the planner can state (a contact inside the face of a 6 cm box or deeper, pre-grasp tips
# clear of the surface, a wrist start above the object) without claiming the IK reaches it.
BOUNDS = {
    "depth_offset": (-0.02, 0.04),
    "lateral": (-0.03, 0.03),
    "squeeze": (0.0, 0.03),
    "overshoot": (0.0, 0.05),
    "clearance": (0.003, 0.04),
    "approach": (0.02, 0.12),
    "top_gap": (0.02, 0.10),
}
# the columns each strategy's plan reads (a search explores these only)
USED = {"thumb_over": NAMES,
        "opposition": tuple(n for n in NAMES if n != "top_gap")}


@dataclasses.dataclass(frozen=True)
class GraspParams:
    """One grasp's free numbers, m (see the module docstring); BOUNDS holds their ranges."""

    depth_offset: float = 0.0
    lateral: float = 0.0
    squeeze: float = 0.008
    overshoot: float = 0.02
    clearance: float = 0.015
    approach: float = planner.APPROACH_HEIGHT
    top_gap: float = planner.TOP_GAP

    @classmethod
    def default(cls, cfg: GraspConfig | None = None) -> "GraspParams":
        """Today's grasp under cfg: its squeeze, max_overshoot and pregrasp_clearance, the
        planner's constants for the rest."""
        cfg = GraspConfig() if cfg is None else cfg
        return cls(squeeze=cfg.squeeze, overshoot=cfg.max_overshoot,
                   clearance=cfg.pregrasp_clearance)

    def row(self) -> np.ndarray:
        """(P,) float64 in NAMES order."""
        return np.array([getattr(self, n) for n in NAMES], np.float64)

    @classmethod
    def from_row(cls, row) -> "GraspParams":
        """From a (P,) row in NAMES order (checked against BOUNDS)."""
        r = validate_params(row, 1)[0]
        return cls(**{n: float(v) for n, v in zip(NAMES, r)})

    def replace(self, **changes) -> "GraspParams":
        return dataclasses.replace(self, **changes)


def validate_params(params, batch: int) -> np.ndarray | None:
    """params as a (batch, P) float64 array, or None for None.

    Accepts a GraspParams, a sequence of them (one per world), or an array (P,) (every world) or
    (batch, P) in NAMES order. InputError for a wrong shape, a non-finite value or one outside
    BOUNDS, naming the parameter and its range; nothing is compiled before this check."""
    if params is None:
        return None
    if isinstance(params, GraspParams):
        params = params.row()
    elif isinstance(params, (list, tuple)) and params and all(
            isinstance(p, GraspParams) for p in params):
        params = np.stack([p.row() for p in params])
    try:
        a = np.asarray(params, np.float64)
    except (TypeError, ValueError) as e:
        raise InputError(f"params must be a GraspParams or numbers of shape ({len(NAMES)},) or "
                         f"(B, {len(NAMES)}) in the order {NAMES}: {e}") from None
    if a.ndim == 1 and a.shape[0] == len(NAMES):
        a = np.broadcast_to(a, (batch, len(NAMES)))
    if a.shape != (batch, len(NAMES)):
        raise InputError(f"params must have shape ({len(NAMES)},) or ({batch}, {len(NAMES)}) "
                         f"(columns {NAMES}), got {a.shape}")
    for j, name in enumerate(NAMES):
        lo, hi = BOUNDS[name]
        col = a[:, j]
        bad = ~np.isfinite(col) | (col < lo) | (col > hi)
        if np.any(bad):
            raise InputError(f"params: {name} must be in [{lo}, {hi}] m, got "
                             f"{col[np.argmax(bad)]!r} (world {int(np.argmax(bad))})")
    return np.ascontiguousarray(a)


def as_dict(row) -> dict:
    """A (P,) row (a traced array inside the plan stage) as {name: () scalar}."""
    return {n: row[j] for j, n in enumerate(NAMES)}
