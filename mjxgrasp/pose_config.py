"""PoseConfig: the settings of evaluating grasps that a generator made (mjxgrasp.evaluate_poses,
python -m mjxgrasp.evaluate), in one frozen dataclass. Defaults are the field's test
(DexGraspBench's fc protocol: 0.1 kg object, friction 0.6 / 0.02, 5 cm and 15 degrees).
Lengths in m, angles in degrees, masses in kg."""

from __future__ import annotations

import dataclasses
import math

from mjxgrasp.config import Checks
from mjxgrasp.engine_names import check_impl
from mjxgrasp.errors import ConfigError

POSE_PROTOCOLS = ("fc", "lift")

_check = Checks("PoseConfig")


@dataclasses.dataclass(frozen=True)
class PoseConfig:
    """protocol (config.PROTOCOL_ABOUT): "fc", gravity off, a force of 10 x the object's
    mass N (about its weight) along each of +-x, +-y, +-z; or "lift", GraspConfig's: gravity on, the object on a
    floor; the hand lifts it 0.1 m and must hold it there (one direction, no perturbation).
    impl: "c" (MuJoCo C), "jax" (MJX), "warp" (MuJoCo Warp). seeds: worlds per grasp: seed 0
    is the file's grasp, seeds 1 .. seeds-1 move it by up to noise_pos m and noise_deg degrees
    and turn the force directions (robustness rate). object_mass kg (the field's fixed 0.1),
    or object_density kg/m^3 (then the mass follows the object's volume and scale). friction,
    torsional_friction (m): sliding and torsional friction of every geom (GraspConfig's
    names). max_penetration m: a start deeper fails unsimulated. max_translation m,
    max_rotation degrees: the hold's limits. root_offset (7,): the pose of the hand MJCF's root
    in the grasp files' root frame [x y z qw qx qy qz] (a URDF's root may differ).
    drop_joints: hand joints removed (e.g. the shipped hands' wrist slides).
    noslip_iterations: MuJoCo C's noslip (MJX-JAX has none). all_directions: False lets
    MuJoCo C stop a grasp at its first failed direction as the field's evaluator does (same
    verdict; the rest of its directions not run, their results NaN / False). multiccd:
    multi-contact convex collision; None (default): the protocol's, off for "fc"
    (mjDSBL_MULTICCD, MuJoCo 3.3's contact model that the field ran; MuJoCo 4 turned it on)
    and on for "lift" (MuJoCo's own default); True / False force it (MuJoCo C and MJX-Warp
    read the bit, MJX-JAX ignores it: model/floating.py).

    The engine part, GraspConfig's names and meanings (config.Checks.engine): c_threads, the
    MuJoCo C workers (0: every CPU); c_processes, the workers are processes (each its own GIL;
    they import MuJoCo and numpy, not JAX); warp_contacts, warp_njmax: impl "warp"'s contact
    slots and constraint rows per world of the approach (0, the default: sized from the work:
    64 contacts and the rows they can need, the hold's from the approach's use, a chunk that
    overflows rerun with doubled buffers; sim/engines/warp.py). None of them changes a result
    but a Warp world that still overflows (diverged). batch_size: most worlds per MJX / Warp
    call (impl "c" steps every world of a call on one pool)."""

    protocol: str = "fc"
    impl: str = "c"
    seeds: int = 1
    noise_pos: float = 0.005
    noise_deg: float = 5.0
    object_mass: float = 0.1
    object_density: float | None = None
    friction: float = 0.6
    torsional_friction: float = 0.02
    max_penetration: float = 0.01
    max_translation: float = 0.05
    max_rotation: float = 15.0
    root_offset: tuple[float, ...] = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
    drop_joints: tuple[str, ...] = ()
    noslip_iterations: int = 2
    all_directions: bool = True
    multiccd: bool | None = None
    c_threads: int = 0
    c_processes: bool = False
    warp_contacts: int = 0
    warp_njmax: int = 0
    batch_size: int = 256

    @property
    def multiccd_on(self) -> bool:
        """Whether the scene runs multi-contact convex collision (multiccd resolved: None is
        False under "fc", True under "lift")."""
        return self.protocol == "lift" if self.multiccd is None else self.multiccd

    def __post_init__(self):
        _check.choice("protocol", self.protocol, POSE_PROTOCOLS)
        check_impl("PoseConfig.impl", self.impl, auto=False)
        _check.engine(self)
        for name, lo, hi in (("seeds", 1, 100000), ("noslip_iterations", 0, 100),
                             ("batch_size", 1, 1 << 20)):
            _check.integer(name, getattr(self, name), lo, hi)
        if self.multiccd is not None:
            _check.flag("multiccd", self.multiccd)
        for name, lo, hi, open_lo in (
                ("noise_pos", 0, 0.1, False), ("noise_deg", 0, 90, False),
                ("object_mass", 0, 100, True), ("object_density", 0, 1e5, True),
                ("max_penetration", 0, 1, False), ("max_translation", 0, 10, True),
                ("max_rotation", 0, 360, True), ("friction", 0, 10, False),
                ("torsional_friction", 0, 10, False)):
            if getattr(self, name) is not None:  # object_density: None is a fixed mass
                _check.number(name, getattr(self, name), lo, hi, open_lo=open_lo)
        if len(self.root_offset) != 7 or not all(math.isfinite(x) for x in self.root_offset) \
                or math.hypot(*self.root_offset[3:]) < 1e-9:
            raise ConfigError("PoseConfig.root_offset must be 7 finite numbers [x y z qw qx qy "
                              f"qz] with a non-zero quaternion, got {self.root_offset!r}")
