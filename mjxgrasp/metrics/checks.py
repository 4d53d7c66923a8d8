"""Algorithm 1 of the seed paper (validate grasp) on padded contact arrays.

A grasp is valid when it has enough contacts, the contacts lie close together and their normals
roughly cancel (the hand squeezes from opposite sides). JAX (under jit and vmap) or, for numpy
inputs, numpy with the same operations; padding entries are ignored entirely, whatever they hold
(NaN included).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.config import GraspConfig
from mjxgrasp.errors import InputError


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class GraspValidity:
    """Result of `validate_grasp`; every field has the contact arrays' leading shape (...).

    valid: bool, Algorithm 1's verdict.
    count: int32, number of contacts (mask entries that are True).
    spread: float, m, largest distance of a contact from the contacts' centroid (0 without
        contacts).
    normal_sum_norm: float, dimensionless, norm of the summed unit normals (or of the
        force-weighted mean normal, see `validate_grasp`).
    """

    valid: jax.Array
    count: jax.Array
    spread: jax.Array
    normal_sum_norm: jax.Array


def _is_concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


def _check_shapes(contact_pos, contact_normal, contact_mask, weights) -> None:
    """ValueError naming the argument when concrete inputs have inconsistent shapes."""
    pos_shape, nrm_shape = np.shape(contact_pos), np.shape(contact_normal)
    mask_shape = np.shape(contact_mask)
    if len(pos_shape) < 2 or pos_shape[-1] != 3:
        raise InputError(f"contact_pos must have shape (..., N, 3), got {pos_shape}")
    if len(nrm_shape) < 2 or nrm_shape[-1] != 3:
        raise InputError(f"contact_normal must have shape (..., N, 3), got {nrm_shape}")
    if len(mask_shape) < 1:
        raise InputError(f"contact_mask must have shape (..., N), got {mask_shape}")
    if pos_shape[-2] != nrm_shape[-2] or mask_shape[-1] != pos_shape[-2]:
        raise InputError(
            f"contact_pos {pos_shape}, contact_normal {nrm_shape} and contact_mask {mask_shape} "
            "must have the same number of contacts N"
        )
    try:
        lead = np.broadcast_shapes(pos_shape[:-1], nrm_shape[:-1], mask_shape)
    except ValueError:
        raise InputError(
            f"contact_normal {nrm_shape} and contact_mask {mask_shape} must match contact_pos "
            f"{pos_shape} as (..., N, 3), (..., N, 3), (..., N) (broadcasting leading dims)"
        ) from None
    if weights is not None:
        w_shape = np.shape(weights)
        if len(w_shape) < 1 or w_shape[-1] != pos_shape[-2]:
            raise InputError(
                f"weights must have shape (..., N) with N = {pos_shape[-2]}, got {w_shape}")
        try:
            ok = np.broadcast_shapes(lead, w_shape) == lead
        except ValueError:
            ok = False
        if not ok:
            raise InputError(f"weights {w_shape} does not broadcast to the contact shape {lead}")


def validate_grasp(contact_pos, contact_normal, contact_mask, cfg: GraspConfig | None = None,
                   weights=None) -> GraspValidity:
    """Algorithm 1 (validate grasp) on padded contact sets; broadcasts over leading dims.

    Args:
      contact_pos: (..., N, 3) float, contact positions, m (any common frame).
      contact_normal: (..., N, 3) float, contact normals (any length; normalised here).
      contact_mask: (..., N) bool, True for real contacts; other entries are ignored entirely.
      cfg: GraspConfig; uses min_contacts, max_spread (m) and max_normal_sum. Default GraspConfig().
      weights: optional (..., N) float, non-negative per-contact weights (the "force" weighting,
        e.g. contact normal forces in N). Without it, normal_sum_norm = |sum_i n_i| over unit
        normals (the paper's). With it, normal_sum_norm = |sum_i w_i n_i / sum_i w_i|, a
        dimensionless number in [0, 1] (0 when the weights sum to 0). cfg.normal_weighting is
        not read here: pass weights for "force", omit them for "unit".

    Returns:
      GraspValidity with fields of shape (...): valid = count >= cfg.min_contacts and
      spread <= cfg.max_spread and normal_sum_norm <= cfg.max_normal_sum.

    Raises:
      ValueError naming the argument when concrete inputs have inconsistent shapes.
    """
    cfg = GraspConfig() if cfg is None else cfg
    if all(_is_concrete(x) for x in (contact_pos, contact_normal, contact_mask)) and (
        weights is None or _is_concrete(weights)
    ):
        _check_shapes(contact_pos, contact_normal, contact_mask, weights)

    # numpy inputs are judged in numpy (the MuJoCo C rollout, per step), anything else in jax
    args = (contact_pos, contact_normal, contact_mask, weights)
    xp = np if all(isinstance(a, (np.ndarray, np.generic)) or a is None for a in args) \
        else jnp
    pos, nrm, mask, lead = _padded(xp, contact_pos, contact_normal, contact_mask)
    m3 = mask[..., None]
    count = xp.sum(mask, axis=-1, dtype=xp.int32)
    denom = xp.maximum(count, 1).astype(pos.dtype)[..., None]
    centroid = xp.sum(pos, axis=-2) / denom
    dist = xp.linalg.norm(xp.where(m3, pos - centroid[..., None, :], 0.0), axis=-1)
    spread = xp.max(xp.where(mask, dist, 0.0), axis=-1)
    normal_sum_norm = xp.linalg.norm(_normal_sum(xp, nrm, mask, lead, weights), axis=-1)
    valid = (count >= cfg.min_contacts) & (spread <= cfg.max_spread) & (
        normal_sum_norm <= cfg.max_normal_sum
    )
    return GraspValidity(valid=valid, count=count, spread=spread, normal_sum_norm=normal_sum_norm)


def _padded(xp, contact_pos, contact_normal, contact_mask) -> tuple:
    """(pos (..., N, 3), normals (..., N, 3), mask (..., N), the leading shape + (N,)): the
    inputs broadcast together, padding entries replaced by 0 before any arithmetic touches
    them (they may be NaN)."""
    pos = xp.asarray(contact_pos)
    pos = pos.astype(xp.result_type(pos.dtype, xp.float32))
    nrm = xp.asarray(contact_normal).astype(pos.dtype)
    mask = xp.asarray(contact_mask).astype(bool)
    lead = xp.broadcast_shapes(pos.shape[:-1], nrm.shape[:-1], mask.shape)
    pos = xp.broadcast_to(pos, lead + (3,))
    nrm = xp.broadcast_to(nrm, lead + (3,))
    mask = xp.broadcast_to(mask, lead)
    m3 = mask[..., None]
    return xp.where(m3, pos, 0.0), xp.where(m3, nrm, 0.0), mask, lead


def _normal_sum(xp, nrm, mask, lead, weights):
    """(..., 3): the sum of the unit normals, or (weights) their weighted mean."""
    m3 = mask[..., None]
    length = xp.linalg.norm(nrm, axis=-1, keepdims=True)
    unit = xp.where(m3 & (length > 0), nrm / xp.where(length > 0, length, 1.0), 0.0)
    if weights is None:
        normal_sum = xp.sum(unit, axis=-2)
    else:
        w = xp.broadcast_to(xp.asarray(weights).astype(nrm.dtype), lead)
        w = xp.where(mask, w, 0.0)
        w_total = xp.sum(w, axis=-1, keepdims=True)
        safe_total = xp.where(w_total > 0, w_total, 1.0)
        normal_sum = xp.where(w_total > 0, xp.sum(w[..., None] * unit, axis=-2) / safe_total, 0.0)
    return normal_sum
