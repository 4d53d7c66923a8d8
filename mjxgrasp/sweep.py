"""python -m mjxgrasp.sweep: run a grasp study over object sizes and seeds into a results folder.

    python -m mjxgrasp.sweep                               # quick preset, a few minutes on a CPU
    python -m mjxgrasp.sweep --preset paper --out results/table1
    python -m mjxgrasp.sweep --sizes grid:x=0.04:0.10:4 --seeds 50 --batch-size 64
    python -m mjxgrasp.sweep --out results/table1 --preset paper --resume   # after Ctrl-C / kill

Every (object size, seed) pair is one rollout of evaluate_grasp. The pairs are run in batches of
--batch-size worlds (the last batch is padded; padded rows are not saved) and each finished batch
is saved at once as its own chunk (mjxgrasp.report.results.ResultsWriter), so an interrupted study loses at
most the batch in flight; --resume runs only the missing pairs. At the end the folder holds
results.csv, summary.json, table1.md and figures/*.png (docs/usage.md).

Each batch is split over the process's local devices (mjxgrasp.batch.sharding). Several processes
(hosts) run one study when jax.distributed is started (--coordinator/--num-processes/--process-id,
$JAX_COORDINATOR_ADDRESS/$JAX_NUM_PROCESSES/$JAX_PROCESS_ID, or a SLURM/Open MPI launch; see
mjxgrasp.batch.multihost): process K runs its slice of the pairs into DIR/parts/process_K and process 0
merges the parts into DIR once all are done; `--merge DIR` redoes that merge alone.

Library use: `run_study(sizes, seeds, cfg, out, batch_size, resume)` is the loop the CLI runs; the
experiments/ scripts build on it. `merge_study(out)` is --merge.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from mjxgrasp.compile_cache import enable_compilation_cache as _enable_compilation_cache
from mjxgrasp.errors import MjxgraspError
from mjxgrasp.model.objects import SHAPES
from mjxgrasp.study.cli import build_parser, resolve_all
from mjxgrasp.study.finish import default_scene, merge_study  # merge_study: library use
from mjxgrasp.study.run import run_study  # library use of the sweep (the module docstring)
from mjxgrasp.study.session import resume_command, run_guarded


def study_scene(study: dict):
    """The scene of a resolved study: the default one, or its hand's and object shape's."""
    hand = study.get("hand", "dexhand")
    if study.get("object", "box") == "box" and hand == "dexhand":
        return default_scene()
    from mjxgrasp.model.scene import load_scene  # noqa: PLC0415 (imports jax)

    kind = study.get("object", "box")
    if kind == "box":
        return load_scene(hand=hand)
    if kind in SHAPES:
        return load_scene(object=kind, hand=hand)
    scene = load_scene(object=kind, scale=study.get("scale", 1.0), hand=hand)
    if study.get("sizes") is None:
        study["sizes"] = scene.nominal_size[None]
    return scene


def _resume_command(argv: Sequence[str], out: Path) -> str:
    return resume_command("mjxgrasp.sweep", argv, out, valued=("--out", "--max-chunks"))


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


@contextlib.contextmanager
def sigterm_as_interrupt():
    """Within the block, SIGTERM (plain `kill`) raises KeyboardInterrupt like Ctrl-C, so a killed
    study reports what is saved and how to resume. A no-op outside the main thread."""
    old = None
    try:
        old = signal.signal(signal.SIGTERM, _raise_interrupt)
    except (ValueError, AttributeError):  # not the main thread, or no SIGTERM on this platform
        old = None
    try:
        yield
    finally:
        if old is not None:
            signal.signal(signal.SIGTERM, old)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of python -m mjxgrasp.sweep; returns the exit status (130 when interrupted)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.merge is not None:
        return _merge_main(parser, args.merge)
    studies = _studies(parser, args)
    index, count = _start(parser, args)
    from mjxgrasp.batch import multihost  # noqa: PLC0415

    summaries, skipped = {}, {}
    for study in studies:
        scene = study_scene(study)  # after initialize: it builds MJX models (jax arrays)
        why = _backend_for(study, scene) if len(studies) > 1 else None
        if why:
            print(f"mjxgrasp.sweep: {study['object']} skipped: {why}", file=sys.stderr)
            skipped[study["object"]] = why
            continue
        code, summary = _run_one(parser, args, argv, study, scene, index, count)
        if code is not None:
            return code
        summaries[study["object"]] = summary
    # Only here: on an error, shutting down would wait for the others first (and hide the
    # traceback); exiting lets the coordination service tell them that this process is gone.
    multihost.shutdown()
    if index != 0:
        return 0  # process 0 prints the summary of the merged study
    return _report(args, studies, summaries, skipped)


def _studies(parser, args) -> list[dict]:
    """The studies of the command line, checked before anything runs (parser.error otherwise):
    the engine can run here, every --out is new unless --resume."""
    if args.resume and args.out is None:
        parser.error("--resume needs --out DIR (the folder of the study to continue)")
    from mjxgrasp.batch import engines  # noqa: PLC0415 (imports jax)
    from mjxgrasp.report.results import has_chunks  # noqa: PLC0415

    try:
        engines.require(args.impl, "--impl")
    except MjxgraspError as e:
        parser.error(f"argument {e}")
    try:
        studies = resolve_all(args)
    except ValueError as e:
        parser.error(str(e))
    for study in studies:
        if not args.resume and has_chunks(Path(study["out"])):
            parser.error(f"argument --out: {study['out']} already holds results; add --resume "
                         "to continue that study, or choose another folder")
    return studies


def _start(parser, args) -> tuple[int, int]:
    """The process's JAX settings (compilation cache, --x64) and its place among the study's
    processes: (index, count)."""
    from mjxgrasp.batch import multihost  # noqa: PLC0415

    _enable_compilation_cache()
    if args.x64:
        import jax  # noqa: PLC0415

        jax.config.update("jax_enable_x64", True)  # before any model or array is built
    try:
        index, count = multihost.initialize(args.coordinator, args.num_processes, args.process_id)
    except ValueError as e:
        parser.error(f"several processes: {e}")
    if count > 1 and args.out is None:
        parser.error("--out DIR is required with several processes (they share one folder)")
    return index, count


def _report(args, studies: list, summaries: dict, skipped: dict) -> int:
    """Print the finished studies' summary (several objects: the per-object table), with the
    --crosscheck replay of a single study; the exit status."""
    if len(studies) > 1:
        from mjxgrasp.study.finish import write_objects_summary  # noqa: PLC0415

        print(write_objects_summary(studies[0]["root"], summaries, skipped))
        return 0
    study, summary = studies[0], summaries[studies[0]["object"]]
    if args.crosscheck:
        summary = _crosscheck(study, summary, Path(study["out"]), args.crosscheck)
    return _print_summary(summary, Path(study["out"]))


def _backend_for(study: dict, scene) -> str | None:
    """Under a preset of several objects: an object MJX-JAX cannot collide (the cylinder) runs
    on MuJoCo Warp where warp-lang is installed (study's cfg changed); else why it is skipped."""
    from mjxgrasp.batch import engines  # noqa: PLC0415

    cfg = engines.resolve_impl(study["cfg"])
    try:
        engines.engine(cfg.impl).check(scene, cfg)
        return None
    except MjxgraspError:
        pass
    if not engines.available("warp"):
        return (f"MJX-JAX has no collision of a {scene.object_shape} with the hand's box palm; "
                "install warp-lang (the `warp` extra) to run it on MuJoCo Warp")
    study["cfg"] = cfg.replace(impl="warp")
    return None


def _run_one(parser, args, argv, study: dict, scene, index: int, count: int):
    """run_study of one resolved study: (exit status or None, summary)."""
    out, cfg = Path(study["out"]), study["cfg"]
    who = f" (process {index} of {count})" if count > 1 else ""
    obj = "" if study.get("object", "box") == "box" else f"{study['object']}, "
    print(f"mjxgrasp.sweep{who}: {obj}{len(study['sizes'])} size(s) x {len(study['seeds'])} "
          f"seed(s) = {len(study['sizes']) * len(study['seeds'])} rollouts, protocol "
          f"{cfg.protocol}, batch {study['batch_size']}, into {out}", file=sys.stderr, flush=True)
    def call():
        with sigterm_as_interrupt():
            return run_study(study["sizes"], study["seeds"], cfg, out, study["batch_size"],
                             scene=scene, resume=args.resume, progress=not args.no_progress,
                             max_chunks=args.max_chunks, render=not args.no_render,
                             engine_check=args.engine_check,
                             extra_meta={"precision": "float64"} if args.x64 else None)

    code, summary = run_guarded(parser.prog,
                                _resume_command(argv, Path(study.get("root", out))), call)
    if code is not None:
        return code, None
    if args.export_grasps is not None and index == 0:
        _export(args.export_grasps, out, scene, cfg)
    return None, summary


def _export(folder: Path, out: Path, scene, cfg) -> None:
    """--export-grasps: every row of the study's results.csv as floating-hand grasp files."""
    from mjxgrasp.study.export import export_study  # noqa: PLC0415

    files = export_study(out, folder, scene, cfg)
    print(f"mjxgrasp.sweep: {len(files)} grasps exported to {folder}{os.sep} (evaluate them: "
          f"python -m mjxgrasp.evaluate {folder} --hand {scene.hand.name} ...)", file=sys.stderr)


def _merge_main(parser: argparse.ArgumentParser, out: Path) -> int:
    try:
        summary = merge_study(out)
    except (ValueError, FileNotFoundError) as e:
        print(f"{parser.prog}: error: {e}", file=sys.stderr)
        return 2
    return _print_summary(summary, out)


def _print_summary(summary: dict, out: Path) -> int:
    from mjxgrasp.report.tables import format_summary

    print(format_summary(summary))
    frag, check = summary.get("fragile"), summary.get("engine_check")
    if frag:
        print(f"\nfragile verdicts (mjxgrasp.metrics.margin: near a threshold, or held after losing the "
              f"grip): {frag['n']} of {summary['n_rollouts']}")
    if check:
        print(f"MuJoCo C engine check of {check['n']} rollouts: verdict agreement "
              f"{check['agreement']:.3f}, {len(check['disagreeing'])} disagreeing "
              f"({sum(d['fragile'] for d in check['disagreeing'])} of them flagged fragile)")
    rate = summary["rollouts_per_s"]
    print(f"\n{summary['n_rollouts']} rollouts in {summary['wall_time_s']:.1f} s "
          f"(JAX compile {summary['compile_time_s']:.1f} s; simulation "
          f"{rate:.2f} rollouts/s) on {summary['device']}; results in {out}{os.sep}")
    return 0


def crosscheck_pairs(sizes, seeds, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Up to n (size, seed) pairs of a study, spread over its sizes: round-robin over the sizes,
    lowest seeds first. Returns (sizes (k, 3), seeds (k,))."""
    sizes, seeds = np.asarray(sizes), np.asarray(seeds)
    k = min(n, len(sizes) * len(seeds))
    i = np.arange(k)
    return sizes[i % len(sizes)], seeds[i // len(sizes)]


def _crosscheck(study: dict, summary: dict, out: Path, n: int) -> dict:
    """Replay n rollouts of the study in MuJoCo C; add the agreement to summary.json."""
    from mjxgrasp.replay.crosscheck import crosscheck
    from mjxgrasp.atomic import write_json

    sizes, seeds = crosscheck_pairs(study["sizes"], study["seeds"], n)
    cc = crosscheck(study_scene(study), sizes, seeds, study["cfg"]).summary()
    cc["pairs"] = [dict(size=[float(v) for v in s], seed=int(k)) for s, k in zip(sizes, seeds)]
    write_json(out / "crosscheck.json", cc)
    summary = dict(summary, crosscheck={k: v for k, v in cc.items() if k != "pairs"})
    write_json(out / "summary.json", summary)
    print(f"MuJoCo C cross-check of {cc['n']} rollouts: verdict agreement {cc['agreement']:.3f}, "
          f"largest object deviation {1000 * cc['max_object_deviation_m']:.2f} mm",
          file=sys.stderr)
    return summary


if __name__ == "__main__":
    sys.exit(main())
