"""The models the worlds of one call step: the scene's MJX-JAX or MJX-Warp model with each
world's object size and mass and the call's contact friction (traced, so no recompile)."""

from __future__ import annotations

import dataclasses
import functools
from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.config import GraspConfig
from mjxgrasp.model.c_model import friction_geoms
from mjxgrasp.model.physics import physics_mj_model
from mjxgrasp.model.scene import Scene, batch_models, mjx_model_of
from mjxgrasp.sim.warp_backend import WarpSim, capacity, warp_model

MJMINMU = 1e-5  # MuJoCo's smallest friction coefficient (mjMINMU in engine_core_constraint)


def contact_friction(cfg: GraspConfig) -> np.ndarray:
    """(3,) the traced friction input of the simulation stage: sliding, torsional, rolling;
    -1 for a coefficient that scales with the sliding one (cfg's None)."""
    t, r = cfg.torsional_friction, cfg.rolling_friction
    return np.array([cfg.friction, -1.0 if t is None else t, -1.0 if r is None else r])


def with_friction(scene: Scene, m, friction):
    """Friction of every hand geom and the object: `friction` is the sliding coefficient, or
    (3,) sliding, torsional (m), rolling (m) with -1 where a coefficient scales with the
    sliding one, keeping the MJCF's ratio (at friction 0 the contact is then frictionless: a
    cone with zero sliding but nonzero torsional friction is not a physical contact)."""
    c = jnp.reshape(jnp.asarray(friction), (-1,))
    slide = c[0]
    hand = np.array(friction_geoms(scene))
    base = m.geom_friction[hand]
    b0 = base[:, :1]
    scaled = base * (slide / jnp.where(b0 > 0, b0, 1.0))
    scaled = jnp.where(b0 > 0, scaled, base.at[:, 0].set(slide))
    for k in range(1, min(3, c.shape[0])):  # absolute torsional / rolling coefficients
        scaled = scaled.at[:, k].set(jnp.where(c[k] >= 0, c[k], scaled[:, k]))
    # MuJoCo C clamps contact friction to mjMINMU; MJX's elliptic cones divide by it (NaN at 0)
    scaled = jnp.maximum(scaled, MJMINMU)
    return m.replace(geom_friction=m.geom_friction.at[hand].set(scaled))


@functools.lru_cache(maxsize=8)
def jax_model(scene: Scene, physics: str = "paper"):
    """The scene's MJX-JAX model under physics profile `physics` (scene.mjx_model for "paper")."""
    if physics == "paper":
        return scene.mjx_model
    with jax.ensure_compile_time_eval():
        return mjx_model_of(physics_mj_model(scene, physics), scene.object_geom)[0]


@dataclasses.dataclass(frozen=True)
class JaxWorlds:
    """impl="jax": each world steps its own MJX-JAX model and Data."""

    name: ClassVar[str] = "jax"
    # a batch in which no world holds its object skips the force test's stepping (a cond: on
    # the CPU the test costs about twice the whole rollout)
    skips_idle_force_test: ClassVar[bool] = True

    def model(self, scene: Scene, physics: str):
        return jax_model(scene, physics)

    def sims(self, scene: Scene, cfg: GraspConfig, n: int):
        """A function of the world index: what rollout.rollout's `sim` is (None here)."""
        return lambda w: None


@dataclasses.dataclass(frozen=True)
class WarpWorlds:
    """impl="warp": the n worlds of a device step in one MJX-Warp call, their contacts in one
    buffer (sim/warp_backend.py)."""

    name: ClassVar[str] = "warp"
    skips_idle_force_test: ClassVar[bool] = False  # the worlds share one call: a cond saves nothing

    def model(self, scene: Scene, physics: str):
        return warp_model(scene, physics)

    def sims(self, scene: Scene, cfg: GraspConfig, n: int):
        """A function of the world index that gives that world's WarpSim."""
        cap = capacity(scene, n, cfg.warp_contacts, cfg.warp_njmax)
        return lambda w: WarpSim(w, cap)


def world_models(scene: Scene, worlds, cfg: GraspConfig, size, friction, mass):
    """Every world's model (worlds: JaxWorlds or WarpWorlds) with its object size, mass and the
    contact friction; returns (models, in_axes) as batch_models does."""
    return batch_models(scene, size, mass, cfg.mass_policy,
                        m=with_friction(scene, worlds.model(scene, cfg.physics), friction))
