"""Physics profiles: named solver settings applied to the scene's MjModel before either engine
sees it, so MJX (JAX or Warp) and the MuJoCo C replays integrate the same model.

  paper  the scene as written (condim 6 elliptic cones, Newton 30 iterations / 20 line-search,
         tolerance 1e-8): the seed paper's contact model, and the reference
  fast   the same contact model with the solver's stopping rule loosened (tolerance 1e-5,
         MuJoCo's own default; line-search tolerance 0.1): the solver may stop once every world
         has converged to that tolerance. It passed the verdict gate against "paper" in MuJoCo
         C replays (benchmarks/physics_screen.py). On a marginal grip it can err toward
         holding, so "paper" is the default. Cones, condim and iteration caps are not in it:
         each broke the gate.
  cold   the paper's model with the solver's warm start off: each step's solve starts from the
         unconstrained acceleration, not the last step's. MuJoCo C's verdicts do not depend on
         it (converged in float64); float32 MJX's can: a warm-started float32 solve can hold a
         marginal box that MuJoCo C and the cold-started solve drop
         (experiments/engine_agreement.py --no-warmstart).
  point  point contacts for force-closure grasps: condim 3 (sliding friction only, no
         torsional or rolling) on every hand geom and the object, pyramidal friction cones,
         and the palm colliding with nothing; Newton 30/20 and tolerance as "paper". For
         grasp_strategy="opposition", which holds by Coulomb friction alone (Q1 > 0);
         GraspConfig refuses it with "thumb_over", whose grasp needs the torsional and
         rolling friction. Screened in MuJoCo C (benchmarks/physics_screen.py --strategy
         opposition) and gated in MJX-JAX against "paper" (benchmarks/agreement.py). The
         object-table contact keeps the table's condim 6 (pyramidal: 10 rows), so a box on the
         table has more rows, a grasped one fewer.

Measured agreement and speed of each profile: docs/engine_agreement.md, docs/performance.md.
"""

from __future__ import annotations

import copy
import functools
from typing import NamedTuple

import mujoco
import numpy as np

from mjxgrasp.config import PHYSICS
from mjxgrasp.errors import ConfigError

# MjOption fields each profile sets (the scene's own values for "paper"); disableflags are
# added to the scene's
PROFILES: dict[str, dict[str, float]] = {
    "paper": {},
    "fast": {"tolerance": 1e-5, "ls_tolerance": 0.1},
    "cold": {"disableflags": int(mujoco.mjtDisableBit.mjDSBL_WARMSTART)},
    "point": {"cone": int(mujoco.mjtCone.mjCONE_PYRAMIDAL)},
}

# geom edits beyond MjOption (ProfileGeoms says which geoms): "condim", the contact dimension of
# every hand geom and the object (a hand-object contact takes it; the object-table contact
# keeps the table's 6, MuJoCo taking the larger of a pair's); "palm_collides": False clears the
# palm's contype / conaffinity, so it collides with nothing
GEOM_EDITS: dict[str, dict[str, int | bool]] = {
    "point": {"condim": 3, "palm_collides": False},
}


class ProfileGeoms(NamedTuple):
    """The geoms a profile's GEOM_EDITS apply to, by index in the scene's models."""

    hand_object: list[int]  # every hand geom and the object (GraspConfig.friction's geoms too)
    palm: list[int]  # the palm's geoms


def profile_geoms(scene) -> ProfileGeoms:
    """ProfileGeoms of `scene` (its geom_finger: finger index, hand.palm_index the palm, -1
    neither); the same indices in every model compiled from the scene's file."""
    gf = np.asarray(scene.geom_finger)
    return ProfileGeoms(
        hand_object=[int(g) for g in np.flatnonzero(gf >= 0)] + [int(scene.object_geom)],
        palm=[int(g) for g in np.flatnonzero(gf == scene.hand.palm_index)])


def apply_physics(m: mujoco.MjModel, physics: str, geoms: ProfileGeoms | None = None
                  ) -> mujoco.MjModel:
    """Set profile `physics` on `m` in place: its MjOption fields (PROFILES) and its geom edits
    (GEOM_EDITS) on `geoms` (profile_geoms of m's scene; required by a profile with geom
    edits). Returns m."""
    if physics not in PROFILES:
        raise ConfigError(f"physics must be one of {PHYSICS}, got {physics!r}")
    edits = GEOM_EDITS.get(physics, {})
    if edits and geoms is None:
        raise ValueError(f"apply_physics: profile {physics!r} edits the hand's and object's "
                         "geoms; pass geoms (profile_geoms(scene))")
    for k, v in PROFILES[physics].items():
        setattr(m.opt, k, m.opt.disableflags | v if k == "disableflags" else v)
    if "condim" in edits:
        m.geom_condim[geoms.hand_object] = edits["condim"]
    if edits.get("palm_collides") is False:
        m.geom_contype[geoms.palm] = 0
        m.geom_conaffinity[geoms.palm] = 0
    return m


@functools.lru_cache(maxsize=16)
def physics_mj_model(scene, physics: str) -> mujoco.MjModel:
    """scene.mj_model itself for "paper", else a copy with the profile applied (cached)."""
    if physics == "paper":
        return scene.mj_model
    return apply_physics(copy.copy(scene.mj_model), physics, profile_geoms(scene))
