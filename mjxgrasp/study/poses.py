"""Evaluating a folder of generated grasps into a results folder: the loop behind
`python -m mjxgrasp.evaluate` (its options: study/poses_cli.py).

    evaluate_folder("graspdata/", "right_hand.xml", PoseConfig(), "results/run1")

The grasps (grasp.files.read_grasps), ordered by (object, scale) group, are split into chunks of
at most chunk_size grasps that may span several groups (so impl c's one pool and Warp's union
model batch a dataset's objects together); every chunk is one batch.poses.evaluate_poses call
whose rows are saved as a chunk of the results store (report.results.ResultsWriter, the
sweep's) as soon as it returns, so an interrupted run loses at most the chunk in flight. The
loop is the sweep's (study.session.run_batches: progress, timing, interrupt). Under --impl warp
the command sets XLA_PYTHON_CLIENT_PREALLOCATE=false unless it is set (MuJoCo Warp allocates its
own GPU memory; JAX, for Q1, would otherwise reserve 75% of it first). A resume skips the
grasps the chunks hold (by source file and index) and evaluates the rest. At the end:
results.csv (the chunks merged, in the order evaluated), figures/ (viz/pose_plots.py) and, last,
summary.json (its presence marks a finished run).

Folder layout (the sweep's conventions, mjxgrasp.report.results and mjxgrasp.study.session):
  DIR/chunks/chunk_00000.csv, ...  one file per finished chunk, results.csv's columns
  DIR/chunks/meta.json  the settings fingerprint (PoseConfig, hand, grasps, object root,
                        format): a resume must match it but for results.NOT_COMPARED
  DIR/results.csv       one row per grasp (report/poses.py names the columns); written at the
                        end and when interrupted
  DIR/sweep_runs.json   timing of each session (study.session.Session), summed over resumes
  DIR/summary.json      config, versions, device, timing, rates, causes, pose check
  DIR/figures/*.png     success_per_object, motion_histograms, phases_held, phases_dropped
A folder of the layout before (DIR/config.json and an appended results.csv) is taken over on
resume: its complete rows become the first chunk, config.json the fingerprint.
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from mjxgrasp.atomic import to_jsonable, write_json
from mjxgrasp.batch import engines
from mjxgrasp.batch.poses import evaluate_poses, groups
from mjxgrasp.batching import chunk_rows
from mjxgrasp.errors import ResumeError
from mjxgrasp.grasp import schedule
from mjxgrasp.grasp.files import read_grasps
from mjxgrasp.hands.resolve import POSE_HANDS
from mjxgrasp.pose_config import PoseConfig
from mjxgrasp.report import poses as report
from mjxgrasp.report.results import ResultsWriter, has_chunks, merge_results
from mjxgrasp.study import poses_cli
from mjxgrasp.study.poses_cli import CHUNK
from mjxgrasp.study.session import (Session, default_out_dir, load_runs, optional_step,
                                    resume_command, run_batches, run_guarded, run_summary)

OLD_CONFIG = "config.json"  # the fingerprint of the layout before the chunks
RESULTS_FILE = "results.csv"
# resume: a field a saved fingerprint lacks counts as equal where the new value is its default
DEFAULTS = to_jsonable({f.name: f.default for f in dataclasses.fields(PoseConfig)})
RATE_NOTE = ("grasps evaluated / seconds spent in evaluate_poses calls minus the JAX "
             "compilation inside them (Q1's program; MJX's rollout), summed over sessions; "
             "excludes file I/O and figures")


def _stderr(*a) -> None:
    print(*a, file=sys.stderr, flush=True)


def fingerprint(cfg: PoseConfig, hand, grasps, object_root=None, fmt=None) -> dict:
    """The settings a results folder records (DIR/chunks/meta.json), as JSON types."""
    absolute = lambda p: None if p is None else os.path.abspath(os.fspath(p))  # noqa: E731
    named = isinstance(hand, str) and hand in POSE_HANDS  # a hand by name is recorded by it
    # multiccd as resolved (the protocol's default spelled out): a folder of another contact
    # model, or of a version before the setting, is not resumed
    return to_jsonable({"config": {**dataclasses.asdict(cfg), "multiccd": cfg.multiccd_on},
                        "hand": hand if named else absolute(hand),
                        "grasps": absolute(grasps), "object_root": absolute(object_root),
                        "format": fmt})


def holds_results(out: Path) -> bool:
    """Whether DIR holds at least one grasp's result: a chunk, or a row of the former layout's
    results.csv."""
    old = Path(out) / RESULTS_FILE
    return has_chunks(out) or ((Path(out) / OLD_CONFIG).is_file() and old.is_file()
                               and bool(report.read_csv_rows(old)[1]))


def _take_over(out: Path) -> None:
    """A folder of the former layout (DIR/config.json, DIR/results.csv appended to) as a results
    store: its complete rows the first chunk, config.json the fingerprint (which the resume
    then checks, as it checks the columns)."""
    old, meta = out / OLD_CONFIG, out / "chunks" / "meta.json"
    if not old.is_file() or meta.exists():
        return
    if (out / RESULTS_FILE).is_file():
        header, rows, _ = report.read_csv_rows(out / RESULTS_FILE)
        ResultsWriter(out, resume=True, keys=report.row_keys).write_rows(header, rows)
    write_json(meta, json.loads(old.read_text()))  # after the rows: a crash redoes them
    old.unlink()


def chunks(grasps, size: int) -> list[np.ndarray]:
    """Row indices of grasps in chunks of at most `size` rows, grouped by (object, scale) and
    in order of the groups' first appearance; a chunk may hold several groups."""
    order = np.concatenate(groups(grasps)) if len(grasps) else np.zeros(0, int)
    return chunk_rows(order, size)


def _evaluate_chunk(g, hand, cfg: PoseConfig, session: Session, advance):
    """evaluate_poses of one chunk (advance(n): n more grasps done), its warnings recorded
    into the session and shown again as they came."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = evaluate_poses(g, hand, cfg, progress=advance)
    rec = session.rec
    for w in caught:
        if issubclass(w.category, UserWarning) and str(w.message) not in rec["warnings"]:
            rec["warnings"].append(str(w.message))
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return res


def _merge(out: Path) -> None:
    """DIR/results.csv from the chunks, in the order saved."""
    merge_results(out, keys=report.row_keys, sort=False)


def evaluate_folder(grasps_path, hand, cfg: PoseConfig, out, *, object_root=None, fmt=None,
                    resume: bool = False, progress: bool = True, figures: bool = True,
                    render: bool = True, chunk_size: int = CHUNK, say=_stderr) -> dict:
    """Evaluate every grasp of `grasps_path` (a file or folder, read_grasps) with the hand MJCF
    `hand` under `cfg` into the results folder `out`; returns summary.json's dict.

    object_root, fmt: read_grasps's. resume: continue the run in `out` (its settings must match:
    ResumeError naming the fields otherwise). progress: a tqdm bar on stderr (grasps done /
    total). figures: figures/ (plots and, where render, phase strips; without OpenGL the
    strips are skipped with a RuntimeWarning). chunk_size: grasps per evaluate_poses call and
    saved chunk. KeyboardInterrupt keeps every saved chunk (results.csv holds them) and
    propagates.
    """
    out = Path(out)
    grasps = read_grasps(grasps_path, object_root=object_root, fmt=fmt)
    directions = list(schedule.direction_names(cfg.protocol))
    header = report.result_columns(directions)
    meta = fingerprint(cfg, hand, grasps_path, object_root, fmt)
    if not resume and holds_results(out):
        raise FileExistsError(f"{out} already holds results; resume them (--resume) or choose "
                              "another output folder")
    if resume:
        _take_over(out)
    writer = ResultsWriter(out, resume=resume, meta=meta, keys=report.row_keys, defaults=DEFAULTS)
    if writer.header not in (None, header):
        raise ResumeError(f"cannot resume {out}: its saved columns {writer.header[:8]}... are "
                          f"not this run's {header[:8]}...; evaluate into another folder (--out)")
    done = writer.done_pairs()
    left = np.flatnonzero([(str(s), int(i)) not in done
                           for s, i in zip(grasps.source, grasps.index)])
    n_skip = len(grasps) - len(left)
    say(f"mjxgrasp.evaluate: {len(grasps)} grasps ({len(groups(grasps))} object/scale "
        f"groups), protocol {cfg.protocol}, impl {cfg.impl}, {cfg.seeds} seed(s), into {out}"
        + (f"; {n_skip} already saved, {len(left)} to evaluate" if resume else ""))
    session = Session(out, chunk_size)
    session.rec["warnings"] = []
    if len(left):
        todo = grasps.take(left)
        rows = lambda res: report.csv_rows(report.result_rows(res, directions), header)  # noqa: E731
        try:
            run_batches(chunks(todo, chunk_size),
                        lambda idx, advance: _evaluate_chunk(todo.take(idx), hand, cfg, session,
                                                             advance),
                        lambda idx, res: writer.write_rows(header, rows(res)), session,
                        done=n_skip, total=len(grasps), out=out, prog="mjxgrasp.evaluate",
                        unit="grasp", verb="evaluate", progress=progress,
                        first="first chunk: jit compile", say=say)
        except KeyboardInterrupt:
            _merge(out)
            raise
        except BaseException:
            writer.abandon()
            raise
    return finish_folder(out, grasps, hand, cfg, meta, session, figures=figures, render=render,
                         say=say)


def _figures(out: Path, rows: dict, grasps, hand, cfg: PoseConfig, say, render: bool) -> None:
    """figures/: the plots, then the phase strips; a failure warns (RuntimeWarning) instead of
    ending the run, as the sweep's pictures do (no OpenGL, above all)."""
    from mjxgrasp.viz import pose_plots  # noqa: PLC0415 (matplotlib, OpenGL)

    with optional_step("mjxgrasp.evaluate: no plots"):
        pose_plots.write_figures(out, rows, cfg)
    if not render:
        return
    with optional_step("mjxgrasp.evaluate: no phase pictures"):
        t = time.perf_counter()
        n = len(pose_plots.write_phase_strips(out / "figures", rows, grasps, hand, cfg))
        say(f"mjxgrasp.evaluate: {n} phase strips in {out / 'figures'} "
            f"({time.perf_counter() - t:.1f} s: MuJoCo C replay, rendering)")


def finish_folder(out: Path, grasps, hand, cfg: PoseConfig, meta: dict,
                  session: Session | None = None, *, figures: bool = True,
                  render: bool = True, say=_stderr) -> dict:
    """DIR/results.csv from the chunks, figures/ (when figures; the phase strips where render
    too) and, last, DIR/summary.json; returns it."""
    _merge(out)
    rows = report.read_pose_results(out)
    if figures:
        _figures(out, rows, grasps, hand, cfg, say, render)
    if session is not None:
        session.close()
    seen = [w for r in load_runs(out) for w in r.get("warnings", [])]
    summary = {
        "config": {**meta["config"], "hand": meta["hand"], "grasps": meta["grasps"],
                   "object_root": meta["object_root"], "format": meta["format"]},
        **run_summary(out, engines.of(cfg).device, "grasps_per_s", RATE_NOTE, "evaluate_poses"),
        **report.summarize_poses(rows), "pose_check": report.pose_check(rows, seen)}
    write_json(out / "summary.json", summary)  # last: its presence marks a finished run
    return summary


def cli(argv=None) -> int:
    """python -m mjxgrasp.evaluate (study/poses_cli.py's options); the exit status: 0, 2 for
    bad arguments or inputs, 130 when interrupted (the command that resumes is printed)."""
    from mjxgrasp.compile_cache import enable_compilation_cache  # noqa: PLC0415

    argv = list(sys.argv[1:] if argv is None else argv)
    parser = poses_cli.build_parser()
    args = parser.parse_args(argv)
    poses_cli.check_paths(parser, args)
    cfg = poses_cli.pose_config(parser, args)
    # what the engine needs of the process before JAX starts (MuJoCo Warp: its GPU memory)
    eng = engines.of(cfg)
    for k, v in eng.process_env().items():
        os.environ.setdefault(k, v)
    from mjxgrasp.errors import MjxgraspError  # noqa: PLC0415

    try:
        eng.require("impl")
    except MjxgraspError as e:
        parser.error(f"argument --impl: {e}")
    out = args.out if args.out is not None else default_out_dir(prefix="evaluate-")
    if not args.resume and holds_results(out):
        parser.error(f"argument --out: {out} already holds results; add --resume to continue "
                     "that run, or choose another folder")
    enable_compilation_cache()  # the sweep's: Q1's program (and MJX's rollout) compile once
    code, summary = run_guarded(
        parser.prog, resume_command("mjxgrasp.evaluate", argv, out),
        lambda: evaluate_folder(args.grasps, args.hand, cfg, out, object_root=args.object_root,
                                fmt=args.format, resume=args.resume,
                                progress=not args.no_progress, render=not args.no_render,
                                chunk_size=args.chunk_size))
    if code is not None:
        return code
    print(report.format_pose_summary(summary))
    rate = summary["grasps_per_s"]
    print(f"\n{summary['n']} grasps in {summary['wall_time_s']:.1f} s (JAX compile "
          f"{summary['compile_time_s']:.1f} s; {rate or float('nan'):.2f} grasps/s) on "
          f"{summary['device']}; results in {out}{os.sep}")
    return 0
