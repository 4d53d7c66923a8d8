"""How a rollout steps its world on each backend: the pieces of rollout.py that differ between
MJX-JAX (each world its own Data) and MJX-Warp (the worlds of one shared Warp call)."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
from mujoco import mjx

from mjxgrasp import mjx_compat
from mjxgrasp.model.scene import Scene
from mjxgrasp.sim.warp_backend import (
    WarpSim,
    buffer_overflow,
    empty_data,
    freeze_state,
    world_contacts_rows,
    world_usage,
)


class JaxStepper:
    """impl="jax": each world steps its own MJX Data (every contact slot of the model)."""

    def empty(self, scene: Scene, m: mjx.Model) -> mjx.Data:
        return mjx.make_data(m)

    def slots(self, d0: mjx.Data) -> int:
        return mjx_compat.jax_contact(d0).dist.shape[0]

    def start(self, m: mjx.Model, d0: mjx.Data) -> mjx.Data:
        # kinematics only: mjx.step recomputes everything else from the state, and a full
        # mjx.forward here was a second copy of the step's physics in the compiled stage
        # (half of its trace and a third of its compile on the CPU)
        return mjx.kinematics(m, d0)

    def initial(self) -> dict:
        return {}

    def after_step(self, scene: Scene, s, d_new: mjx.Data):
        """(state fields, whether the step is to be trusted (None: yes), contact slots)."""
        return {}, None, None

    def freeze(self, d_new: mjx.Data, d: mjx.Data, diverged: jax.Array) -> mjx.Data:
        return d_new.where(diverged, d)  # all of Data: nothing non-finite spreads


@dataclasses.dataclass(frozen=True)
class WarpStepper:
    """impl="warp": the world is one of the worlds of a shared MJX-Warp call (warp_backend)."""

    sim: WarpSim

    def empty(self, scene: Scene, m: mjx.Model) -> mjx.Data:
        return empty_data(scene, self.sim.cap.contact_slots, self.sim.cap.njmax)

    def slots(self, d0: mjx.Data) -> int:
        return self.sim.cap.hand_slots

    def start(self, m: mjx.Model, d0: mjx.Data) -> mjx.Data:
        return mjx.forward(m, d0)  # one kernel launch per stage of MJX-Warp's forward

    def initial(self) -> dict:
        return dict(overflow=jnp.array(False), peak_contacts=jnp.array(0, jnp.int32),
                    peak_rows=jnp.array(0, jnp.int32))

    def after_step(self, scene: Scene, s, d_new: mjx.Data):
        wc = world_contacts_rows(scene, d_new, self.sim.cap)
        overflow = s.overflow | buffer_overflow(d_new) | wc.truncated
        n_con, n_rows = world_usage(d_new, self.sim.cap)
        new = dict(overflow=overflow, peak_contacts=jnp.maximum(s.peak_contacts, n_con),
                   peak_rows=jnp.maximum(s.peak_rows, n_rows))
        return new, ~overflow, wc.slots  # dropped contacts: nothing after is trusted

    def freeze(self, d_new: mjx.Data, d: mjx.Data, diverged: jax.Array) -> mjx.Data:
        # the state fields only: the rest is recomputed from them at the next step, and the
        # shared contact buffer must keep no per-world dimension
        return freeze_state(d_new, d, diverged)
