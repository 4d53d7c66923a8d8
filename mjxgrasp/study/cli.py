"""The command line of `python -m mjxgrasp.sweep`: its presets, options and their checks
(build_parser), and the study a parsed command asks for (resolve). mjxgrasp.sweep runs it."""

from __future__ import annotations

import argparse
import textwrap
from pathlib import Path

import numpy as np

from mjxgrasp.hands.resolve import resolve_hand
from mjxgrasp.model.objects import NOMINAL, SHAPES
from mjxgrasp.model.options import (
    add_engine_options,
    add_export_option,
    add_output_options,
    add_sizes_option,
    add_physics_options,
    add_scene_options,
    add_seeds_option,
    arg,
    config_from_args,
    nonneg_int,
    positive_int,
    seed_start,
    size_arg,
)
from mjxgrasp.model.sizespec import (
    parse_shape_sizes,
    parse_sizes,
    unique_rows,
)
from mjxgrasp.study.session import default_out_dir


# Studies by name. sizes: a --sizes text (list of X,Y,Z and/or grid specs); seeds: per size;
# batch_size: worlds per evaluate_grasp call (one fixed shape, so one compilation per run).
PRESETS = {
    "quick": dict(
        sizes="0.06,0.158,0.21 0.07,0.158,0.21", seeds=4, protocol="lift",
        batch_size=8, trajectory=True,
        about="cracker box (x = 60 mm) and a 70 mm thick one; 4 seeds each (8 rollouts: one "
              "call of 8 worlds on a CPU); protocol lift, trajectories on; ~3 min on a 2-core "
              "CPU, most of it the jit compile"),
    "paper": dict(
        sizes="0.06,0.158,0.21", seeds=1000, protocol="paper", batch_size=250, trajectory=True,
        about="Table I: YCB cracker box, 1000 seeds, the paper's protocol (object on the table), "
              "fingertip trajectories recorded; a GPU run (CPU: ~30-45 min at ~0.5 rollouts/s)"),
    "robustness": dict(
        sizes="grid:x=0.03:0.12:10,y=0.098:0.218:5,z=0.21", seeds=200, protocol="lift",
        batch_size=1000, trajectory=False,
        about="object sizes around the cracker box: x 30-120 mm (10 values) by y 98-218 mm "
              "(5 values, 158 included), z 210 mm; 200 seeds each (10000 rollouts); for a GPU"),
    # objects: one study per shipped object, into DIR/<object>; None: a mesh's own size
    "shapes": dict(
        objects={"box": "0.06,0.158,0.21 0.09,0.158,0.21", "cylinder": "r=0.025/0.033,h=0.12/0.2",
                 "sphere": "r=0.03:0.045:4", "capsule": "r=0.025/0.033,h=0.12/0.2",
                 "bottle": None, "mug": None, "drill_handle": None},
        seeds=32, protocol="lift", batch_size=128, trajectory=False, strategy="opposition",
        about="every shipped shape (box, cylinder, sphere, capsule) at a few sizes and every "
              "shipped mesh (bottle, mug, drill_handle), 32 seeds each, the opposition grasp; "
              "one study per object in DIR/<object> and DIR/shapes.json, shapes.md; the "
              "cylinder needs MuJoCo Warp (warp-lang). For a GPU (one compile per object)"),
}


# ----------------------------------------------------------------------------- command line
class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the line breaks of help texts that have them; wraps the others."""

    def _split_lines(self, text, width):
        return text.splitlines() if "\n" in text else super()._split_lines(text, width)


def build_parser() -> argparse.ArgumentParser:
    wrap = lambda text, indent="": textwrap.fill(text, 78, initial_indent=indent,  # noqa: E731
                                                  subsequent_indent=indent + " " * 13)
    presets = "\n".join(wrap(f"{k:<12} {v['about']}", "  ") for k, v in PRESETS.items())
    p = argparse.ArgumentParser(
        prog="python -m mjxgrasp.sweep",
        formatter_class=_Formatter,
        description=textwrap.fill(
            "Run a batched grasp study (object sizes x seeds) in MuJoCo MJX and write a results "
            "folder: results.csv (one row per rollout), summary.json (config, versions, device, "
            "timing, per-size success with 95% Wilson intervals, failure counts), table1.md (the "
            "paper's Table I beside this run) and figures/*.png.", 78)
        + "\n\npresets (options given explicitly override them):\n" + presets,
        epilog=textwrap.fill(
            "Interrupted runs (Ctrl-C, kill) keep every finished batch; run the same command "
            "again with --out DIR --resume to run only the missing (size, seed) pairs.", 78))
    p.add_argument("--preset", choices=tuple(PRESETS), default="quick",
                   help="the study to run (default: quick); see the list above")
    add_scene_options(p)
    add_sizes_option(p, default_note="the preset's")
    add_seeds_option(p, per="object size", note="seeds FIRST..FIRST+N-1; default: the preset's")
    p.add_argument("--first-seed", type=arg(seed_start, "seed"), default=0, metavar="FIRST",
                   help="first seed (default 0); a seed fixes every random draw of a rollout")
    add_physics_options(p)
    add_engine_options(p, impl_note="summary.json's config says which ran", x64=True,
                       batch_size="the study is split into batches of B, the last one padded, "
                                  "each saved when done; default: the preset's")
    add_output_options(
        p, out_help="results folder (default: results/<timestamp>); it must not hold result "
                    "chunks already unless --resume",
        resume_help="continue an interrupted study in --out DIR: run only the (size, seed) "
                    "pairs not saved yet; the study's settings must be the same",
        render="figures/phases_*.png: one successful and one failed rollout per size")
    add_export_option(p, what="every grasp the study judged (one file per size and seed, "
                              "its sweep verdict in the file's sweep_success)")
    p.add_argument("--trajectory", action=argparse.BooleanOptionalAction, default=None,
                   help="record fingertip trajectories (trajectories.npz, figures/trajectories.png; "
                        "~14 kB per rollout). Default: on for quick and paper, off for robustness")
    p.add_argument("--crosscheck", type=arg(nonneg_int, "count"), default=0, metavar="N",
                   help="after the study, replay N of its rollouts (spread over the sizes) in "
                        "MuJoCo C and report the verdict agreement (crosscheck.json and "
                        "summary.json 'crosscheck'; default 0)")
    g = p.add_argument_group(
        "several processes (hosts)", textwrap.fill(
        "Start the same command once per host (e.g. srun under SLURM, mpirun): each process "
        "evaluates its slice of the (size, seed) pairs on its own devices into "
        "DIR/parts/process_K/, and process 0 merges the parts into DIR when all are done. "
        "jax.distributed is started when these options, $JAX_COORDINATOR_ADDRESS / "
        "$JAX_NUM_PROCESSES / $JAX_PROCESS_ID, or a SLURM or Open MPI launch of several tasks "
        "say so; --out is then required.", 78))
    g.add_argument("--coordinator", metavar="HOST:PORT",
                   help="address of process 0, which the others connect to (a free port there)")
    g.add_argument("--num-processes", type=arg(positive_int, "count"), metavar="N",
                   help="number of processes in the study")
    g.add_argument("--process-id", type=arg(seed_start, "index"), metavar="K",
                   help="this process's index, 0..N-1")
    g.add_argument("--merge", type=Path, metavar="DIR",
                   help="only merge the saved parts of the study in DIR into its results "
                        "(results.csv, summary.json, table1.md, figures/); runs nothing")
    p.add_argument("--engine-check", action=argparse.BooleanOptionalAction, default=None,
                   help="replay a sample of the study in MuJoCo C (the phase pictures' rollouts, "
                        "one success and one failure per size, and the most fragile others, up "
                        "to 8 a batch) and write the verdict agreement into summary.json "
                        "('engine_check'). Default: on when the pictures are, whose recording "
                        "and replay it shares (a few seconds); --engine-check with --no-render "
                        "records its own (a compile: minutes on a CPU)")
    p.add_argument("--max-chunks", type=arg(positive_int, "count"), help=argparse.SUPPRESS)
    return p


def resolve_all(args: argparse.Namespace) -> list[dict]:
    """The studies a command asks for: resolve(args), or under a preset with `objects`
    (shapes) one study per object, each into OUT/<object>."""
    preset = PRESETS[args.preset]
    if "objects" not in preset:
        return [resolve(args)]
    if args.sizes is not None or getattr(args, "object", "box") != "box":
        raise ValueError(f"argument --preset: {args.preset} sets every object and its sizes "
                         "(no --object, no --sizes)")
    root = Path(args.out) if args.out is not None else default_out_dir()
    studies = []
    for kind, spec in preset["objects"].items():
        one = argparse.Namespace(**{**vars(args), "object": kind, "out": root / kind,
                                    "sizes": None if spec is None else
                                    [size_arg(t) for t in spec.split()]})
        studies.append(resolve(one) | {"root": root})
    return studies


def resolve(args: argparse.Namespace) -> dict:
    """The study an argparse namespace asks for: sizes, seeds, cfg, batch_size, out, object."""
    preset = PRESETS[args.preset]
    kind = getattr(args, "object", "box")
    shape = SHAPES.get(kind)
    if shape is None:  # a mesh: its one size comes from its hull (study_scene)
        if args.sizes is not None:
            raise ValueError("argument --sizes: a mesh --object has one size; scale it with "
                             "--scale")
        sizes = None
    elif args.sizes is not None:
        blocks = [parse_shape_sizes(b, shape) if isinstance(b, str) else b for b in args.sizes]
        sizes = unique_rows([r for block in blocks for r in block])
    elif shape.name != "box":
        sizes = np.array([NOMINAL[shape.name]], np.float64)
    else:
        sizes = parse_sizes(preset["sizes"])
    if sizes is not None:
        shape.check_extents(sizes, "argument --sizes")
    n_seeds = args.seeds if args.seeds is not None else preset["seeds"]
    if args.first_seed + n_seeds > 2**31:
        raise ValueError("--first-seed + --seeds must be <= 2**31")
    seeds = np.arange(args.first_seed, args.first_seed + n_seeds, dtype=np.int64)
    hand, _ = resolve_hand(getattr(args, "hand", "dexhand"))
    cfg = config_from_args(
        args, strategy=preset.get("strategy", "thumb_over"),
        protocol=args.protocol or preset["protocol"],
        record_trajectory=preset["trajectory"] if args.trajectory is None else args.trajectory)
    return dict(sizes=sizes, seeds=seeds, cfg=cfg,
                batch_size=args.batch_size or preset["batch_size"],
                out=args.out if args.out is not None else default_out_dir(), object=kind,
                scale=getattr(args, "scale", 1.0), hand=hand.key)
