"""The command line of `python -m mjxgrasp.evaluate`: its options (build_parser), the PoseConfig
a parsed command asks for (pose_config; a ConfigError becomes an argparse error naming the
option)."""

from __future__ import annotations

import argparse
import re
import textwrap
from pathlib import Path

from mjxgrasp.engine_names import ENGINES
from mjxgrasp.errors import ConfigError, MjxgraspError
from mjxgrasp.grasp.files import FORMATS
from mjxgrasp.hands.resolve import HAND_FILES, POSE_HANDS, hand_mjcf, pose_hand_mjcf, resolve_hand
from mjxgrasp.model.options import (
    MULTICCD,
    add_engine_options,
    add_floating_physics_options,
    add_grasp_file_options,
    add_hand_arguments,
    add_output_options,
    add_seeds_option,
)
from mjxgrasp.pose_config import PoseConfig

PROG = "python -m mjxgrasp.evaluate"
CHUNK = 256  # grasps per saved chunk (one evaluate_poses call) by default
# PoseConfig fields set by the option of their name (c_threads: --c-threads), and the others'
# options (error messages name the option)
SAME_NAME = ("protocol", "impl", "seeds", "friction", "torsional_friction", "noslip_iterations",
             "c_threads", "c_processes", "batch_size")
OPTIONS = {"object_mass": "--mass", "object_density": "--density"}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of python -m mjxgrasp.evaluate (model/options.py's groups)."""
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
            "Grasps are evaluated in chunks (--chunk-size), each saved in DIR/chunks/ "
            "when done; an interrupted run (Ctrl-C, kill) keeps every finished "
            "chunk: run the same command again with --out DIR --resume to evaluate only the "
            "grasps missing from it.", 78))
    add_grasp_file_options(p, formats=FORMATS)
    add_hand_arguments(p, floating=True)
    add_seeds_option(p, per="grasp", default=PoseConfig.seeds,
                     note="seed 0 is the file's grasp, seeds 1..N-1 perturb it: robust_rate; "
                          "default 1")
    add_floating_physics_options(p)
    add_engine_options(p, impls=ENGINES, impl_default=PoseConfig.impl,
                       batch_size="--impl jax / warp; default 256",
                       batch_default=PoseConfig.batch_size)
    add_output_options(
        p, out_help="results folder (default: results/evaluate-<timestamp>); it must not "
                    "hold results already unless --resume",
        resume_help="continue the run in --out DIR: evaluate only the grasps (by source "
                    "file and index) missing from its results.csv; the settings must match",
        render="figures/phases_held.png, phases_dropped.png: one held and one dropped "
               "grasp", chunk_default=CHUNK)
    return p


def pose_config(parser: argparse.ArgumentParser, args: argparse.Namespace) -> PoseConfig:
    """The PoseConfig of parsed arguments; parser.error (exit status 2) naming the option for
    a value PoseConfig refuses."""
    try:
        return PoseConfig(**{f: getattr(args, f) for f in SAME_NAME},
                          object_mass=args.mass, object_density=args.density,
                          root_offset=tuple(args.root_offset),
                          drop_joints=tuple(args.drop_joints),
                          all_directions=not args.first_failure,
                          multiccd=None if args.multiccd is None else MULTICCD[args.multiccd])
    except ConfigError as e:
        field = re.match(r"PoseConfig\.(\w+)", str(e))
        if field is None:
            parser.error(str(e))
        name = field.group(1)
        parser.error(f"argument {OPTIONS.get(name, '--' + name.replace('_', '-'))}: {e}")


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
