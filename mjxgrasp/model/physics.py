"""Physics profiles: named solver settings applied to the scene's MjModel before either engine
sees it, so MJX (JAX or Warp) and the MuJoCo C replays integrate the same model.

  paper  the scene as written (condim 6 elliptic cones, Newton 30 iterations / 20 line-search,
         tolerance 1e-8): the seed paper's contact model, and the reference
  fast   the same contact model with the solver's stopping rule loosened (tolerance 1e-5,
         MuJoCo's own default; line-search tolerance 0.1): the solver may stop once every world
         has converged to that tolerance. It passed the verdict gate on the CPU (MuJoCo C replays
         of 48 mixed worlds: success agreement 100% with the paper profile, object paths within
         7.4 mm; benchmarks/physics_screen.py); its GPU speed is measured by
         benchmarks/warp_profile.py. On a marginal grip it can err toward holding: C at 1e-5
         holds the 0.065 x 0.17 x 0.20 m box (friction 0.8, 0.9 kg) that C converged to 1e-14
         and float64 MJX drop (experiments/engine_agreement.py), so "paper" is the default.
         Against MuJoCo C on 64 mixed worlds (docs/engine_agreement.md) "fast" agrees on
         96.9% of verdicts, "paper" on 98.4%.
         Cones, condim and iteration caps are not in it: each broke the gate (condim 4 dropped
         every held box, 10 iterations diverged).
  cold   the paper's model with the solver's warm start off: each step's solve starts from the
         unconstrained acceleration, not the last step's. MuJoCo C's verdicts do not depend on
         it (converged in float64: paths 0.01 mm apart); float32 MJX's do: replaying issue 16's
         recorded controls, warm-started float32 MJX holds the box (rise 85 mm) and cold-started
         drops it as C does (2.5 mm; experiments/engine_agreement.py --no-warmstart). In its own
         closed loop cold MJX still regrips that box after losing every contact (fragile);
         docs/engine_agreement.md has its agreement table. C's solver iterations: 2.85 -> 3.36
         a step on average.
  point  point contacts for force-closure grasps: condim 3 (sliding friction only, no
         torsional or rolling) on every hand geom and the object, pyramidal friction cones,
         and the palm colliding with nothing; Newton 30/20 and tolerance as "paper". For
         grasp_strategy="opposition", which holds by Coulomb friction alone (Q1 > 0);
         GraspConfig refuses it with "thumb_over", whose grasp needs the torsional and
         rolling friction. Screened in MuJoCo C (benchmarks/physics_screen.py --strategy
         opposition --torsional 0.005 --rolling 0.0001, 64 mixed worlds): verdicts as the
         paper model's C replay on 64/64, the fastest variant there at that agreement (condim
         4 and elliptic cones no faster; 5/5 iteration caps 64-73%, 10/10 with elliptic cones
         70-83%). Gated in MJX-JAX on the CPU (benchmarks/agreement.py, 64 mixed worlds,
         opposition with torsional 0.005 / rolling 0.0001, force test off, against "paper"):
         success agreement 98.4%, failure-cause agreement 98.4% (gate 98% / 95%).
         docs/performance.md has the table. The object-table contact keeps the table's
         condim 6 (pyramidal: 10 rows), so a box on the table has more rows, a grasped one
         fewer.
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
