"""A hand as a value: its fingers, joints, sites and bodies by name, and the numbers the planner
needs that its MJCF cannot say (open poses, thumb depths, the opposition table).

Every module reads the hand from `scene.hand` (load_scene(hand=...)); none knows how many
fingers or joints a hand has. A finger's joints are a chain, listed root first; the joint
vector q (J,) is the fingers' joints concatenated in finger order, so finger k's joints are
q[hand.slices[k]]. The default hand is the DexHand v2 layout of models/ (hands/dexhand.py).
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

from mjxgrasp.errors import SceneError


@dataclasses.dataclass(frozen=True)
class OppositionTable:
    """The opposition grasp's wrist and IK start per object thickness w, from an offline MuJoCo
    C kinematics search (hands/opposition.py): W rows, w increasing."""

    w: tuple[float, ...]  # (W,) object thickness along the grasp axis, m
    x: tuple[float, ...]  # (W,) the object centre's x relative to the wrist, m
    z: tuple[float, ...]  # (W,) the contacts' z relative to the wrist, m
    pose: tuple[tuple[tuple[float, ...], ...], ...]  # per finger (W, its joints) IK start, rad


@dataclasses.dataclass(frozen=True)
class HandTable:
    """The per-hand table (names as in the MJCF; angles rad, lengths m).

    fingers: their order in every per-finger array and column. joints: each finger's joints,
    root first. tips: each finger's fingertip site (its pad's centre of curvature). roots: the
    body at the base of each finger's chain. palm: the palm body (contacts on it count as the
    palm's). wrist: the x, y, z slide joints that carry the hand. opposing: the finger alone on
    the object's +x face (the thumb); the others press on the -x face. pivots: each finger's
    joint whose arc its "thumb_over" targets follow (its pitch joint). open_pose: each finger's
    pre-grasp pose of "thumb_over". thumb_depths: depths of the opposing finger's target below
    the object's top that "thumb_over" tries, in order (open_pose None: the hand has no
    "thumb_over" grasp). opposition: the "opposition" grasp's table (None: no such grasp).
    mjcf: the hand's own MJCF where the table was read from one (hands/mjcf.py; None: a
    shipped hand, whose scene file holds it). source: the table file (JSON) it was loaded from,
    what a study records to load it again (None: a shipped hand, known by its name)."""

    name: str
    fingers: tuple[str, ...]
    joints: tuple[tuple[str, ...], ...]
    tips: tuple[str, ...]
    roots: tuple[str, ...]
    palm: str
    wrist: tuple[str, str, str]
    opposing: str
    pivots: tuple[str, ...]
    open_pose: tuple[tuple[float, ...], ...] | None
    thumb_depths: tuple[float, ...]
    opposition: OppositionTable | None = None
    mjcf: str | None = None
    source: str | None = None

    def __post_init__(self):
        n = len(self.fingers)
        for field in ("joints", "tips", "roots", "pivots", "open_pose"):
            if getattr(self, field) is not None and len(getattr(self, field)) != n:
                raise SceneError(f"hand {self.name!r}: {field} must give one entry per finger "
                                 f"({n}: {self.fingers}), got {len(getattr(self, field))}")
        if len(set(self.joint_names)) != len(self.joint_names):
            raise SceneError(f"hand {self.name!r}: a joint is listed twice")
        poses = self.open_pose or (None,) * n
        for f, js, pose, pivot in zip(self.fingers, self.joints, poses, self.pivots):
            if pivot not in js:
                raise SceneError(f"hand {self.name!r}: the pivot of {f} must be one of its "
                                 f"joints {js}, got {pivot!r}")
            if pose is not None and len(pose) != len(js):
                raise SceneError(f"hand {self.name!r}: open_pose of {f} must give one angle per "
                                 f"joint ({len(js)}), got {len(pose)}")
        if self.opposing not in self.fingers:
            raise SceneError(f"hand {self.name!r}: opposing must be one of {self.fingers}, got "
                             f"{self.opposing!r}")
        t = self.opposition
        if t is not None and (len(t.pose) != n or any(
                len(rows) != len(t.w) or any(len(r) != len(js) for r in rows)
                for rows, js in zip(t.pose, self.joints))):
            raise SceneError(f"hand {self.name!r}: the opposition table needs, per finger, one "
                             "start pose of its joints per thickness")

    @property
    def strategies(self) -> tuple[str, ...]:
        """The grasp strategies (GraspConfig.grasp_strategy) this hand's table supports."""
        return (("thumb_over",) if self.open_pose is not None else ()) + (
            ("opposition",) if self.opposition is not None else ())

    @property
    def default_strategy(self) -> str:
        """The strategy a call that names none gets: "thumb_over" (GraspConfig's default) where
        the hand has it, else its first."""
        if not self.strategies:
            raise SceneError(f"hand {self.name!r} has no grasp table yet (no open_pose, no "
                             "opposition table): build its opposition table with `python -m "
                             "mjxgrasp.hand table MJCF ...` (docs/hands.md)")
        return "thumb_over" if "thumb_over" in self.strategies else self.strategies[0]

    @property
    def key(self) -> str:
        """What load_scene(hand=...) loads this hand from again: its table file, else the
        shipped hand's name."""
        return self.source or self.name

    @property
    def n_fingers(self) -> int:
        return len(self.fingers)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """(J,) every finger joint, finger by finger: the order of q."""
        return tuple(j for js in self.joints for j in js)

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def slices(self) -> tuple[slice, ...]:
        """Finger k's joints in q: q[slices[k]]."""
        ends = np.cumsum([0, *(len(js) for js in self.joints)])
        return tuple(slice(int(a), int(b)) for a, b in zip(ends[:-1], ends[1:]))

    @property
    def opposing_index(self) -> int:
        return self.fingers.index(self.opposing)

    @property
    def others(self) -> np.ndarray:
        """Indices of the fingers on the -x face (every finger but the opposing one)."""
        return np.array([k for k in range(self.n_fingers) if k != self.opposing_index])

    @property
    def palm_index(self) -> int:
        """The finger index contacts on the palm get (scene.geom_finger): one past the last."""
        return self.n_fingers

    def per_joint(self, values):
        """(F,) one value per finger -> (J,) that value on each of the finger's joints."""
        return jnp.concatenate([jnp.broadcast_to(values[k], (s.stop - s.start,))
                                for k, s in enumerate(self.slices)])

    def q_open(self) -> np.ndarray:
        """(J,) the "thumb_over" pre-grasp pose, rad."""
        return np.concatenate([np.asarray(p, np.float64) for p in self.open_pose])

    def columns(self, field: str) -> list[str]:
        """results.csv's column names of a per-finger field: `<field>_<finger>`."""
        return [f"{field}_{f}" for f in self.fingers]
