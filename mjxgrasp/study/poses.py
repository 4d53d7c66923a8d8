"""Evaluating a folder of generated grasps into a results folder: the loop behind
`python -m mjxgrasp.evaluate` (its options: study/poses_cli.py).

    evaluate_folder("graspdata/", "right_hand.xml", PoseConfig(), "results/run1")

The grasps (grasp.files.read_grasps), ordered by (object, scale) group, are split into chunks of
at most chunk_size grasps that may span several groups (so impl c's one pool and Warp's union
model batch a dataset's objects together); every chunk is one batch.poses.evaluate_poses call
whose rows are appended to DIR/results.csv (flushed and fsync'ed) as soon as it returns, so an
interrupted run loses at most the chunk in flight. Under --impl warp the command sets
XLA_PYTHON_CLIENT_PREALLOCATE=false unless it is set (MuJoCo Warp allocates its own GPU
memory; JAX, for Q1, would otherwise reserve 75% of it first). A resume reads results.csv,
skips the grasps it holds (by source file and index) and appends the rest; a line cut short by
a crash is dropped first. At the end: figures/ (viz/pose_plots.py) and, last, summary.json (its
presence marks a finished run).

Folder layout (the sweep's conventions, mjxgrasp.study.session and mjxgrasp.atomic):
  DIR/config.json       the settings fingerprint (PoseConfig, hand, grasps, object root,
                        format): a resume must match it but for threads, processes and
                        batch_size
  DIR/results.csv       one row per grasp (report/poses.py names the columns)
  DIR/sweep_runs.json   timing of each session (study.session.Session), summed over resumes
  DIR/summary.json      config, versions, device, timing, rates, causes, pose check
  DIR/figures/*.png     success_per_object, motion_histograms, phases_held, phases_dropped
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

from mjxgrasp.atomic import atomic_write, to_jsonable, write_json
from mjxgrasp.batch import engines
from mjxgrasp.batch.poses import evaluate_poses, groups
from mjxgrasp.errors import ResumeError
from mjxgrasp.grasp import schedule
from mjxgrasp.grasp.files import read_grasps
from mjxgrasp.hands.resolve import POSE_HANDS
from mjxgrasp.pose_config import PoseConfig
from mjxgrasp.report import poses as report
from mjxgrasp.study import poses_cli
from mjxgrasp.study.poses_cli import CHUNK
from mjxgrasp.study.session import (RUNS_FILE, CompileClock, Session, default_out_dir,
                                    study_totals, versions)

CONFIG_FILE = "config.json"
RESULTS_FILE = "results.csv"
# how worlds are stepped: no result depends on them
NOT_COMPARED = ("threads", "batch_size", "processes")
RATE_NOTE = ("grasps evaluated / seconds spent in evaluate_poses calls minus the JAX "
             "compilation inside them (Q1's program; MJX's rollout), summed over sessions; "
             "excludes file I/O and figures")


def _stderr(*a) -> None:
    print(*a, file=sys.stderr, flush=True)


def default_out(root="results") -> Path:
    """results/evaluate-<YYYYmmdd-HHMMSS> (the sweep's timestamp; a suffix if it exists)."""
    stamp = default_out_dir(root)
    path, i = stamp.with_name(f"evaluate-{stamp.name}"), 1
    while path.exists():
        path, i = stamp.with_name(f"evaluate-{stamp.name}-{i}"), i + 1
    return path


def fingerprint(cfg: PoseConfig, hand, grasps, object_root=None, fmt=None) -> dict:
    """The settings a results folder records (DIR/config.json), as JSON types."""
    absolute = lambda p: None if p is None else os.path.abspath(os.fspath(p))  # noqa: E731
    named = isinstance(hand, str) and hand in POSE_HANDS  # a hand by name is recorded by it
    # multiccd as resolved (the protocol's default spelled out): a folder of another contact
    # model, or of a version before the setting, is not resumed
    return to_jsonable({"config": {**dataclasses.asdict(cfg), "multiccd": cfg.multiccd_on},
                        "hand": hand if named else absolute(hand),
                        "grasps": absolute(grasps), "object_root": absolute(object_root),
                        "format": fmt})


def check_fingerprint(out: Path, meta: dict) -> None:
    """ResumeError naming every differing field ("config.<field>", "hand", ...) with its saved
    and its new value, unless DIR/config.json records `meta` (NOT_COMPARED aside)."""
    saved = json.loads((out / CONFIG_FILE).read_text())
    new = json.loads(json.dumps(meta))
    diff = []
    for k in sorted(set(saved) | set(new)):
        a, b = saved.get(k), new.get(k)
        if k == "config" and isinstance(a, dict) and isinstance(b, dict):
            diff += [(f"config.{f}", a.get(f), b.get(f)) for f in sorted(set(a) | set(b))
                     if f not in NOT_COMPARED and a.get(f) != b.get(f)]
        elif a != b:
            diff.append((k, a, b))
    if diff:
        what = "; ".join(f"{k}: saved {a!r}, now {b!r}" for k, a, b in diff)
        raise ResumeError(f"cannot resume {out}: settings differ from the saved run in "
                          f"{[k for k, _, _ in diff]} ({what})")


def holds_results(out: Path) -> bool:
    """Whether DIR/results.csv holds at least one grasp's row."""
    path = Path(out) / RESULTS_FILE
    return path.is_file() and bool(report.read_csv_rows(path)[1])


def open_folder(out: Path, meta: dict, header: list[str], resume: bool) -> set:
    """Make DIR ready to append to and return the (source, index) of the grasps it holds:
    FileExistsError if it holds results and not resume; ResumeError if resume and its settings
    or columns differ. A results.csv with a line cut short is rewritten without it."""
    out.mkdir(parents=True, exist_ok=True)
    path, cfg_path = out / RESULTS_FILE, out / CONFIG_FILE
    if not resume and holds_results(out):
        raise FileExistsError(f"{out} already holds results; resume them (--resume) or choose "
                              "another output folder")
    if resume and cfg_path.exists():
        check_fingerprint(out, meta)
    else:
        write_json(cfg_path, meta)
    if not resume or not path.exists():
        atomic_write(path, report.csv_text([], header))
        return set()
    old, rows, clean = report.read_csv_rows(path)
    if old != header:
        raise ResumeError(f"cannot resume {out}: results.csv's columns {old[:8]}... are not "
                          f"this run's {header[:8]}...")
    if not clean:
        atomic_write(path, report.csv_text(rows, header))
    return {(r[0], int(r[1])) for r in rows}


def _append(path: Path, text: str) -> None:
    with open(path, "a", newline="") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())


def chunks(grasps, size: int) -> list[np.ndarray]:
    """Row indices of grasps in chunks of at most `size` rows, grouped by (object, scale) and
    in order of the groups' first appearance; a chunk may hold several groups."""
    order = np.concatenate(groups(grasps)) if len(grasps) else np.zeros(0, int)
    return [order[i:i + size] for i in range(0, len(order), size)]


def _progress_bar(total: int, initial: int):
    from tqdm import tqdm  # noqa: PLC0415

    return tqdm(total=total, initial=initial, unit="grasp", file=sys.stderr,
                dynamic_ncols=True, desc="grasps")


def _evaluate_chunk(g, hand, cfg: PoseConfig, session: Session, bar):
    """evaluate_poses of one chunk, its time and warnings recorded into the session; the
    warnings are shown again as they came."""
    t = time.perf_counter()
    with CompileClock() as clock, warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = evaluate_poses(g, hand, cfg, progress=None if bar is None else bar.update)
    dt, dc = time.perf_counter() - t, clock.seconds()
    rec = session.rec
    rec["compile_time_s"] += dc
    rec["sim_time_s"] += max(dt - dc, 0.0)
    rec["sim_rollouts"] += len(g)
    for w in caught:
        if issubclass(w.category, UserWarning) and str(w.message) not in rec["warnings"]:
            rec["warnings"].append(str(w.message))
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return res


def run_chunks(todo, hand, cfg: PoseConfig, out: Path, header, session: Session, *,
               chunk_size: int, bar=None, say=_stderr) -> None:
    """Evaluate the GraspSet `todo` chunk by chunk, appending each chunk's rows to
    DIR/results.csv and saving the session's timing after it. KeyboardInterrupt keeps every
    finished chunk and says how many grasps are saved."""
    directions = list(schedule.DIRECTION_NAMES) if cfg.protocol == "fc" else ["lift"]
    done = 0
    try:
        for idx in chunks(todo, chunk_size):
            res = _evaluate_chunk(todo.take(idx), hand, cfg, session, bar)
            cols = report.result_rows(res, directions)
            _append(out / RESULTS_FILE, report.csv_text(report.csv_rows(cols, header)))
            session.save()
            done += len(idx)
    except KeyboardInterrupt:
        session.save()
        say(f"\nmjxgrasp.evaluate: interrupted; {done} of the {len(todo)} grasps of this "
            f"session are saved in {out / RESULTS_FILE}. Run the same command again with "
            f"--resume --out {out} to evaluate only the missing ones.")
        raise
    finally:
        if bar is not None:
            bar.close()


def evaluate_folder(grasps_path, hand, cfg: PoseConfig, out, *, object_root=None, fmt=None,
                    resume: bool = False, progress: bool = True, figures: bool = True,
                    chunk_size: int = CHUNK, say=_stderr) -> dict:
    """Evaluate every grasp of `grasps_path` (a file or folder, read_grasps) with the hand MJCF
    `hand` under `cfg` into the results folder `out`; returns summary.json's dict.

    object_root, fmt: read_grasps's. resume: continue the run in `out` (its settings must match:
    ResumeError naming the fields otherwise). progress: a tqdm bar on stderr (grasps done /
    total). figures: figures/ (plots and phase strips; without OpenGL the strips are skipped
    with a RuntimeWarning). chunk_size: grasps per evaluate_poses call and saved chunk.
    """
    out = Path(out)
    grasps = read_grasps(grasps_path, object_root=object_root, fmt=fmt)
    directions = list(schedule.DIRECTION_NAMES) if cfg.protocol == "fc" else ["lift"]
    header = report.result_columns(directions)
    meta = fingerprint(cfg, hand, grasps_path, object_root, fmt)
    done = open_folder(out, meta, header, resume)
    left = np.flatnonzero([(str(s), int(i)) not in done
                           for s, i in zip(grasps.source, grasps.index)])
    n_skip = len(grasps) - len(left)
    say(f"mjxgrasp.evaluate: {len(grasps)} grasps ({len(groups(grasps))} object/scale "
        f"groups), protocol {cfg.protocol}, impl {cfg.impl}, {cfg.seeds} seed(s), into {out}"
        + (f"; {n_skip} already saved, {len(left)} to evaluate" if resume else ""))
    session = Session(out, chunk_size)
    session.rec["warnings"] = []
    if len(left):
        bar = _progress_bar(len(grasps), n_skip) if progress else None
        run_chunks(grasps.take(left), hand, cfg, out, header, session, chunk_size=chunk_size,
                   bar=bar, say=say)
    return finish_folder(out, grasps, hand, cfg, meta, session, figures=figures, say=say)


def _figures(out: Path, rows: dict, grasps, hand, cfg: PoseConfig, say) -> None:
    """figures/: the plots, then the phase strips; a failure warns (RuntimeWarning) instead of
    ending the run, as the sweep's pictures do (no OpenGL, above all)."""
    from mjxgrasp.viz import pose_plots  # noqa: PLC0415 (matplotlib, OpenGL)

    try:
        pose_plots.write_figures(out, rows, cfg)
    except Exception as e:  # the results folder is complete without them
        warnings.warn(f"mjxgrasp.evaluate: no plots ({type(e).__name__}: {e})", RuntimeWarning,
                      stacklevel=3)
    try:
        t = time.perf_counter()
        n = len(pose_plots.write_phase_strips(out / "figures", rows, grasps, hand, cfg))
        say(f"mjxgrasp.evaluate: {n} phase strips in {out / 'figures'} "
            f"({time.perf_counter() - t:.1f} s: MuJoCo C replay, rendering)")
    except Exception as e:  # pictures are an extra
        warnings.warn(f"mjxgrasp.evaluate: no phase pictures ({type(e).__name__}: {e})",
                      RuntimeWarning, stacklevel=3)


def finish_folder(out: Path, grasps, hand, cfg: PoseConfig, meta: dict,
                  session: Session | None = None, *, figures: bool = True,
                  say=_stderr) -> dict:
    """figures/ (when figures) and, last, DIR/summary.json from DIR/results.csv; returns it."""
    rows = report.read_pose_results(out)
    if figures:
        _figures(out, rows, grasps, hand, cfg, say)
    if session is not None:
        session.rec["completed"] = True
        session.save()
    tot = study_totals(out)
    runs = json.loads((out / RUNS_FILE).read_text()) if (out / RUNS_FILE).exists() else []
    seen = [w for r in runs for w in r.get("warnings", [])]
    summary = {
        "config": {**meta["config"], "hand": meta["hand"], "grasps": meta["grasps"],
                   "object_root": meta["object_root"], "format": meta["format"]},
        "versions": versions(), "device": engines.of(cfg).device(tot["device_info"]),
        "device_info": tot["device_info"], "wall_time_s": tot["wall_time_s"],
        "wall_time_note": "seconds from the start of each session to its summary, summed "
                          "over the sessions of an interrupted and resumed run",
        "grasps_per_s": tot["rollouts_per_s"], "grasps_per_s_note": RATE_NOTE,
        "compile_time_s": tot["compile_time_s"], "sessions": tot["sessions"],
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
    out = args.out if args.out is not None else default_out()
    if not args.resume and holds_results(out):
        parser.error(f"argument --out: {out} already holds results; add --resume to continue "
                     "that run, or choose another folder")
    enable_compilation_cache()  # the sweep's: Q1's program (and MJX's rollout) compile once
    try:
        summary = evaluate_folder(args.grasps, args.hand, cfg, out,
                                  object_root=args.object_root, fmt=args.format,
                                  resume=args.resume, progress=not args.no_progress,
                                  figures=not args.no_figures, chunk_size=args.chunk_size)
    except KeyboardInterrupt:
        print(f"To finish it: {poses_cli.resume_command(argv, out)}", file=sys.stderr)
        return 130
    except (ValueError, FileExistsError) as e:  # mjxgrasp.errors are ValueErrors
        print(f"{parser.prog}: error: {e}", file=sys.stderr)
        return 2
    print(report.format_pose_summary(summary))
    rate = summary["grasps_per_s"]
    print(f"\n{summary['n']} grasps in {summary['wall_time_s']:.1f} s (JAX compile "
          f"{summary['compile_time_s']:.1f} s; {rate or float('nan'):.2f} grasps/s) on "
          f"{summary['device']}; results in {out}{os.sep}")
    return 0
