"""Where a hand's parts are in a compiled scene (MuJoCo C, names of its HandTable): the ids of
its joints and sites, the finger each geom belongs to and the fingertip pads' radii. Read the
same way by load_scene (model/scene.py) and the opposition search (hands/opposition.py)."""

from __future__ import annotations

import mujoco
import numpy as np

from mjxgrasp.errors import SceneError
from mjxgrasp.hands.table import HandTable


def name_id(m: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    """The id of the `kind` element named `name`; SceneError if the scene has none."""
    i = mujoco.mj_name2id(m, kind, name)
    if i < 0:
        raise SceneError(f"scene has no {kind.name[6:].lower()} named {name!r}")
    return i


def joint_ids(m: mujoco.MjModel, names) -> np.ndarray:
    """(len(names),) joint ids."""
    return np.array([name_id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names])


def site_ids(m: mujoco.MjModel, names) -> np.ndarray:
    """(len(names),) site ids."""
    return np.array([name_id(m, mujoco.mjtObj.mjOBJ_SITE, n) for n in names])


def finger_geoms(m: mujoco.MjModel, hand: HandTable) -> np.ndarray:
    """(ngeom,) int32: the finger index 0..F-1 of each geom on a finger's chain (below its root
    body), F (hand.palm_index) for the palm body's own geoms, else -1."""
    palm_body = name_id(m, mujoco.mjtObj.mjOBJ_BODY, hand.palm)
    geom_finger = np.full(m.ngeom, -1, dtype=np.int32)
    finger_root = [name_id(m, mujoco.mjtObj.mjOBJ_BODY, r) for r in hand.roots]
    for g in range(m.ngeom):
        b = int(m.geom_bodyid[g])
        chain = []
        while b > 0:
            chain.append(b)
            b = int(m.body_parentid[b])
        for k, root in enumerate(finger_root):
            if root in chain:
                geom_finger[g] = k
        if geom_finger[g] < 0 and int(m.geom_bodyid[g]) == palm_body:
            geom_finger[g] = hand.palm_index
    return geom_finger


def pad_radii(m: mujoco.MjModel, tip: np.ndarray, geom_finger: np.ndarray) -> np.ndarray:
    """(F,) m: the radius of each tip site's pad, the first finger geom on the site's body (the
    distal phalanx capsule)."""
    return np.array([m.geom_size[np.flatnonzero((m.geom_bodyid == m.site_bodyid[s])
                                                & (geom_finger >= 0))[0], 0] for s in tip])
