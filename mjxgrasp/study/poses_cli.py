"""The command line of `python -m mjxgrasp.evaluate`: its options (build_parser), the PoseConfig
a parsed command asks for (pose_config; a ConfigError becomes an argparse error naming the
option) and the command that resumes an interrupted run (resume_command)."""

from __future__ import annotations

import argparse
import os
import re
import shlex
import textwrap
from collections.abc import Sequence
from pathlib import Path

from mjxgrasp.engine_names import ENGINES
from mjxgrasp.errors import ConfigError, MjxgraspError
from mjxgrasp.grasp.files import FORMATS
from mjxgrasp.hands.resolve import HAND_FILES, POSE_HANDS, hand_mjcf, pose_hand_mjcf, resolve_hand
from mjxgrasp.model.options import add_output_options
from mjxgrasp.pose_config import POSE_PROTOCOLS, PoseConfig

PROG = "python -m mjxgrasp.evaluate"
CHUNK = 256  # grasps per saved chunk (one evaluate_poses call) by default
# PoseConfig field -> the option that sets it (error messages)
OPTIONS = {"protocol": "--protocol", "impl": "--impl", "seeds": "--seeds",
           "object_mass": "--mass", "friction": "--friction", "root_offset": "--root-offset",
           "drop_joints": "--drop-joints", "threads": "--threads", "batch_size": "--batch-size",
           "object_density": "--density", "noslip_iterations": "--noslip-iterations",
           "multiccd": "--multiccd"}
MULTICCD = {"on": True, "off": False}  # --multiccd's values


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"an integer expected, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {v}")
    return v


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of python -m mjxgrasp.evaluate."""
    p = argparse.ArgumentParser(
        prog=PROG, formatter_class=argparse.RawDescriptionHelpFormatter,
        description=textwrap.fill(
            "Evaluate grasps that another generator made (DexGraspBench .npy dicts, batched "
            ".npz, DexGraspNet lists) on a floating hand with the field's test (DexGraspBench's "
            "force closure: a force of 10 x the object's mass N along +-x, +-y, +-z; the object "
            "must stay within 5 cm and 15 degrees) and write a results folder: results.csv (one "
            "row per grasp), summary.json (config, versions, device, timing, success per object "
            "and scale with 95% Wilson intervals, failure causes, pose check) and figures/.",
            78),
        epilog=textwrap.fill(
            "Grasps are evaluated in chunks of one object and scale, each appended to "
            "results.csv when done; an interrupted run (Ctrl-C, kill) keeps every finished "
            "chunk: run the same command again with --out DIR --resume to evaluate only the "
            "grasps missing from it.", 78))
    p.add_argument("grasps", metavar="GRASPS", type=Path,
                   help="a grasp file or a folder of them (searched recursively for *.npy, *.npz)")
    p.add_argument("--hand", required=True, metavar="{" + ",".join(POSE_HANDS) + ",HAND.xml}",
                   help="the hand's MJCF (no root joint; position actuators), or a hand by "
                        "name: shadow (MuJoCo Menagerie's Shadow Hand as the mujoco-mjx wheel "
                        "ships it), " + ", ".join(HAND_FILES) + " (the shipped hands: their "
                        "MJCF in models/ without the wrist slides, --drop-joints default; the "
                        "hand of --export-grasps files)")
    p.add_argument("--protocol", choices=POSE_PROTOCOLS, default="fc",
                   help="fc: gravity off, a force along each of +-x, +-y, +-z; lift: gravity "
                        "on, a floor, the hand lifts the object 0.1 m (default fc)")
    p.add_argument("--impl", choices=ENGINES, default="c",
                   help="c: MuJoCo C on CPU threads (the default); jax: MJX; warp: MJX-Warp "
                        "(warp-lang)")
    p.add_argument("--seeds", type=int, default=1, metavar="N",
                   help="worlds per grasp: seed 0 is the file's grasp, seeds 1..N-1 perturb it "
                        "(robust_rate; default 1)")
    p.add_argument("--object-root", type=Path, metavar="DIR",
                   help="folder relative obj_path values are resolved against (default: the "
                        "current directory)")
    p.add_argument("--format", choices=FORMATS, default=None,
                   help="the files' layout (default: detected per file)")
    p.add_argument("--root-offset", type=float, nargs=7, metavar=("X", "Y", "Z", "QW", "QX",
                                                                    "QY", "QZ"),
                   default=PoseConfig.root_offset,
                   help="pose of the hand MJCF's root in the grasp files' root frame (m, "
                        "scalar-first quaternion; default 0 0 0 1 0 0 0)")
    p.add_argument("--drop-joints", nargs="+", default=(), metavar="J",
                   help="hand joints to remove (e.g. the shipped hands' wrist slides)")
    p.add_argument("--mass", type=float, default=PoseConfig.object_mass, metavar="KG",
                   help="object mass, kg (default 0.1)")
    p.add_argument("--density", type=float, default=None, metavar="KG_M3",
                   help="object density, kg/m^3, instead of a fixed --mass")
    p.add_argument("--friction", type=float, nargs=2, default=PoseConfig.friction,
                   metavar=("MU", "TORSIONAL"),
                   help="sliding and torsional friction (default 0.6 0.02)")
    p.add_argument("--threads", type=int, default=None, metavar="N",
                   help="--impl c: MuJoCo C threads (default: every CPU); results do not "
                        "depend on it")
    p.add_argument("--processes", action="store_true",
                   help="--impl c: step the worlds in --threads worker processes (MuJoCo and "
                        "numpy, no JAX; each its own GIL: for many cores) instead of threads; "
                        "results do not depend on it")
    p.add_argument("--noslip-iterations", type=int, default=PoseConfig.noslip_iterations,
                   metavar="N", help="MuJoCo C's noslip iterations (default 2, the field's; 0 "
                   "halves impl c's time: docs/poses.md says what it changes)")
    p.add_argument("--multiccd", choices=tuple(MULTICCD), default=None,
                   help="multi-contact convex collision (default: off for --protocol fc, as "
                        "MuJoCo 3.3 that the field ran; on for lift, MuJoCo 4's default); "
                        "impl c and warp read it, jax ignores it")
    p.add_argument("--first-failure", action="store_true",
                   help="--impl c: stop a grasp at its first failed direction, as the field's "
                        "evaluator does (same verdicts, faster on failing grasps; the other "
                        "directions' columns empty)")
    p.add_argument("--batch-size", type=int, default=PoseConfig.batch_size, metavar="N",
                   help="--impl jax/warp: worlds per MJX call (default 256)")
    p.add_argument("--chunk-size", type=_positive_int, default=CHUNK, metavar="N",
                   help="grasps per saved chunk, one object and scale each (default 256)")
    add_output_options(
        p, out_help="results folder (default: results/evaluate-<timestamp>); it must not "
                    "hold results already unless --resume",
        resume_help="continue the run in --out DIR: evaluate only the grasps (by source "
                    "file and index) missing from its results.csv; the settings must match")
    p.add_argument("--no-figures", action="store_true",
                   help="no figures/ (plots and the phase strips, which replay two grasps in "
                        "MuJoCo C and render them headless)")
    return p


def pose_config(parser: argparse.ArgumentParser, args: argparse.Namespace) -> PoseConfig:
    """The PoseConfig of parsed arguments; parser.error (exit status 2) naming the option for
    a value PoseConfig refuses."""
    try:
        return PoseConfig(protocol=args.protocol, impl=args.impl, seeds=args.seeds,
                          object_mass=args.mass, object_density=args.density,
                          friction=tuple(args.friction),
                          root_offset=tuple(args.root_offset),
                          drop_joints=tuple(args.drop_joints), threads=args.threads,
                          all_directions=not args.first_failure, batch_size=args.batch_size,
                          noslip_iterations=args.noslip_iterations,
                          processes=args.processes,
                          multiccd=None if args.multiccd is None else MULTICCD[args.multiccd])
    except ConfigError as e:
        field = re.match(r"PoseConfig\.(\w+)", str(e))
        option = OPTIONS.get(field.group(1) if field else "", "")
        parser.error(f"argument {option}: {e}" if option else str(e))


def check_paths(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """parser.error for a missing hand MJCF (or a named hand whose file is absent or changed),
    grasps path or object root, and --resume without --out. A shipped hand's name (HAND_FILES)
    becomes its MJCF, and its wrist slides the --drop-joints where none are given."""
    if args.hand in HAND_FILES:
        table, _ = resolve_hand(args.hand)
        args.hand = hand_mjcf(table)
        args.drop_joints = args.drop_joints or list(table.wrist)
    elif args.hand in POSE_HANDS:
        try:
            pose_hand_mjcf(args.hand)
        except MjxgraspError as e:
            parser.error(f"argument --hand: {e}")
    elif not Path(args.hand).is_file():
        parser.error(f"argument --hand: no MJCF file at {args.hand}")
    if not args.grasps.exists():
        parser.error(f"argument GRASPS: no such file or folder: {args.grasps}")
    if args.object_root is not None and not args.object_root.is_dir():
        parser.error(f"argument --object-root: no such folder: {args.object_root}")
    if args.resume and args.out is None:
        parser.error("--resume needs --out DIR (the folder of the run to continue)")


def resume_command(argv: Sequence[str], out: Path) -> str:
    """The command line that continues this run: argv without --out and --resume, then
    --out OUT --resume."""
    args, skip = [], False
    for a in argv:
        if skip:
            skip = False
        elif a == "--out":
            skip = True
        elif not (a.startswith("--out=") or a == "--resume"):
            args.append(a)
    return shlex.join(["python", "-m", "mjxgrasp.evaluate", *args, "--out", os.fspath(out),
                       "--resume"])
