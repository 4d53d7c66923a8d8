"""GraspResult: what evaluate_grasp returns, one row per world (a registered pytree dataclass)."""

from __future__ import annotations

import dataclasses
from typing import Optional

import jax
import numpy as np


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class GraspResult:
    """Per-rollout results; every field has leading dimension B (one row per world). F is the
    hand's finger count (scene.hand.fingers, in that order): 5 for the DexHand, 4 for
    "fourfinger".

    | field                 | shape        | meaning                                                   |
    |-----------------------|--------------|-----------------------------------------------------------|
    | success               | (B,) bool    | the protocol's verdict (see GraspConfig.protocol); under   |
    |                       |              | "lift" physical: a missed IK tolerance alone does not fail |
    | reach_success         | (B, F) bool  | fingertip within reach_threshold (0.1 m) of its target    |
    | ik_converged          | (B,) bool    | pre-grasp and contact-target IK met ik_tolerance          |
    | ik_residual           | (B,) float   | largest fingertip IK error of those solves, m             |
    | plan_usable           | (B,) bool    | every contact target within its pad radius (scene.        |
    |                       |              | pad_radius) of the IK's tip; False fails the grasp as "ik" |
    | contact_count         | (B,) int32   | hand-object contact points when the grasp is judged        |
    | contact_spread        | (B,) float   | max distance of a contact from their centroid, m           |
    | normal_sum_norm       | (B,) float   | norm of the sum of unit contact normals                    |
    | normal_sum_norm_force | (B,) float   | same, normals weighted by normal force / total force       |
    | grasp_valid           | (B,) bool    | Algorithm 1 (normal_weighting chooses unit or force)       |
    | perturbation_passed   | (B,) bool    | Algorithm 2: displacement <= max_displacement throughout   |
    | max_displacement      | (B,) float   | largest object displacement in the perturbation, m         |
    |                       |              | (relative to the hand under "lift", to the start on table) |
    | lift_passed           | (B,) bool    | object rose >= lift_height - max_lift_slip ("lift" only)   |
    | object_rise           | (B,) float   | object height gain from the judged grasp to perturbation, m |
    | diverged              | (B,) bool    | non-finite or runaway state; the rollout is a failure      |
    | first_valid_step      | (B,) int32   | first step with a valid Algorithm 1 grasp, -1 if none      |
    | q1                    | (B,) float   | Ferrari-Canny epsilon of the judged contacts (8-edge cones, |
    |                       |              | torque / (half box diagonal)), 0 without force closure     |
    | fingertip_error       | (B, F) float | judged fingertip site to its planned contact target, m     |
    | fingertip_error_xyz   | (B, F, 3)    | signed p_final - p_target, m                               |
    | total_movement        | (B, F) float | fingertip path length over close + settle, m               |
    | movement_efficiency   | (B, F) float | straight-line displacement / (path length + 1e-6)          |
    | failure               | (B,) int32   | first failed check, a code of mjxgrasp.FAILURE_CAUSES; 0 = |
    |                       |              | success                                                    |
    | hold_contacts         | (B,) int32   | fewest hand-object contacts in a step after the judged     |
    |                       |              | grasp (lift, hold, perturbation); 0: let go, caught again  |
    | contact_lost_steps    | (B,) int32   | longest run of consecutive steps after the judged grasp    |
    |                       |              | with no hand-object contact (0: never let go)              |
    | verdict_margin        | (B,) float   | smallest normalised distance of a verdict quantity from    |
    |                       |              | its threshold, >= 0 for a success (mjxgrasp.metrics.margin)        |
    | fragile               | (B,) bool    | the verdict may flip in another engine or precision:       |
    |                       |              | |verdict_margin| < 0.1, or held after losing its grip      |
    | force_margin          | (B, 6) float | force held along +x -x +y -y +z -z (wrench.FORCE_DIRECTIONS) |
    |                       |              | before the object slipped, N (None without force_test;    |
    |                       |              | 0 under "lift" when the lift failed)                       |
    | wrench_test_passed    | (B,) bool    | every direction held force_required x m g (or None)        |
    | trajectory            | (B, T, 5, 3) | fingertip positions over close + settle, m (or None)       |
    | overflow              | (B,) bool    | impl="warp" only (None under "jax"): MJX-Warp's contact or |
    |                       |              | constraint buffers overflowed in this world (contacts were |
    |                       |              | dropped); it is also `diverged`. See GraspConfig.warp_*    |
    | peak_contacts         | (B,) int32   | impl="warp" only: most active contacts (every pair, table  |
    |                       |              | included) this world had in one step of the protocol       |
    | peak_rows             | (B,) int32   | impl="warp" only: most constraint rows in one step; with   |
    |                       |              | peak_contacts, what warp_contacts / warp_njmax must hold   |
    """

    success: jax.Array
    reach_success: jax.Array
    ik_converged: jax.Array
    ik_residual: jax.Array
    plan_usable: jax.Array
    contact_count: jax.Array
    contact_spread: jax.Array
    normal_sum_norm: jax.Array
    normal_sum_norm_force: jax.Array
    grasp_valid: jax.Array
    perturbation_passed: jax.Array
    max_displacement: jax.Array
    lift_passed: jax.Array
    object_rise: jax.Array
    diverged: jax.Array
    first_valid_step: jax.Array
    q1: jax.Array
    fingertip_error: jax.Array
    fingertip_error_xyz: jax.Array
    total_movement: jax.Array
    movement_efficiency: jax.Array
    failure: jax.Array
    hold_contacts: jax.Array
    contact_lost_steps: jax.Array
    verdict_margin: Optional[jax.Array] = None  # set by with_margins (outside the compiled rollout)
    fragile: Optional[jax.Array] = None
    force_margin: Optional[jax.Array] = None
    wrench_test_passed: Optional[jax.Array] = None
    trajectory: Optional[jax.Array] = None
    overflow: Optional[jax.Array] = None
    peak_contacts: Optional[jax.Array] = None
    peak_rows: Optional[jax.Array] = None

    def to_numpy(self) -> dict:
        """The fields as a dict of numpy arrays (trajectory omitted when not recorded)."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if v is not None:
                out[f.name] = np.asarray(v)
        return out


FLOAT_FIELDS = ("ik_residual", "contact_spread", "normal_sum_norm", "normal_sum_norm_force",
                 "max_displacement", "object_rise", "q1", "fingertip_error", "fingertip_error_xyz",
                 "total_movement", "movement_efficiency", "force_margin")
