"""GraspConfig: every static setting of a grasp evaluation, in one frozen dataclass.

It is hashable, so it is passed to jit as a static argument; changing a field recompiles.
Defaults follow the seed paper (Contact-based Grasp Control and Inverse Kinematics for a
Five-fingered Robotic Hand: its thresholds and protocol) except where a field says otherwise.
"""

from __future__ import annotations

import dataclasses
import math
import numbers

from mjxgrasp.engine_names import IMPLS, check_force_layout, check_impl  # noqa: F401 (IMPLS: re-exported)
from mjxgrasp.errors import ConfigError

PROTOCOLS = ("lift", "paper")
FORCE_LAYOUTS = ("auto", "sequential", "parallel")
PHYSICS = ("paper", "fast", "cold", "point")  # their settings: mjxgrasp.model.physics.PROFILES
# physics profiles that cannot hold a strategy's grasp (physics.REFUSED_STRATEGIES)
PHYSICS_STRATEGY_REFUSED = {("point", "thumb_over")}
NORMAL_WEIGHTINGS = ("unit", "force")
MASS_POLICIES = ("fixed", "density")
GRASP_STRATEGIES = ("thumb_over", "opposition")  # how each places the hand: grasp.planner
# Fields that enter the compiled functions as traced values (or not at all: c_threads,
# c_processes), not as part of their static key, so that studies over friction and mass reuse
# one compilation.
DYNAMIC_FIELDS = ("friction", "torsional_friction", "rolling_friction", "object_mass",
                  "record_trajectory", "c_threads", "c_processes")


# what each protocol name means: GraspConfig's and PoseConfig's docstrings, both command lines'
# --protocol help
PROTOCOL_ABOUT = {
    "lift": "gravity on, the object on a support (the table; a floor under a floating hand): "
            "the hand lifts it 0.1 m and must hold it there",
    "paper": "the paper's Algorithms 1 and 2 with the object on the table",
    "fc": "gravity off, a force of 10 x the object's mass N (about its weight) along each of "
          "+-x, +-y, +-z (DexGraspBench's force closure); the object must stay within 5 cm and "
          "15 degrees"}


@dataclasses.dataclass(frozen=True)
class Checks:
    """The range checks of one config class (owner: its name). Each raises ConfigError naming
    "<owner>.<field>", the accepted range and the value."""

    owner: str

    def number(self, name: str, value, lo: float = 0.0, hi: float = math.inf, *,
               open_lo: bool = False) -> None:
        """A finite real number in [lo, hi] ((lo, hi] where open_lo)."""
        ok = isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(
            value) and (value > lo if open_lo else value >= lo) and value <= hi
        if not ok:
            raise ConfigError(f"{self.owner}.{name} must be a finite number in "
                              f"{'(' if open_lo else '['}{lo:g}, {hi:g}], got {value!r}")

    def integer(self, name: str, value, lo: int, hi: int) -> None:
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            raise ConfigError(f"{self.owner}.{name} must be an integer in [{lo}, {hi}], "
                              f"got {value!r}")

    def choice(self, name: str, value, choices: tuple) -> None:
        if value not in choices:
            raise ConfigError(f"{self.owner}.{name} must be one of {choices}, got {value!r}")

    def flag(self, name: str, value) -> None:
        if not isinstance(value, bool):
            raise ConfigError(f"{self.owner}.{name} must be True or False, got {value!r}")

    def engine(self, cfg) -> None:
        """The engine part GraspConfig and PoseConfig share (the same names, the same meanings;
        GraspConfig's comments say them): c_threads, c_processes, warp_contacts, warp_njmax."""
        self.integer("c_threads", cfg.c_threads, 0, 4096)
        self.flag("c_processes", cfg.c_processes)
        self.integer("warp_contacts", cfg.warp_contacts, 0, 100_000)
        self.integer("warp_njmax", cfg.warp_njmax, 0, 1_000_000)


_check = Checks("GraspConfig")
_choice = _check.choice


@dataclasses.dataclass(frozen=True)
class GraspConfig:
    """Settings of one grasp evaluation. Lengths in m, forces in N, masses in kg, times in steps
    of the model's timestep (1/240 s). protocol (PROTOCOL_ABOUT): "lift" (the default, the
    physical verdict): gravity on, the object on the table; the hand lifts it 0.1 m and must
    hold it there, through the perturbation (PoseConfig's "lift" is the same on a floor);
    "paper": the paper's Algorithms 1 and 2 with the object on the table. The engine fields
    (impl, warp_contacts, warp_njmax, c_threads, c_processes) are PoseConfig's too, with the
    meanings below (Checks.engine)."""

    # --- protocol and backend
    protocol: str = "lift"
    impl: str = "auto"  # MJX backend: "jax" (CPU/GPU, differentiable), "warp" (MuJoCo Warp:
    # NVIDIA GPU or CPU; needs warp-lang, the `warp` extra) or "auto": warp where JAX's default
    # backend is a GPU and warp-lang is installed, else jax (batch.engines.resolve_impl; the
    # results say which ran: summary.json's config, GraspResult.overflow is None under jax).
    # "c": MuJoCo C (float64) on a thread pool, the closed-loop rollout with the JAX plan
    # (sim/c_rollout.py): the fast choice on a machine without a GPU; asked for explicitly
    physics: str = "paper"  # solver profile (mjxgrasp.model.physics): "paper" (the scene's settings),
    # "fast" (looser stopping tolerance; same contact model; passed the verdict gate), "cold"
    # (the paper's with the solver's warm start off: float32 MJX closer to MuJoCo C) or "point"
    # (point contacts with sliding friction only, pyramidal cones, no palm collisions; for
    # grasp_strategy="opposition" only, refused with "thumb_over")
    # impl="warp" only: MJX-Warp keeps the contacts of all worlds in one buffer and the
    # constraint rows in a fixed number per world. A world whose contacts or rows did not fit
    # is reported in GraspResult.overflow (and as diverged); raise these then.
    # The defaults hold the peak use of a mixed batch of boxes, frictions and masses with room to
    # spare (docs/performance.md); GraspResult.peak_contacts / peak_rows report it per rollout.
    # 0: sized by the engine: here the model's full capacity, as impl="jax" allocates (38
    # contacts and 252 rows for the default scene); PoseConfig's Warp engine sizes them from the
    # work (sim/engines/warp.py: a start size, regrown where a chunk overflows)
    warp_contacts: int = 16  # contact slots per world (the buffer: warp_contacts x B)
    warp_njmax: int = 112  # constraint rows per world (6 per condim-6 contact, joint limits)
    # impl="c" only: workers (threads, or processes under c_processes) stepping worlds in
    # MuJoCo C; 0: every CPU of the process. Results do not depend on it
    c_threads: int = 0
    # impl="c" only: the workers are processes (spawned once, kept for later calls; each has its
    # own GIL: faster with many cores) instead of threads. Results do not depend on it; a script
    # using it keeps its work under `if __name__ == "__main__":` (sim/c_pool.py)
    c_processes: bool = False

    # --- physics of the hand-object contact
    friction: float = 1.0  # sliding friction of hand and object (paper: lateral 1.0)
    # m, torsional (spinning) and rolling friction of hand and object; None: the MJCF's (0.1 m,
    # the paper's) scaled with `friction` (so 0.1 at friction 1, 0 at friction 0). Traced like
    # friction: no recompile. MuJoCo's own defaults are 0.005 and 0.0001 (sweep --mujoco-friction)
    torsional_friction: float | None = None
    rolling_friction: float | None = None
    object_mass: float = 0.411  # kg (YCB cracker box); used when mass_policy == "fixed"
    mass_policy: str = "fixed"  # "fixed": object_mass for every size; "density": scale with volume

    # --- Algorithm 1 (validate grasp)
    min_contacts: int = 4
    max_spread: float = 0.1  # m, max distance of a contact from the contacts' centroid
    max_normal_sum: float = 0.5  # norm of the summed (unit or force-weighted) contact normals
    normal_weighting: str = "unit"  # "unit": the paper's; "force": normals weighted by normal force

    # --- Algorithm 2 (perturbation)
    perturb_steps: int = 100
    perturb_force: float = 1.0  # N, per-axis bound of the uniform force draw
    max_displacement: float = 0.02  # m

    # --- inverse kinematics
    ik_iterations: int = 100
    ik_tolerance: float = 1e-5  # m
    reach_threshold: float = 0.1  # m, the paper's Table I "success" radius

    # --- grasp plan
    # "thumb_over": the inverted hand beside the box, the thumb reaching over the top to the far
    # face (holds by torsional / rolling friction, Q1 = 0); "opposition": the hand tilted over
    # the box, the thumb against the fingers at their centroid's height (force closure with
    # Coulomb friction alone). Static: part of the compile key (planner.py)
    grasp_strategy: str = "thumb_over"
    squeeze: float = 0.008  # m, how far the fingertip targets sit inside the surface
    pregrasp_clearance: float = 0.015  # m, fingertip offset outward from the contact target
    max_overshoot: float = 0.02  # m, how far a finger without contact keeps going inward

    # --- phases (steps at 240 Hz)
    approach_steps: int = 100  # fingers to the pre-grasp pose, then wrist to the pre-grasp pose
    close_steps: int = 200  # fingertips along straight lines to their targets
    settle_steps: int = 40  # squeeze held before the grasp is judged
    lift_steps: int = 144  # wrist raised by lift_height
    hold_steps: int = 48  # held in the air before the perturbation
    lift_height: float = 0.10  # m
    max_lift_slip: float = 0.02  # m, allowed sag of the object relative to the hand during the lift

    # --- six-axis force test after the protocol (wrench.py): force_margin, wrench_test_passed
    force_test: bool = True  # run it (six directions of force_steps steps each)
    # how the six directions run: "sequential", one after another as steps of the rollout's own
    # loop (one compiled copy of the physics; a direction ends when the object slips;
    # impl="jax" only), or "parallel", six copies of each world in a stage compiled apart
    # (more parallel worlds on a GPU). "auto": sequential where JAX's default backend is the
    # CPU and impl is jax, else parallel (each engine's resolve: batch/engines). Same verdicts.
    force_layout: str = "auto"
    force_steps: int = 120  # per direction: a rise, a hold at the required force, a ramp
    # to the cap (wrench.phase_steps: a tenth, three tenths and the rest)
    force_required: float = 1.0  # x object weight (m g): the force every direction must hold
    force_cap: float = 10.0  # x object weight: the ramp's end; a direction never slipping gets it
    force_slip: float = 0.01  # m, object displacement (relative to the hand under "lift") = slip

    # --- verdict: the ordered checks (names of mjxgrasp.metrics.failures' registry) whose first failure
    # is a rollout's `failure` cause; None: failures.DEFAULT_CHECKS. "diverged" must come first.
    # Static: part of the compile key
    checks: tuple[str, ...] | None = None
    # the optional let_go check: this many consecutive steps after the judgement with no
    # hand-object contact fail a held grasp (GraspResult.contact_lost_steps). 1: any let-go,
    # which also fails a grip both engines hold through a single contact-free step; its
    # agreement between the engines is in docs/engine_agreement.md
    let_go_steps: int = 1

    # --- output
    record_trajectory: bool = False  # fingertip positions over the closing phase

    def __post_init__(self) -> None:
        self._check_choices()
        self._check_numbers()
        self._check_checks()
        _check.flag("record_trajectory", self.record_trajectory)

    def _check_choices(self) -> None:
        """The named options and the combinations that cannot run."""
        _choice("protocol", self.protocol, PROTOCOLS)
        check_impl("GraspConfig.impl", self.impl)
        _choice("force_layout", self.force_layout, FORCE_LAYOUTS)
        check_force_layout(self.impl, self.force_layout)
        _choice("physics", self.physics, PHYSICS)
        _choice("normal_weighting", self.normal_weighting, NORMAL_WEIGHTINGS)
        _choice("mass_policy", self.mass_policy, MASS_POLICIES)
        _choice("grasp_strategy", self.grasp_strategy, GRASP_STRATEGIES)
        if (self.physics, self.grasp_strategy) in PHYSICS_STRATEGY_REFUSED:
            raise ConfigError(
                f"GraspConfig.physics={self.physics!r} does not hold "
                f"grasp_strategy={self.grasp_strategy!r}: its point contacts lack the torsional "
                "and rolling friction that grasp holds by (mjxgrasp.model.physics); use "
                "grasp_strategy='opposition' or another physics")
        _check.flag("force_test", self.force_test)

    def _check_numbers(self) -> None:
        """Every number within its range."""
        _check.engine(self)
        _check.integer("let_go_steps", self.let_go_steps, 1, 100_000)
        for name in ("friction", "perturb_force", "squeeze", "pregrasp_clearance",
                     "max_overshoot", "force_required", "torsional_friction", "rolling_friction"):
            if getattr(self, name) is not None:  # the last two: None is the MJCF's
                _check.number(name, getattr(self, name))
        for name in ("object_mass", "max_spread", "max_normal_sum", "max_displacement",
                     "ik_tolerance", "reach_threshold", "lift_height", "max_lift_slip",
                     "force_slip", "force_cap"):
            _check.number(name, getattr(self, name), open_lo=True)
        _check.integer("min_contacts", self.min_contacts, 1, 64)
        _check.integer("perturb_steps", self.perturb_steps, 1, 100_000)
        _check.integer("ik_iterations", self.ik_iterations, 1, 10_000)
        for name in ("approach_steps", "close_steps", "settle_steps", "lift_steps", "hold_steps"):
            _check.integer(name, getattr(self, name), 1, 100_000)
        _check.integer("force_steps", self.force_steps, 10, 100_000)
        if self.force_cap < self.force_required:
            raise ConfigError(f"GraspConfig.force_cap must be >= force_required "
                             f"({self.force_required}), got {self.force_cap!r}")

    def _check_checks(self) -> None:
        """checks: None or unique names starting with "diverged" (stored as a tuple)."""
        if self.checks is None:
            return
        if not isinstance(self.checks, (tuple, list)) or not all(
                isinstance(c, str) for c in self.checks):
            raise ConfigError(f"GraspConfig.checks must be a sequence of check names, got "
                              f"{self.checks!r}")
        object.__setattr__(self, "checks", tuple(self.checks))
        if not self.checks or self.checks[0] != "diverged" or len(set(self.checks)) < len(
                self.checks):
            raise ConfigError("GraspConfig.checks must be unique names starting with "
                              f"'diverged', got {self.checks!r}")

    def replace(self, **changes) -> "GraspConfig":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def static(self) -> "GraspConfig":
        """This config with DYNAMIC_FIELDS at their defaults: the compiled stages' key (the
        dynamic fields are traced inputs or host-side settings, so they share a compile)."""
        return self.replace(**{f: getattr(GraspConfig, f) for f in DYNAMIC_FIELDS})
