"""The options of every command line, each defined once: one function per group adds the
group to an argparse parser (add_scene_options, add_physics_options, add_engine_options,
add_output_options, add_export_option; the evaluate command's add_grasp_file_options and
add_floating_physics_options), and config_from_args builds the GraspConfig of parsed
options under the same judging rules for every command (the hand's strategy, judged_config).
An option means the same in every command, in the same words (PROTOCOL_ABOUT, IMPL_ABOUT,
HAND_ABOUT).

Used by the sweep (mjxgrasp.study.cli), the search (mjxgrasp.search), evaluate
(mjxgrasp.study.poses_cli), the hand table (mjxgrasp.hand), the pictures (mjxgrasp.viz.render)
and the MuJoCo C cross-check (mjxgrasp.replay.crosscheck); it sits in model/, the lowest level
that knows the hands and the objects, so that all of them may import it.
Option values are checked as they are parsed: a bad one is an argparse error naming the option
(exit status 2)."""

from __future__ import annotations

import argparse
from pathlib import Path

from mjxgrasp.config import (
    GRASP_STRATEGIES,
    PHYSICS,
    PROTOCOL_ABOUT,
    PROTOCOLS,
    GraspConfig,
)
from mjxgrasp.engine_names import IMPLS
from mjxgrasp.hands.resolve import HANDS, POSE_HANDS, resolve_hand
from mjxgrasp.constants import SIZE_MAX, SIZE_MIN
from mjxgrasp.model.objects import MESHES, SHAPES
from mjxgrasp.model.option_values import (  # noqa: F401 (the value checks' home)
    arg,
    int_at_least,
    seed_start,
    nonneg_float,
    positive_float,
    object_mass,
    object_arg,
    hand_arg,
    size_arg,
    positive_int,
    nonneg_int,
    sizes_of,
)
from mjxgrasp.pose_config import POSE_PROTOCOLS, PoseConfig


# ----------------------------------------------------------------------------- option groups
# the words every command's --help uses for a hand, an engine
HAND_ABOUT = {"dexhand": "the paper's five-finger DexHand v2 layout",
              "fourfinger": "a thumb and three fingers in the Allegro / LEAP layout, opposition "
                            "grasp only",
              "shadow": "MuJoCo Menagerie's Shadow Hand as the mujoco-mjx wheel ships it"}
IMPL_ABOUT = {"auto": "warp on a GPU where warp-lang is installed, else jax",
              "jax": "MJX-JAX, CPU or GPU",
              "warp": "MuJoCo Warp: NVIDIA GPU, or small CPU batches; needs warp-lang",
              "c": "MuJoCo C on the CPU's threads (--c-threads): the fast choice without a GPU"}


def _default(value) -> str:
    return f"(default {value})"


def add_hand_arguments(parser, *, floating: bool = False) -> None:
    """--hand (every command's one definition) and, unless floating, --strategy; then
    config_from_args(args, ...) gives the config to run. floating (python -m mjxgrasp.evaluate):
    --hand is required and names a floating hand (hands.resolve.POSE_HANDS, or an MJCF; checked
    by the command, study/poses_cli.check_paths)."""
    names = POSE_HANDS if floating else HANDS
    about = "; ".join(f"{k}, {HAND_ABOUT[k]}" for k in names)
    own = ("your own hand's MJCF (no root joint; position actuators). A shipped hand floats as "
           "its MJCF in models/ without the wrist slides (the --drop-joints default), the hand "
           "of --export-grasps files" if floating else
           "your own hand's MJCF or table JSON, from python -m mjxgrasp.hand table: "
           "docs/hands.md) (default dexhand")
    parser.add_argument("--hand", required=floating, default=None if floating else "dexhand",
                        type=str if floating else arg(hand_arg, "hand"),
                        metavar="{" + ",".join(names) + ",PATH}",
                        help=f"the hand (mjxgrasp.hands: {about}; or {own})")
    if floating:
        return
    parser.add_argument("--strategy", choices=GRASP_STRATEGIES, default=None,
                        help="grasp strategy (GraspConfig.grasp_strategy): thumb_over (the thumb "
                             "over the top) or opposition (the hand tilted over the box, thumb "
                             "against the fingers at one height: force closure). Default: "
                             "thumb_over (the sweep: its preset's, opposition for --preset "
                             "shapes) where the hand has it, else the hand's only one")


def add_scene_options(p, *, objects: bool = True) -> None:
    """--hand and --strategy (add_hand_arguments); objects: also --object and --scale."""
    add_hand_arguments(p)
    if not objects:
        return
    p.add_argument("--object", type=arg(object_arg, "object"), default="box",
                   metavar="{" + ",".join((*SHAPES, *MESHES)) + ",FILE}",
                   help="the object (mjxgrasp.model.objects; default box): for a cylinder or capsule "
                        "give --sizes r=RADIUS,h=HEIGHT, for a sphere r=RADIUS (values as in "
                        "grid specs: V, V1/V2, START:STOP:N; default: its shipped size); a "
                        "shipped convex mesh or a .obj/.stl/.msh file has one size, set by "
                        "--scale")
    p.add_argument("--scale", type=arg(positive_float, "scale"), default=1.0, metavar="S",
                   help="uniform scale of a mesh --object (default 1)")


def add_grasp_file_options(p, *, formats: tuple[str, ...]) -> None:
    """GRASPS, --object-root, --format (one of formats: grasp.files.FORMATS), --root-offset
    and --drop-joints: grasps a generator made (python -m mjxgrasp.evaluate)."""
    p.add_argument("grasps", metavar="GRASPS", type=Path,
                   help="a grasp file or a folder of them (searched recursively for *.npy, *.npz)")
    p.add_argument("--object-root", type=Path, metavar="DIR",
                   help="folder relative obj_path values are resolved against (default: the "
                        "current directory)")
    p.add_argument("--format", choices=formats, default=None,
                   help="the files' layout (default: detected per file)")
    p.add_argument("--root-offset", type=float, nargs=7, metavar=("X", "Y", "Z", "QW", "QX",
                                                                    "QY", "QZ"),
                   default=PoseConfig.root_offset,
                   help="pose of the hand MJCF's root in the grasp files' root frame (m, "
                        "scalar-first quaternion; default 0 0 0 1 0 0 0)")
    p.add_argument("--drop-joints", nargs="+", default=(), metavar="J",
                   help="hand joints to remove (e.g. the shipped hands' wrist slides)")


HELP_SIZES = """\
object sizes, full box extents in metres: x is the
grasp axis (thumb to fingers), y the width, z the
height. One or more tokens, each one of:
  X,Y,Z     one size, e.g. 0.06,0.158,0.21
  cracker   the YCB cracker box (0.060,0.158,0.210)
  grid:AXIS=VALUES[,AXIS=VALUES...]
            a grid: AXIS is x, y or z; VALUES is
            START:STOP:N (N evenly spaced values, ends
            included), one value V, or a list V1/V2/...;
            axes not named keep the cracker box's extent.
            e.g. grid:x=0.04:0.10:4,y=0.158,z=0.21
                 grid:x=0.03:0.12:10,y=0.098:0.218:5
Tokens are combined and duplicates dropped; every
extent must lie in [%g, %g] m.""" % (SIZE_MIN, SIZE_MAX)


def add_sizes_option(p, *, default_note: str) -> None:
    """--sizes: object sizes, each token parsed as it is read (size_arg; a box-only command
    reads them with sizes_of)."""
    p.add_argument("--sizes", nargs="+", metavar="SIZE", type=arg(size_arg, "size spec"),
                   help=f"{HELP_SIZES} Default: {default_note}.")


def add_seeds_option(p, *, per: str, note: str, default: int | None = None) -> None:
    """--seeds N: rollouts (worlds) per `per`, one per seed; note: which seeds, the default."""
    p.add_argument("--seeds", type=arg(positive_int, "count"), default=default, metavar="N",
                   help=f"rollouts per {per}, one per seed ({note})")


def add_protocol_option(p, *, choices: tuple[str, ...] = PROTOCOLS, default=None) -> None:
    """--protocol (default None: the caller's, e.g. the preset's); its help says each name's
    meaning (config.PROTOCOL_ABOUT)."""
    about = "; ".join(f"'{k}': {PROTOCOL_ABOUT[k]}" for k in choices)
    p.add_argument("--protocol", choices=choices, default=default,
                   help=f"success verdict: {about} "
                        + ("(default: the preset's)" if default is None else _default(default)))


def add_friction_options(p, *, floating: bool = False) -> None:
    """--friction and --torsional-friction (GraspConfig's / PoseConfig's fields of those names);
    unless floating, also --rolling-friction and --mujoco-friction."""
    fr = arg(nonneg_float, "friction")
    p.add_argument("--friction", type=fr, metavar="MU",
                   default=PoseConfig.friction if floating else None,
                   help="sliding friction of hand and object geoms "
                        + _default(PoseConfig.friction if floating else "1.0, the paper's"))
    p.add_argument("--torsional-friction", type=fr, metavar="M",
                   default=PoseConfig.torsional_friction if floating else None,
                   help="torsional (spinning) friction of hand and object, m "
                        + _default(PoseConfig.torsional_friction if floating else
                                   "the paper's 0.1 scaled with --friction"))
    if floating:
        return
    p.add_argument("--rolling-friction", type=fr, metavar="M",
                   help="rolling friction of hand and object, m (default: the paper's 0.1 "
                        "scaled with --friction)")
    p.add_argument("--mujoco-friction", action="store_true",
                   help="MuJoCo's default friction instead of the paper's: sliding 1.0, "
                        "torsional 0.005, rolling 0.0001 (other friction flags override)")


def add_mass_option(p, *, floating: bool = False) -> None:
    """--mass KG; floating: its default PoseConfig's, and --density."""
    p.add_argument("--mass", type=arg(object_mass, "mass"), metavar="KG",
                   default=PoseConfig.object_mass if floating else None,
                   help="object mass in kg, the same for every object and size " + _default(
                       PoseConfig.object_mass if floating else "0.411, the cracker box"))
    if floating:
        p.add_argument("--density", type=arg(positive_float, "density"), metavar="KG_M3",
                       help="object density, kg/m^3, instead of a fixed --mass (the mass follows "
                            "the object's volume and scale)")


def add_physics_options(p, *, protocol_default: str | None = None) -> None:
    """--protocol (default protocol_default; None: the caller's, e.g. the preset's), --physics,
    the friction options, --mass and --force-test."""
    add_protocol_option(p, default=protocol_default)
    p.add_argument("--physics", choices=PHYSICS, default="paper",
                   help="solver profile (mjxgrasp.model.physics): 'paper' (the scene's settings), "
                        "'fast' (looser solver tolerance, same contact model), 'cold' (the "
                        "solver's warm start off) or 'point' (point contacts, pyramidal cones, "
                        "no palm collisions; the opposition grasp only) (default paper)")
    add_friction_options(p)
    add_mass_option(p)
    p.add_argument("--force-test", action=argparse.BooleanOptionalAction, default=True,
                   help="after the protocol, ramp a force along +-x, +-y, +-z until the object "
                        "slips (force_margin_* columns, wrench_test_passed); --no-force-test "
                        "skips it (about half the simulation time)")


MULTICCD = {"on": True, "off": False}  # --multiccd's values


def add_floating_physics_options(p) -> None:
    """python -m mjxgrasp.evaluate's PoseConfig settings: --protocol fc|lift, the friction,
    --mass / --density, --noslip-iterations, --multiccd and --first-failure."""
    add_protocol_option(p, choices=POSE_PROTOCOLS, default=PoseConfig.protocol)
    add_friction_options(p, floating=True)
    add_mass_option(p, floating=True)
    p.add_argument("--noslip-iterations", type=arg(nonneg_int, "count"), metavar="N",
                   default=PoseConfig.noslip_iterations,
                   help="MuJoCo C's noslip iterations (default 2, the field's; 0 halves impl "
                        "c's time: docs/poses.md says what it changes)")
    p.add_argument("--multiccd", choices=tuple(MULTICCD), default=None,
                   help="multi-contact convex collision (default: off for --protocol fc, as "
                        "MuJoCo 3.3 that the field ran; on for lift, MuJoCo 4's default); "
                        "impl c and warp read it, jax ignores it")
    p.add_argument("--first-failure", action="store_true",
                   help="--impl c: stop a grasp at its first failed direction, as the field's "
                        "evaluator does (same verdicts, faster on failing grasps; the other "
                        "directions' columns empty)")


def add_engine_options(p, *, impls: tuple[str, ...] = IMPLS, impl_default: str = "auto",
                       impl_note: str = "", batch_size: str | None = None,
                       batch_default: int | None = None, x64: bool = False) -> None:
    """--impl (one of impls, its help ending in impl_note), --c-threads, --c-processes; where
    batch_size (the help's note on batches: the default, what else a batch is) also
    --batch-size; x64: also --x64."""
    about = ", ".join(f"'{k}' ({IMPL_ABOUT[k]})" for k in impls)
    p.add_argument("--impl", choices=impls, default=impl_default,
                   help=f"physics engine: {about} (default {impl_default}"
                        + (f"; {impl_note})" if impl_note else ")"))
    p.add_argument("--c-threads", type=arg(nonneg_int, "count"), default=0, metavar="N",
                   help="--impl c: workers stepping worlds in MuJoCo C (default 0: every CPU); "
                        "results do not depend on it")
    p.add_argument("--c-processes", action="store_true",
                   help="--impl c: the workers are processes instead of threads (each its own "
                        "GIL: faster on many cores; a few seconds to start them, once); results "
                        "do not depend on it")
    if batch_size is not None:
        p.add_argument("--batch-size", type=arg(positive_int, "count"), metavar="B",
                       default=batch_default,
                       help="most worlds simulated per engine call; bigger is faster on a GPU, "
                            f"memory grows with B ({batch_size})")
    if x64:
        p.add_argument("--x64", action="store_true",
                       help="MJX in float64 (jax_enable_x64, process-wide): the precision in "
                            "which MJX and MuJoCo C give the same verdicts on marginal grips "
                            "(docs/engine_agreement.md); a CPU reference, slower, and its own "
                            "compile")


def add_output_options(p, *, out_help: str, out_type=Path, out_default=None,
                       out_metavar: str = "DIR", resume_help: str | None = None,
                       render: str | None = None, chunk_default: int | None = None,
                       progress: bool = True) -> None:
    """--out DIR (out_help, out_type, out_default, out_metavar: what it names differs by
    command); --resume where resume_help, --no-render where render (what the phase pictures
    show), --chunk-size where chunk_default is given, and --no-progress unless
    progress=False."""
    p.add_argument("--out", type=out_type, default=out_default, metavar=out_metavar,
                   help=out_help)
    if resume_help is not None:
        p.add_argument("--resume", action="store_true", help=resume_help)
    if chunk_default is not None:
        p.add_argument("--chunk-size", type=arg(positive_int, "count"), default=chunk_default,
                       metavar="N", help="grasps per saved chunk, one object and scale each "
                                         f"(default {chunk_default})")
    if render is not None:
        p.add_argument("--no-render", action="store_true",
                       help=f"no phase pictures ({render}, replayed in MuJoCo C and rendered "
                            "headless); the other figures are drawn")
    if progress:
        p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def add_export_option(p, *, what: str) -> None:
    """--export-grasps DIR: `what` (the grasps a command judged) written as DexGraspBench grasp
    files of the hand as a floating hand, with the objects (mjxgrasp.study.export)."""
    p.add_argument("--export-grasps", type=Path, metavar="DIR",
                   help=f"also write {what} as DexGraspBench .npy grasp files of the hand as a "
                        "floating hand (DIR/<object>/<scale>/<k>.npy, the objects in "
                        "DIR/objects/), for python -m mjxgrasp.evaluate DIR --hand HAND "
                        "(docs/poses.md)")


# ----------------------------------------------------------------------------- the config
def judged_config(cfg: GraspConfig, hand) -> GraspConfig:
    """cfg for a hand (hands.table.HandTable) of fewer fingers than cfg.min_contacts:
    min_contacts its finger count and force-weighted normals (a two-against-one grasp's three
    unit normals sum to one, so the paper's four-contact, unit-normal check could never pass
    it); else cfg as it is."""
    if hand.n_fingers >= cfg.min_contacts:
        return cfg
    return cfg.replace(min_contacts=hand.n_fingers, normal_weighting="force")


def hand_strategy(args) -> str:
    """The strategy of parsed --hand / --strategy: the one asked for, else the hand's default."""
    return args.strategy or resolve_hand(args.hand)[0].default_strategy


_FROM_ARGS = ("protocol", "impl", "physics", "c_threads", "c_processes", "force_test")


def config_from_args(args: argparse.Namespace, *, strategy: str | None = None,
                     **fields) -> GraspConfig:
    """The GraspConfig of parsed options (the groups above; options a parser lacks keep
    GraspConfig's defaults) and `fields` (which win over the options), judged as every command
    judges a hand: --strategy if given, else `strategy` (the caller's default, e.g. a preset's)
    where the hand has it, else the hand's own; then judged_config (a hand of fewer
    fingers than the contact check asks for). ConfigError (a ValueError) names a field out of
    its range."""
    hand, _ = resolve_hand(getattr(args, "hand", "dexhand"))
    asked = getattr(args, "strategy", None)
    chosen = asked or strategy or hand.default_strategy
    if asked is None and chosen not in hand.strategies:
        chosen = hand.default_strategy  # the hand's own grasp (fourfinger: opposition)
    kw = {f: getattr(args, f) for f in _FROM_ARGS if getattr(args, f, None) is not None}
    kw.update(fields)
    # one construction: a physics profile may hold only with some strategies (point)
    cfg = GraspConfig(grasp_strategy=chosen, **kw)
    if getattr(args, "mujoco_friction", False):
        cfg = cfg.replace(friction=1.0, torsional_friction=0.005, rolling_friction=0.0001)
    for f in ("friction", "torsional_friction", "rolling_friction"):
        if getattr(args, f, None) is not None:
            cfg = cfg.replace(**{f: getattr(args, f)})
    if getattr(args, "mass", None) is not None:
        cfg = cfg.replace(object_mass=args.mass)
    return judged_config(cfg, hand)
