"""MuJoCo C's model of one world: the scene compiled with its object's size and mass, the
call's contact friction and the physics profile, as MJX's batched model has them."""

from __future__ import annotations

import mujoco
import numpy as np

from mjxgrasp.model.objects import compile_with_object
from mjxgrasp.model.physics import apply_physics, profile_geoms
from mjxgrasp.model.scene import Scene


def friction_geoms(scene: Scene) -> list[int]:
    """Geoms whose friction GraspConfig.friction sets: every hand geom and the object."""
    return profile_geoms(scene).hand_object


def c_model(scene: Scene, size, mass: float, friction: float, physics: str = "paper",
            torsional: float | None = None, rolling: float | None = None,
            edit=None) -> mujoco.MjModel:
    """The scene compiled by MuJoCo C with the object (its shape's) of full extents `size` (3,) m and
    mass `mass` kg, and sliding friction `friction` on every hand geom and the object, their
    torsional and rolling friction scaled with it (as evaluate_grasp sets them in MJX), under
    physics profile `physics` (mjxgrasp.model.physics, as MJX gets it); `torsional` / `rolling` (m)
    set those coefficients instead (GraspConfig.torsional_friction / rolling_friction). The
    palm is mounted as in scene.mj_model (planner.strategy_scene). edit: a function of the
    MjSpec applied before the compile (objects.compile_with_object), or None."""
    m = compile_with_object(scene.path, scene.object_shape, size, mass, scene.object_mesh, edit)
    palm = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, scene.hand.palm)
    m.body_quat[palm] = scene.mj_model.body_quat[palm]  # the strategy's mount (strategy_scene)
    hand = friction_geoms(scene)
    b0 = m.geom_friction[hand, :1]
    m.geom_friction[hand] *= friction / np.where(b0 > 0, b0, 1.0)
    m.geom_friction[hand, 0] = friction
    for k, v in ((1, torsional), (2, rolling)):
        if v is not None:
            m.geom_friction[hand, k] = v
    return apply_physics(m, physics, profile_geoms(scene))
