"""python -m mjxgrasp.sweep: run a grasp study over object sizes and seeds into a results folder.

    python -m mjxgrasp.sweep                               # quick preset, a few minutes on a CPU
    python -m mjxgrasp.sweep --preset paper --out results/table1
    python -m mjxgrasp.sweep --sizes grid:x=0.04:0.10:4 --seeds 50 --batch-size 64
    python -m mjxgrasp.sweep --out results/table1 --preset paper --resume   # after Ctrl-C / kill

Every (object size, seed) pair is one rollout of evaluate_grasp. The pairs are run in batches of
--batch-size worlds (the last batch is padded; padded rows are not saved) and each finished batch
is saved at once as its own chunk (mjxgrasp.results.ResultsWriter), so an interrupted study loses at
most the batch in flight; --resume runs only the missing pairs. At the end the folder holds
results.csv, summary.json, table1.md and figures/*.png (shared/CONTRACT.md, "Command line").

Each batch is split over the process's local devices (mjxgrasp.sharding). Several processes
(hosts) run one study when jax.distributed is started (--coordinator/--num-processes/--process-id,
$JAX_COORDINATOR_ADDRESS/$JAX_NUM_PROCESSES/$JAX_PROCESS_ID, or a SLURM/Open MPI launch; see
mjxgrasp.multihost): process K runs its slice of the pairs into DIR/parts/process_K and process 0
merges the parts into DIR once all are done; `--merge DIR` redoes that merge alone.

Library use: `run_study(sizes, seeds, cfg, out, batch_size, resume)` is the loop the CLI runs; the
experiments/ scripts build on it. `merge_study(out)` is --merge.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import datetime
import functools
import importlib.metadata
import json
import math
import os
import shlex
import signal
import sys
import textwrap
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from mjxgrasp.config import IMPLS, PROTOCOLS, GraspConfig
from mjxgrasp.constants import CRACKER_BOX_SIZE, SIZE_MAX, SIZE_MIN
from mjxgrasp.failures import FAILURE_CAUSES

AXES = ("x", "y", "z")
RUNS_FILE = "sweep_runs.json"  # per-session timing of a results folder (summed over resumes)
RATE_NOTE = ("simulation only: saved rollouts (padding excluded) / seconds spent in evaluate_grasp "
             "calls minus the JAX tracing, lowering and compilation inside them (jax.monitoring "
             "compile events); excludes compilation, file I/O and figures")

# Studies by name. sizes: a --sizes text (list of X,Y,Z and/or grid specs); seeds: per size;
# batch_size: worlds per evaluate_grasp call (one fixed shape, so one compilation per run).
PRESETS = {
    "quick": dict(
        sizes="0.05,0.158,0.21 0.06,0.158,0.21 0.07,0.158,0.21", seeds=4, protocol="lift",
        batch_size=12, trajectory=True,
        about="cracker box (x = 60 mm) and x = 50, 70 mm; 4 seeds each (12 rollouts, one "
              "batch); protocol lift, trajectories on; ~3-4 min on a 2-core CPU, most of it "
              "the one jit compile"),
    "paper": dict(
        sizes="0.06,0.158,0.21", seeds=1000, protocol="paper", batch_size=250, trajectory=True,
        about="Table I: YCB cracker box, 1000 seeds, the paper's protocol (object on the table), "
              "fingertip trajectories recorded; a GPU run (CPU: ~30-45 min at ~0.5 rollouts/s)"),
    "robustness": dict(
        sizes="grid:x=0.03:0.12:10,y=0.098:0.218:5,z=0.21", seeds=200, protocol="lift",
        batch_size=1000, trajectory=False,
        about="object sizes around the cracker box: x 30-120 mm (10 values) by y 98-218 mm "
              "(5 values, 158 included), z 210 mm; 200 seeds each (10000 rollouts); for a GPU"),
}


# ----------------------------------------------------------------------------- parsing
def _float(text: str, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise ValueError(f"{what}: {text!r} is not a number") from None
    if not math.isfinite(v):
        raise ValueError(f"{what}: {text!r} is not finite")
    return v


def _check_extent(v: float, what: str) -> float:
    if not SIZE_MIN <= v <= SIZE_MAX:
        raise ValueError(f"{what}: {v:g} m is outside the supported range [{SIZE_MIN}, {SIZE_MAX}] m "
                         "(sizes are full extents in metres)")
    return v


def parse_grid(spec: str) -> np.ndarray:
    """Sizes (N, 3) m of a grid spec `grid:AXIS=VALUES,AXIS=VALUES,...`.

    AXIS is x, y or z; VALUES is `START:STOP:N` (N evenly spaced values, both ends included),
    a single value `V`, or a list `V1/V2/...`. Axes not named keep the cracker box's extent
    (0.060, 0.158, 0.210 m). The product is ordered x-major (x slowest, then y, then z).
    """
    if not spec.startswith("grid:"):
        raise ValueError(f"grid spec must start with 'grid:', got {spec!r}")
    body = spec[len("grid:"):]
    if not body.strip():
        raise ValueError("grid spec names no axis; e.g. grid:x=0.04:0.10:4")
    values = {a: [float(v)] for a, v in zip(AXES, CRACKER_BOX_SIZE)}
    seen = set()
    for part in body.split(","):
        axis, eq, rhs = part.strip().partition("=")
        axis = axis.strip().lower()
        if not eq or axis not in AXES:
            raise ValueError(f"grid spec {spec!r}: {part!r} is not AXIS=VALUES with AXIS x, y or z")
        if axis in seen:
            raise ValueError(f"grid spec {spec!r}: axis {axis} given twice")
        seen.add(axis)
        what = f"grid axis {axis}"
        if ":" in rhs:
            fields = rhs.split(":")
            if len(fields) != 3:
                raise ValueError(f"{what}: {rhs!r} is not START:STOP:N")
            start, stop = _float(fields[0], what), _float(fields[1], what)
            try:
                n = int(fields[2])
            except ValueError:
                raise ValueError(f"{what}: count {fields[2]!r} in {rhs!r} is not an integer") from None
            if n < 1:
                raise ValueError(f"{what}: count must be >= 1, got {n}")
            if n > 1000:
                raise ValueError(f"{what}: count must be <= 1000, got {n}")
            if n == 1 and start != stop:
                raise ValueError(f"{what}: START:STOP:1 needs START == STOP, got {rhs!r}")
            vals = np.linspace(start, stop, n).tolist()
        else:
            vals = [_float(v, what) for v in rhs.split("/")]
        values[axis] = [_check_extent(round(v, 9), what) for v in vals]
    grid = np.array(np.meshgrid(values["x"], values["y"], values["z"], indexing="ij"))
    return grid.reshape(3, -1).T.astype(np.float64)


def parse_size(text: str) -> np.ndarray:
    """One size `X,Y,Z` (full extents, m) as a (3,) float64 array."""
    parts = text.split(",")
    if len(parts) != 3:
        raise ValueError(f"size {text!r} is not X,Y,Z (three numbers in metres, comma separated)")
    return np.array([_check_extent(_float(p, f"size {text!r}"), f"size {text!r} ({a})")
                     for p, a in zip(parts, AXES)], dtype=np.float64)


def _unique_rows(rows) -> np.ndarray:
    """Sizes with duplicates (to 1e-9 m) dropped, first occurrence kept, as (N, 3) float64."""
    out, seen = [], set()
    for r in rows:
        key = tuple(np.round(np.asarray(r, dtype=np.float64), 9))
        if key not in seen:
            seen.add(key)
            out.append(key)
    if not out:
        raise ValueError("no object size given")
    return np.array(out, dtype=np.float64).reshape(-1, 3)


def parse_size_token(token: str) -> np.ndarray:
    """Sizes (N, 3) m of one token: `X,Y,Z`, a grid spec (parse_grid) or `cracker`."""
    token = token.strip()
    if token.startswith("grid:"):
        return parse_grid(token)
    if token.lower() == "cracker":
        return np.array([CRACKER_BOX_SIZE], dtype=np.float64)
    return parse_size(token)[None]


def parse_sizes(tokens: str | Sequence[str]) -> np.ndarray:
    """Sizes (N, 3) m from tokens, each `X,Y,Z`, a grid spec (parse_grid) or `cracker`; a string
    is split on whitespace. Duplicates (to 1e-9 m) are dropped, first occurrence kept."""
    if isinstance(tokens, str):
        tokens = tokens.split()
    return _unique_rows([r for t in tokens if t.strip() for r in parse_size_token(t)])


def _arg(parse, name: str):
    """argparse type= wrapper: turns ValueError into an argparse error for that option."""
    def f(text):
        try:
            return parse(text)
        except ValueError as e:
            raise argparse.ArgumentTypeError(str(e)) from None
    f.__name__ = name
    return f


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise ValueError(f"{text!r} is not an integer") from None
    if v < 1:
        raise ValueError(f"must be >= 1, got {v}")
    return v


def _nonneg_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise ValueError(f"{text!r} is not an integer") from None
    if v < 0:
        raise ValueError(f"{text!r} must be >= 0")
    return v


def _seed_start(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise ValueError(f"{text!r} is not an integer") from None
    if not 0 <= v < 2**31:
        raise ValueError(f"must be in [0, 2**31), got {v}")
    return v


def _nonneg_float(text: str) -> float:
    v = _float(text, "value")
    if v < 0:
        raise ValueError(f"must be >= 0, got {v:g}")
    return v


def _positive_float(text: str) -> float:
    v = _float(text, "value")
    if v <= 0:
        raise ValueError(f"must be > 0, got {v:g}")
    return v


# ----------------------------------------------------------------------------- environment
def versions() -> dict[str, str]:
    """Installed versions of mjxgrasp, mujoco, mujoco-mjx, jax, jaxlib, numpy and Python."""
    out = {}
    for pkg in ("mjxgrasp", "mujoco", "mujoco-mjx", "jax", "jaxlib", "numpy"):
        try:
            out[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            out[pkg] = None
    out["python"] = sys.version.split()[0]
    return out


def device_info() -> dict:
    """The JAX devices the study runs on: device_kind, platform, count (over all processes),
    local_count (this process's, the batch is split over them) and processes."""
    import jax

    d = jax.devices()[0]
    return {"device_kind": d.device_kind, "platform": d.platform, "count": jax.device_count(),
            "local_count": jax.local_device_count(), "processes": jax.process_count()}


def default_out_dir(root="results") -> Path:
    """results/<YYYYmmdd-HHMMSS> (with a suffix if that folder exists)."""
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    path, i = Path(root) / stamp, 1
    while path.exists():
        path, i = Path(root) / f"{stamp}-{i}", i + 1
    return path


# ----------------------------------------------------------------------------- the study loop
def study_pairs(sizes, seeds) -> tuple[np.ndarray, np.ndarray]:
    """Every (size, seed) pair, size-major: sizes (P, 3) float64 m and seeds (P,) int64."""
    sizes = np.asarray(sizes, dtype=np.float64).reshape(-1, 3)
    seeds = np.asarray(seeds, dtype=np.int64).reshape(-1)
    return np.repeat(sizes, len(seeds), axis=0), np.tile(seeds, len(sizes))


def _seed_array(seeds) -> np.ndarray:
    if isinstance(seeds, (int, np.integer)) and not isinstance(seeds, bool):
        if seeds < 1:
            raise ValueError(f"seeds: need at least one seed, got {seeds}")
        return np.arange(int(seeds), dtype=np.int64)
    a = np.asarray(seeds)
    if a.ndim != 1 or a.size == 0 or a.dtype.kind not in "iu":
        raise ValueError("seeds must be a positive int or a 1-D array of integers")
    if len(np.unique(a)) != a.size:
        raise ValueError("seeds must not repeat")
    return a.astype(np.int64)


def _load_runs(out: Path) -> list[dict]:
    try:
        return json.loads((out / RUNS_FILE).read_text())
    except (FileNotFoundError, ValueError):
        return []


class _CompileClock:
    """Seconds JAX spends tracing, lowering and compiling while active: the union of the spans of
    its /jax/core/compile/ monitoring events (nested traces counted once)."""

    def __init__(self):
        self.spans: list[tuple[float, float]] = []

    def _listener(self, event, duration, **_):
        if event.startswith("/jax/core/compile/"):
            end = time.perf_counter()
            self.spans.append((end - duration, end))

    def __enter__(self):
        import jax.monitoring

        self.spans = []
        jax.monitoring.register_event_duration_secs_listener(self._listener)
        return self

    def __exit__(self, *exc):
        import jax.monitoring

        jax.monitoring.unregister_event_duration_listener(self._listener)

    def seconds(self) -> float:
        total, reach = 0.0, -math.inf
        for a, b in sorted(self.spans):
            if b > reach:
                total += b - max(a, reach)
                reach = b
        return total


class _Session:
    """Timing of one invocation of run_study, appended to DIR/sweep_runs.json after each chunk
    (DIR is the process's part folder in a multi-process study)."""

    def __init__(self, out: Path, batch_size: int):
        self.out = out
        self.previous = _load_runs(out)
        self.t0 = time.perf_counter()
        self.rec = {"started": datetime.datetime.now().isoformat(timespec="seconds"),
                    "wall_time_s": 0.0, "first_call_s": None, "compile_time_s": 0.0,
                    "sim_time_s": 0.0, "sim_rollouts": 0, "completed": False,
                    "batch_size": batch_size, "device_info": device_info()}

    def save(self) -> None:
        from mjxgrasp.atomic import write_json

        self.rec["wall_time_s"] = time.perf_counter() - self.t0
        write_json(self.out / RUNS_FILE, self.previous + [self.rec])


def _sum_runs(runs: list[dict]) -> dict:
    return {k: sum(r.get(src, 0.0) for r in runs)
            for k, src in (("wall_time_s", "wall_time_s"), ("compile_time_s", "compile_time_s"),
                           ("simulation_time_s", "sim_time_s"), ("timed_rollouts", "sim_rollouts"))}


def study_totals(out: Path) -> dict:
    """Timing of a results folder over all its sessions: those of DIR in sequence, plus those of
    the processes' parts (DIR/parts/process_K), which ran side by side (the slowest counts).
    rollouts_per_s is then the aggregate rate of all processes."""
    from mjxgrasp.results import chunk_dirs

    top = _load_runs(out)
    parts = [_load_runs(d.parent) for d in chunk_dirs(out) if d.parent != out]
    sums = [_sum_runs(top), *(_sum_runs(p) for p in parts)]
    tot = {k: sums[0][k] + max((s[k] for s in sums[1:]), default=0.0)
           for k in ("wall_time_s", "compile_time_s", "simulation_time_s")}
    n = sum(s["timed_rollouts"] for s in sums)
    sim_t = tot["simulation_time_s"]
    runs = top + [r for p in parts for r in p]
    return {**tot, "timed_rollouts": n, "rollouts_per_s": n / sim_t if sim_t > 0 else float("nan"),
            "sessions": len(runs), "processes": max(len(parts), 1),
            "device_info": next((r["device_info"] for r in reversed(runs) if "device_info" in r),
                                None),
            "batch_size": next((r["batch_size"] for r in reversed(runs) if "batch_size" in r),
                               None)}


@functools.lru_cache(maxsize=1)
def default_scene():
    """load_scene() once per process: a Scene keys evaluate_grasp's compile cache by identity, so
    reusing it lets every study of this process share one compilation per config and batch size."""
    from mjxgrasp.scene import load_scene

    return load_scene()


def _evaluate(scene, sizes, seeds, cfg) -> dict:
    from mjxgrasp.evaluate import evaluate_grasp

    res = evaluate_grasp(scene, sizes, seeds, cfg)
    return res.to_numpy()  # blocks until the batch is done


def run_study(sizes, seeds, cfg: GraspConfig, out, batch_size: int, resume: bool = False,
              progress: bool = True, *, scene=None, max_chunks: int | None = None,
              extra_meta: dict | None = None, quiet: bool = False, render: bool = True) -> dict:
    """Simulate every (size, seed) pair and write a complete results folder; return summary.json's dict.

    sizes: (S, 3) full box extents, m (duplicates dropped). seeds: an int N (seeds 0..N-1) or a 1-D integer array; each
    size gets every seed. cfg: GraspConfig. out: results folder. batch_size: worlds per
    evaluate_grasp call (all calls share this shape, so one compilation). resume: pick up the chunks
    already in `out` and run only missing pairs (settings must match). progress: tqdm bar on stderr.
    scene: from load_scene() (default_scene() if None). max_chunks: stop (as on Ctrl-C, raising
    KeyboardInterrupt) after saving that many chunks in this call, for tests. extra_meta: more
    JSON-able settings stored in the resume fingerprint. quiet: no messages on stderr. render:
    phase strips of one successful and one failed rollout per size (figures/phases_*.png,
    mjxgrasp.render.render_study); without OpenGL they are skipped with a warning.

    KeyboardInterrupt (Ctrl-C, or SIGTERM under main()) leaves every saved chunk in place, prints
    how many rollouts are saved, and propagates; run again with resume=True to finish.
    """
    from mjxgrasp.multihost import (
        DONE_TIMEOUT_S, START_TIMEOUT_S, barrier, process_info, process_slice,
    )
    from mjxgrasp.results import (
        ResultsWriter, check_meta, has_chunks, pair_keys, part_dir, saved_meta, saved_pairs,
    )

    if not isinstance(cfg, GraspConfig):
        raise ValueError(f"cfg must be a GraspConfig, got {type(cfg).__name__}")
    if isinstance(batch_size, bool) or not isinstance(batch_size, (int, np.integer)) or batch_size < 1:
        raise ValueError(f"batch_size must be a positive integer, got {batch_size!r}")
    sizes = np.asarray(sizes, dtype=np.float64).reshape(-1, 3)
    if sizes.shape[0] == 0:
        raise ValueError("sizes: need at least one object size")
    for r in sizes:
        for v, a in zip(r, AXES):
            _check_extent(float(v), f"sizes ({a})")
    sizes = _unique_rows(sizes)
    seeds = _seed_array(seeds)
    if np.any(seeds < 0) or np.any(seeds >= 2**31):
        raise ValueError("seeds must be integers in [0, 2**31)")
    if cfg.impl == "warp":  # fail before anything is written
        try:
            import mujoco_warp  # noqa: F401
        except Exception:
            raise ValueError("impl='warp' needs an NVIDIA GPU and the gpu extra "
                             "(pip install -e '.[gpu]'); use impl='jax'") from None
    batch_size = int(batch_size)
    out = Path(out)
    say = (lambda *a: None) if quiet else (lambda *a: print(*a, file=sys.stderr, flush=True))

    all_sizes, all_seeds = study_pairs(sizes, seeds)
    contiguous = np.array_equal(seeds, np.arange(seeds[0], seeds[0] + len(seeds)))
    meta = {"config": dataclasses.asdict(cfg), "sizes": np.round(sizes, 9).tolist(),
            "seeds": {"first": int(seeds[0]), "n": int(len(seeds))} if contiguous
            else seeds.tolist()}
    if extra_meta:
        meta.update(extra_meta)
    # Several processes: each runs its slice of the pairs into DIR/parts/process_K; all of them
    # check the folder before any writes (the start barrier), process 0 merges after the last.
    index, count = process_info()
    part = out if count == 1 else part_dir(out, index)
    if not resume and has_chunks(out):
        raise FileExistsError(f"{out} already holds result chunks; resume them (--resume) or "
                              "choose another output folder")
    for path, _ in saved_meta(out):
        check_meta(path, meta, out)
    done = saved_pairs(out)
    barrier(_barrier_name("start", out), START_TIMEOUT_S)
    had_meta = (part / "chunks" / "meta.json").exists()
    writer = ResultsWriter(part, resume=resume or count > 1, meta=meta)
    mine = np.arange(len(all_seeds))[process_slice(len(all_seeds), index, count)]
    todo = mine[np.array([k not in done for k in pair_keys(all_sizes[mine], all_seeds[mine])],
                         dtype=bool)]
    n_total, n_skip = len(mine), len(mine) - len(todo)
    who = f"process {index} of {count}: " if count > 1 else ""
    if resume and n_skip:
        say(f"mjxgrasp.sweep: {who}resuming {out}: {n_skip} of {n_total} rollouts already saved, "
            f"{len(todo)} to run")

    if scene is None:
        scene = default_scene()
    session = _Session(part, batch_size)
    batches = [todo[i:i + batch_size] for i in range(0, len(todo), batch_size)]
    bar = None
    if progress:
        from tqdm import tqdm

        # Rate and ETA from the simulation time only (tqdm's own would count the compile).
        bar = tqdm(total=n_total, initial=n_skip, unit="rollout", file=sys.stderr,
                   dynamic_ncols=True, desc=f"{who}rollouts",
                   bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} "
                              "[{elapsed}{postfix}]")
        bar.set_postfix_str("first batch: jit compile, minutes on a CPU" if batches else "done")
    chunks = 0
    try:
        for bi, idx in enumerate(batches):
            pad = batch_size - len(idx)
            take = np.concatenate([idx, np.full(pad, idx[-1])]) if pad else idx
            mask = np.arange(batch_size) < len(idx)
            b_sizes, b_seeds = all_sizes[take], all_seeds[take]
            t = time.perf_counter()
            with _CompileClock() as clock:
                result = _evaluate(scene, b_sizes, b_seeds, cfg)
            dt, dc = time.perf_counter() - t, clock.seconds()
            writer.write_chunk(result, b_sizes, b_seeds, mask=mask)
            rec = session.rec
            if rec["first_call_s"] is None:
                rec["first_call_s"] = dt
            rec["compile_time_s"] += dc
            rec["sim_time_s"] += max(dt - dc, 0.0)
            rec["sim_rollouts"] += len(idx)
            session.save()
            chunks += 1
            if bar is not None:
                rate = rec["sim_rollouts"] / rec["sim_time_s"] if rec["sim_time_s"] > 0 else 0.0
                left = n_total - n_skip - rec["sim_rollouts"]
                eta = tqdm.format_interval(left / rate) if rate > 0 else "?"
                bar.set_postfix_str(f"{rate:.2f} rollouts/s, ETA {eta}", refresh=False)
                bar.update(len(idx))
            if max_chunks is not None and chunks >= max_chunks and bi + 1 < len(batches):
                raise KeyboardInterrupt(f"stopped after {chunks} chunk(s) (max_chunks)")
    except KeyboardInterrupt:
        if bar is not None:
            bar.close()
        session.save()
        say(f"\nmjxgrasp.sweep: {who}interrupted; {n_skip + session.rec['sim_rollouts']} of "
            f"{n_total} rollouts are saved under {out}. Run the same study again with resume "
            f"(--resume --out {out}) to run only the missing ones.")
        raise
    except BaseException:
        if bar is not None:
            bar.close()
        if not had_meta and writer.n_done == 0:  # nothing saved: leave no settings fingerprint
            (part / "chunks" / "meta.json").unlink(missing_ok=True)
        raise
    if bar is not None:
        bar.close()
    if count == 1:
        return _finish(out, cfg, sizes, meta, extra_meta, session, render=render, scene=scene,
                       say=say)
    session.rec["completed"] = True
    session.save()
    barrier(_barrier_name("done", out), DONE_TIMEOUT_S)
    summary = (_finish(out, cfg, sizes, meta, extra_meta, render=render, scene=scene, say=say)
               if index == 0 else None)
    barrier(_barrier_name("merged", out), DONE_TIMEOUT_S)  # the others end once the folder is whole
    if summary is None:
        summary = json.loads((out / "summary.json").read_text())
    return summary


def _barrier_name(stage: str, out: Path) -> str:
    _BARRIERS[stage] = _BARRIERS.get(stage, 0) + 1  # a barrier name serves once
    return f"mjxgrasp.sweep:{stage}:{_BARRIERS[stage]}:{out.name}"


_BARRIERS: dict[str, int] = {}


def _finish(out: Path, cfg: GraspConfig, sizes: np.ndarray, meta: dict,
            extra_meta: dict | None, session: _Session | None = None, *, render: bool = False,
            scene=None, say=print) -> dict:
    """Merge the saved chunks of DIR (and its parts) into results.csv, trajectories.npz,
    table1.md, figures/ (with the phase pictures if render) and, last, summary.json; return
    the summary."""
    from mjxgrasp.plots import make_all
    from mjxgrasp.report import summarize, write_table1
    from mjxgrasp.results import merge_results, read_results, write_json

    merge_results(out)
    rows = read_results(out)
    write_table1(out / "table1.md", rows, cfg.protocol)
    make_all(out)
    if render:
        _render_pictures(out, rows, cfg, scene, say)
    if session is not None:
        session.rec["completed"] = True
        session.save()
    tot = study_totals(out)
    dev = tot["device_info"] or device_info()
    n_seeds = meta["seeds"]["n"] if isinstance(meta["seeds"], dict) else len(meta["seeds"])
    summary = summarize(rows, cfg, versions(), f"{dev['device_kind']} ({dev['platform']})",
                        tot["wall_time_s"], tot["rollouts_per_s"],
                        failure_names=FAILURE_CAUSES)
    summary.update(
        device_info=dev,
        rollouts_per_s_note=RATE_NOTE,
        wall_time_note="seconds from the start of run_study to the last figure, summed over "
                       "the sessions of an interrupted and resumed study (processes that ran "
                       "side by side: the slowest)",
        compile_time_s=tot["compile_time_s"],
        compile_time_note="seconds of JAX tracing, lowering and compilation inside the "
                          "evaluate_grasp calls, summed over sessions",
        simulation_time_s=tot["simulation_time_s"],
        sessions=tot["sessions"],
        processes=tot["processes"],
        study={"sizes": np.round(sizes, 9).tolist(), "seeds": meta["seeds"],
               "n_pairs": len(sizes) * n_seeds, "batch_size": tot["batch_size"],
               "protocol": cfg.protocol, **(extra_meta or {})},
    )
    write_json(out / "summary.json", summary)  # last: its presence marks a finished study
    return summary


def merge_study(out) -> dict:
    """Write the results folder DIR from its saved chunks (DIR/chunks and every process's part,
    DIR/parts/process_K): results.csv, trajectories.npz, table1.md, figures/, summary.json, the
    same as one process running the whole study would. The study's settings come from the saved
    meta.json files; ValueError if they disagree or a rollout of the study is missing."""
    from mjxgrasp.results import pair_keys, saved_meta, saved_pairs

    out = Path(out)
    metas = saved_meta(out)
    if not metas:
        raise ValueError(f"{out} holds no saved study (no chunks/meta.json in it or its parts)")
    meta = metas[0][1]
    for path, other in metas[1:]:
        if other != meta:
            raise ValueError(f"{path} records other settings than {metas[0][0]}")
    cfg = GraspConfig(**meta["config"])
    sizes = np.asarray(meta["sizes"], dtype=np.float64).reshape(-1, 3)
    s = meta["seeds"]
    seeds = np.arange(s["first"], s["first"] + s["n"]) if isinstance(s, dict) else np.asarray(s)
    missing = set(pair_keys(*study_pairs(sizes, seeds))) - saved_pairs(out)
    if missing:
        raise ValueError(f"{out}: {len(missing)} of {len(sizes) * len(seeds)} rollouts are not "
                         f"saved yet; run the study again with --resume --out {out}")
    extra = {k: v for k, v in meta.items() if k not in ("config", "sizes", "seeds")}
    return _finish(out, cfg, sizes, meta, extra or None)


def _render_pictures(out: Path, rows: dict, cfg: GraspConfig, scene, say=print) -> None:
    """figures/phases_*.png; a failure (no OpenGL, above all) warns instead of ending the study."""
    import warnings

    try:
        from mjxgrasp.render import render_study

        say("mjxgrasp.sweep: phase pictures (the recording for the replay compiles once: "
            "minutes on a CPU the first time; --no-render skips them)")
        t = time.perf_counter()
        n = len(render_study(out, rows, cfg, scene))
        say(f"mjxgrasp.sweep: {n} phase strips in {out / 'figures'} "
            f"({time.perf_counter() - t:.1f} s: MJX recording, MuJoCo C replay, rendering)")
    except Exception as e:  # pictures are an extra: the results folder is complete without them
        warnings.warn(f"mjxgrasp.sweep: no phase pictures ({type(e).__name__}: {e})",
                      RuntimeWarning, stacklevel=2)


# ----------------------------------------------------------------------------- command line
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
extent must lie in [%g, %g] m. Default: the preset's.""" % (SIZE_MIN, SIZE_MAX)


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
    p.add_argument("--sizes", nargs="+", metavar="SIZE", type=_arg(parse_size_token, "size spec"),
                   help=HELP_SIZES)
    p.add_argument("--seeds", type=_arg(_positive_int, "count"), metavar="N",
                   help="rollouts per object size; seeds FIRST..FIRST+N-1 (default: the preset's)")
    p.add_argument("--first-seed", type=_arg(_seed_start, "seed"), default=0, metavar="FIRST",
                   help="first seed (default 0); a seed fixes every random draw of a rollout")
    p.add_argument("--protocol", choices=PROTOCOLS,
                   help="success verdict: 'lift' (object lifted off the table and held through "
                        "the perturbation) or 'paper' (the paper's Algorithms 1 and 2 with the "
                        "object on the table) (default: the preset's)")
    p.add_argument("--impl", choices=IMPLS, default="jax",
                   help="MJX backend: 'jax' (CPU or GPU) or 'warp' (NVIDIA GPU) (default jax)")
    p.add_argument("--batch-size", type=_arg(_positive_int, "count"), metavar="B",
                   help="worlds simulated per call; the study is split into batches of B (the last "
                        "one padded) and each finished batch is saved at once. Bigger is faster "
                        "on a GPU; memory grows with B (default: the preset's)")
    p.add_argument("--out", type=Path, metavar="DIR",
                   help="results folder (default: results/<timestamp>); it must not hold result "
                        "chunks already unless --resume")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted study in --out DIR: run only the (size, seed) "
                        "pairs not saved yet; the study's settings must be the same")
    p.add_argument("--friction", type=_arg(_nonneg_float, "friction"), metavar="MU",
                   help="sliding friction of hand and object geoms (default 1.0, the paper's)")
    p.add_argument("--mass", type=_arg(_positive_float, "mass"), metavar="KG",
                   help="object mass in kg, the same for every size (default 0.411, the cracker box)")
    p.add_argument("--trajectory", action=argparse.BooleanOptionalAction, default=None,
                   help="record fingertip trajectories (trajectories.npz, figures/trajectories.png; "
                        "~14 kB per rollout). Default: on for quick and paper, off for robustness")
    p.add_argument("--force-test", action=argparse.BooleanOptionalAction, default=True,
                   help="after the protocol, ramp a force along +-x, +-y, +-z until the object "
                        "slips (force_margin_* columns, wrench_test_passed); --no-force-test "
                        "skips it (about half the simulation time)")
    p.add_argument("--crosscheck", type=_arg(_nonneg_int, "count"), default=0, metavar="N",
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
    g.add_argument("--num-processes", type=_arg(_positive_int, "count"), metavar="N",
                   help="number of processes in the study")
    g.add_argument("--process-id", type=_arg(_seed_start, "index"), metavar="K",
                   help="this process's index, 0..N-1")
    g.add_argument("--merge", type=Path, metavar="DIR",
                   help="only merge the saved parts of the study in DIR into its results "
                        "(results.csv, summary.json, table1.md, figures/); runs nothing")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--no-render", action="store_true",
                   help="no phase pictures (figures/phases_*.png: one successful and one failed "
                        "rollout per size, replayed in MuJoCo C and rendered headless)")
    p.add_argument("--max-chunks", type=_arg(_positive_int, "count"), help=argparse.SUPPRESS)
    return p


def resolve(args: argparse.Namespace) -> dict:
    """The study an argparse namespace asks for: sizes, seeds, cfg, batch_size, out."""
    preset = PRESETS[args.preset]
    if args.sizes is not None:
        sizes = _unique_rows([r for block in args.sizes for r in block])
    else:
        sizes = parse_sizes(preset["sizes"])
    n_seeds = args.seeds if args.seeds is not None else preset["seeds"]
    if args.first_seed + n_seeds > 2**31:
        raise ValueError("--first-seed + --seeds must be <= 2**31")
    seeds = np.arange(args.first_seed, args.first_seed + n_seeds, dtype=np.int64)
    cfg = GraspConfig(
        protocol=args.protocol or preset["protocol"], impl=args.impl,
        record_trajectory=preset["trajectory"] if args.trajectory is None else args.trajectory)
    cfg = cfg.replace(force_test=args.force_test)
    if args.friction is not None:
        cfg = cfg.replace(friction=args.friction)
    if args.mass is not None:
        cfg = cfg.replace(object_mass=args.mass)
    return dict(sizes=sizes, seeds=seeds, cfg=cfg,
                batch_size=args.batch_size or preset["batch_size"],
                out=args.out if args.out is not None else default_out_dir())


def _resume_command(argv: Sequence[str], out: Path) -> str:
    args, skip = [], False
    for a in argv:
        if skip:
            skip = False
            continue
        if a == "--out":
            skip = True
            continue
        if a.startswith("--out=") or a == "--resume" or a.startswith("--max-chunks"):
            if a == "--max-chunks":
                skip = True
            continue
        args.append(a)
    return shlex.join(["python", "-m", "mjxgrasp.sweep", *args, "--out", str(out), "--resume"])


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


def _enable_compilation_cache() -> None:
    """Keep compiled rollouts on disk so that the next run skips the minutes-long jit compile.

    The folder is $JAX_COMPILATION_CACHE_DIR if set, else ~/.cache/mjxgrasp/jax;
    MJXGRASP_NO_COMPILE_CACHE=1 turns this off.
    """
    if os.environ.get("MJXGRASP_NO_COMPILE_CACHE") == "1":
        return
    import jax

    path = os.environ.get("JAX_COMPILATION_CACHE_DIR") or str(
        Path.home() / ".cache" / "mjxgrasp" / "jax")
    try:
        Path(path).mkdir(parents=True, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", path)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 2.0)
    except (OSError, AttributeError) as e:  # a read-only home, an older jax: run uncached
        print(f"mjxgrasp.sweep: compilation cache off ({e})", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of python -m mjxgrasp.sweep; returns the exit status (130 when interrupted)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.merge is not None:
        return _merge_main(parser, args.merge)
    if args.resume and args.out is None:
        parser.error("--resume needs --out DIR (the folder of the study to continue)")
    if args.impl == "warp":
        try:
            import mujoco_warp  # noqa: F401
        except Exception:
            parser.error("argument --impl: 'warp' needs an NVIDIA GPU and the gpu extra "
                         "(pip install -e '.[gpu]'); use --impl jax")
    try:
        study = resolve(args)
    except ValueError as e:
        parser.error(str(e))
    from mjxgrasp import multihost
    from mjxgrasp.results import has_chunks

    out = Path(study["out"])
    if not args.resume and has_chunks(out):
        parser.error(f"argument --out: {out} already holds results; add --resume to continue "
                     "that study, or choose another folder")
    cfg = study["cfg"]
    _enable_compilation_cache()
    try:
        index, count = multihost.initialize(args.coordinator, args.num_processes, args.process_id)
    except ValueError as e:
        parser.error(f"several processes: {e}")
    if count > 1 and args.out is None:
        parser.error("--out DIR is required with several processes (they share one folder)")
    who = f" (process {index} of {count})" if count > 1 else ""
    print(f"mjxgrasp.sweep{who}: {len(study['sizes'])} size(s) x {len(study['seeds'])} seed(s) = "
          f"{len(study['sizes']) * len(study['seeds'])} rollouts, protocol {cfg.protocol}, "
          f"batch {study['batch_size']}, into {out}", file=sys.stderr, flush=True)
    try:
        with sigterm_as_interrupt():
            summary = run_study(study["sizes"], study["seeds"], cfg, out, study["batch_size"],
                                resume=args.resume, progress=not args.no_progress,
                                max_chunks=args.max_chunks, render=not args.no_render)
    except KeyboardInterrupt:
        print(f"To finish it: {_resume_command(argv, out)}", file=sys.stderr)
        return 130
    except (ValueError, FileExistsError) as e:
        print(f"{parser.prog}: error: {e}", file=sys.stderr)
        return 2
    # Only here: on an error, shutting down would wait for the others first (and hide the
    # traceback); exiting lets the coordination service tell them that this process is gone.
    multihost.shutdown()
    if index != 0:
        return 0  # process 0 prints the summary of the merged study
    if args.crosscheck:
        summary = _crosscheck(study, summary, out, args.crosscheck)
    return _print_summary(summary, out)


def _merge_main(parser: argparse.ArgumentParser, out: Path) -> int:
    try:
        summary = merge_study(out)
    except (ValueError, FileNotFoundError) as e:
        print(f"{parser.prog}: error: {e}", file=sys.stderr)
        return 2
    return _print_summary(summary, out)


def _print_summary(summary: dict, out: Path) -> int:
    from mjxgrasp.report import format_summary

    print(format_summary(summary))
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
    from mjxgrasp.crosscheck import crosscheck
    from mjxgrasp.results import write_json

    sizes, seeds = crosscheck_pairs(study["sizes"], study["seeds"], n)
    cc = crosscheck(default_scene(), sizes, seeds, study["cfg"]).summary()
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
