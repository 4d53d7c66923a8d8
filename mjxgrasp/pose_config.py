"""PoseConfig: the settings of evaluating grasps that a generator made (mjxgrasp.evaluate_poses,
python -m mjxgrasp.evaluate), in one frozen dataclass. Defaults are the field's test
(DexGraspBench's fc protocol: 0.1 kg object, friction 0.6 / 0.02, 5 cm and 15 degrees).
Lengths in m, angles in degrees, masses in kg."""

from __future__ import annotations

import dataclasses
import math

from mjxgrasp.engine_names import check_impl
from mjxgrasp.errors import ConfigError

POSE_PROTOCOLS = ("fc", "lift")


def _finite(name, value, lo=None, hi=None, *, open_lo=False):
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    ok = ok and (lo is None or (value > lo if open_lo else value >= lo)) and (
        hi is None or value <= hi)
    if not ok:
        rng = f"{'(' if open_lo else '['}{lo}, {hi if hi is not None else 'inf'}]"
        raise ConfigError(f"PoseConfig.{name} must be a finite number in {rng}, got {value!r}")


@dataclasses.dataclass(frozen=True)
class PoseConfig:
    """protocol: "fc" (gravity off, a force of 10 x mass N along +-x, +-y, +-z) or "lift"
    (gravity on, a floor; the hand lifts the object 0.1 m). impl: "c" (MuJoCo C on threads),
    "jax" (MJX), "warp" (MJX-Warp). seeds: worlds per grasp: seed 0 is the file's grasp, seeds
    1 .. seeds-1 move it by up to noise_pos m and noise_deg degrees and turn the force
    directions (robustness rate). object_mass kg (the field's fixed 0.1), or object_density
    kg/m^3 (then the mass follows the object's volume and scale). friction: (sliding,
    torsional) on every geom. max_penetration m: a start deeper fails unsimulated.
    max_translation m, max_rotation degrees: the hold's limits. root_offset (7,): the pose of
    the hand MJCF's root in the grasp files' root frame [x y z qw qx qy qz] (a URDF's root
    may differ). drop_joints: hand joints removed (e.g. the shipped hands' wrist slides).
    noslip_iterations: MuJoCo C's noslip (MJX-JAX has none). threads: MuJoCo C threads
    (None: every CPU), or worker processes under processes=True (each its own GIL; they import
    MuJoCo and numpy, not JAX; the same results). all_directions: False lets MuJoCo C stop a
    grasp at its first failed direction as the field's evaluator does (same verdict; the rest
    of its directions not run, their results NaN / False). batch_size: worlds per MJX call.
    multiccd: multi-contact convex collision; None (default): the protocol's, off for "fc"
    (mjDSBL_MULTICCD, MuJoCo 3.3's contact model that the field ran; MuJoCo 4 turned it on)
    and on for "lift" (MuJoCo's own default); True / False force it (MuJoCo C and MJX-Warp
    read the bit, MJX-JAX ignores it: model/floating.py)."""

    protocol: str = "fc"
    impl: str = "c"
    seeds: int = 1
    noise_pos: float = 0.005
    noise_deg: float = 5.0
    object_mass: float = 0.1
    object_density: float | None = None
    friction: tuple[float, float] = (0.6, 0.02)
    max_penetration: float = 0.01
    max_translation: float = 0.05
    max_rotation: float = 15.0
    root_offset: tuple[float, ...] = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
    drop_joints: tuple[str, ...] = ()
    noslip_iterations: int = 2
    threads: int | None = None
    all_directions: bool = True
    batch_size: int = 256
    multiccd: bool | None = None
    processes: bool = False

    @property
    def multiccd_on(self) -> bool:
        """Whether the scene runs multi-contact convex collision (multiccd resolved: None is
        False under "fc", True under "lift")."""
        return self.protocol == "lift" if self.multiccd is None else self.multiccd

    def __post_init__(self):
        if self.protocol not in POSE_PROTOCOLS:
            raise ConfigError(f"PoseConfig.protocol must be one of {POSE_PROTOCOLS}, "
                              f"got {self.protocol!r}")
        check_impl("PoseConfig.impl", self.impl, auto=False)
        for name, lo, hi in (("seeds", 1, 100000), ("noslip_iterations", 0, 100),
                             ("batch_size", 1, 1 << 20)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                raise ConfigError(f"PoseConfig.{name} must be an integer in [{lo}, {hi}], "
                                  f"got {v!r}")
        if self.threads is not None and (not isinstance(self.threads, int) or self.threads < 1):
            raise ConfigError(f"PoseConfig.threads must be None or an integer >= 1, "
                              f"got {self.threads!r}")
        if not isinstance(self.processes, bool):
            raise ConfigError(f"PoseConfig.processes must be True or False, "
                              f"got {self.processes!r}")
        if self.multiccd is not None and not isinstance(self.multiccd, bool):
            raise ConfigError(f"PoseConfig.multiccd must be None (the protocol's default), True "
                              f"or False, got {self.multiccd!r}")
        _finite("noise_pos", self.noise_pos, 0, 0.1)
        _finite("noise_deg", self.noise_deg, 0, 90)
        _finite("object_mass", self.object_mass, 0, 100, open_lo=True)
        if self.object_density is not None:
            _finite("object_density", self.object_density, 0, 1e5, open_lo=True)
        _finite("max_penetration", self.max_penetration, 0, 1)
        _finite("max_translation", self.max_translation, 0, 10, open_lo=True)
        _finite("max_rotation", self.max_rotation, 0, 360, open_lo=True)
        if len(self.friction) != 2:
            raise ConfigError(f"PoseConfig.friction must be (sliding, torsional), "
                              f"got {self.friction!r}")
        for k, f in zip(("sliding", "torsional"), self.friction):
            _finite(f"friction ({k})", f, 0, 10)
        if len(self.root_offset) != 7 or not all(math.isfinite(x) for x in self.root_offset) \
                or math.hypot(*self.root_offset[3:]) < 1e-9:
            raise ConfigError("PoseConfig.root_offset must be 7 finite numbers [x y z qw qx qy "
                              f"qz] with a non-zero quaternion, got {self.root_offset!r}")
