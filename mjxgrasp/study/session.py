"""What a study records of itself: versions, devices, its (size, seed) pairs, the output folder,
the timing of each session (sweep_runs.json), summed over resumes and processes; and the study
loop both CLIs run (run_batches: progress bar, timing, interrupt)."""

from __future__ import annotations

import contextlib
import datetime
import importlib.metadata
import json
import math
import os
import shlex
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from mjxgrasp.errors import InputError


RUNS_FILE = "sweep_runs.json"  # per-session timing of a results folder (summed over resumes)


WALL_NOTE = ("seconds from the start of each session to its summary.json, summed over the "
             "sessions of an interrupted and resumed study (processes that ran side by side: "
             "the slowest)")


def resume_command(module: str, argv, out, valued=("--out",), flags=("--resume",)) -> str:
    """The command line that continues a run of `python -m module argv`: argv without the
    options `valued` (with their values, "--opt V" or "--opt=V") and `flags`, then --out OUT
    --resume."""
    args, skip = [], False
    for a in argv:
        if skip:
            skip = False
        elif a in valued:
            skip = True
        elif not (a in flags or any(a.startswith(v + "=") for v in valued)):
            args.append(a)
    return shlex.join(["python", "-m", module, *args, "--out", os.fspath(out), "--resume"])


def run_guarded(prog: str, resume: str, call):
    """(None, call()); or (130, None) when interrupted, after printing `resume` (the command
    that finishes the run); or (2, None) after printing a ValueError or FileExistsError as
    prog's error (mjxgrasp.errors are ValueErrors)."""
    try:
        return None, call()
    except KeyboardInterrupt:
        print(f"To finish it: {resume}", file=sys.stderr)
        return 130, None
    except (ValueError, FileExistsError) as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return 2, None


@contextlib.contextmanager
def optional_step(what: str):
    """A block whose failure warns (RuntimeWarning "<what> (<Error>: <message>)") instead of
    ending the run: figures are an extra, and a results folder is complete without them (no
    OpenGL, above all)."""
    try:
        yield
    except Exception as e:
        warnings.warn(f"{what} ({type(e).__name__}: {e})", RuntimeWarning, stacklevel=3)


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


def default_out_dir(root="results", prefix: str = "") -> Path:
    """results/<prefix><YYYYmmdd-HHMMSS> (with a suffix if that folder exists)."""
    stamp = prefix + datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    path, i = Path(root) / stamp, 1
    while path.exists():
        path, i = Path(root) / f"{stamp}-{i}", i + 1
    return path


def study_pairs(sizes, seeds) -> tuple[np.ndarray, np.ndarray]:
    """Every (size, seed) pair, size-major: sizes (P, 3) float64 m and seeds (P,) int64."""
    sizes = np.asarray(sizes, dtype=np.float64).reshape(-1, 3)
    seeds = np.asarray(seeds, dtype=np.int64).reshape(-1)
    return np.repeat(sizes, len(seeds), axis=0), np.tile(seeds, len(sizes))


def seed_array(seeds) -> np.ndarray:
    if isinstance(seeds, (int, np.integer)) and not isinstance(seeds, bool):
        if seeds < 1:
            raise InputError(f"seeds: need at least one seed, got {seeds}")
        return np.arange(int(seeds), dtype=np.int64)
    a = np.asarray(seeds)
    if a.ndim != 1 or a.size == 0 or a.dtype.kind not in "iu":
        raise InputError("seeds must be a positive int or a 1-D array of integers")
    if len(np.unique(a)) != a.size:
        raise InputError("seeds must not repeat")
    return a.astype(np.int64)


def load_runs(out: Path) -> list[dict]:
    """DIR/sweep_runs.json: the record of each session so far ([] before the first)."""
    try:
        return json.loads((out / RUNS_FILE).read_text())
    except (FileNotFoundError, ValueError):
        return []


class CompileClock:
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


class Session:
    """Timing of one invocation of a study (the sweep's or evaluate's), appended to
    DIR/sweep_runs.json after each chunk (DIR is the process's part folder in a multi-process
    study)."""

    def __init__(self, out: Path, batch_size: int):
        self.out = out
        self.previous = load_runs(out)
        self.t0 = time.perf_counter()
        self.rec = {"started": datetime.datetime.now().isoformat(timespec="seconds"),
                    "wall_time_s": 0.0, "first_call_s": None, "compile_time_s": 0.0,
                    "sim_time_s": 0.0, "sim_rollouts": 0, "completed": False,
                    "batch_size": batch_size, "device_info": device_info()}

    def save(self) -> None:
        from mjxgrasp.atomic import write_json

        self.rec["wall_time_s"] = time.perf_counter() - self.t0
        write_json(self.out / RUNS_FILE, self.previous + [self.rec])

    def close(self) -> None:
        """Mark the session completed (its results folder is whole) and save."""
        self.rec["completed"] = True
        self.save()

    def count(self, dt: float, dc: float, n: int) -> None:
        """Add a saved batch of n rows that took dt s, dc s of them compiling, and save."""
        rec = self.rec
        if rec["first_call_s"] is None:
            rec["first_call_s"] = dt
        rec["compile_time_s"] += dc
        rec["sim_time_s"] += max(dt - dc, 0.0)
        rec["sim_rollouts"] += n
        self.save()


def _progress_bar(total: int, initial: int, unit: str, desc: str, first: str):
    """tqdm bar on stderr whose rate and ETA count the simulation time only (tqdm's own would
    count the compile); `first`: its note until the first batch is done."""
    from tqdm import tqdm  # noqa: PLC0415

    bar = tqdm(total=total, initial=initial, unit=unit, file=sys.stderr, dynamic_ncols=True,
               desc=desc, bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} "
                                     "[{elapsed}{postfix}]")
    bar.set_postfix_str(first if total > initial else "done")
    return bar


def run_batches(batches, evaluate, save, session: Session, *, done: int, total: int, out: Path,
                prog: str, unit: str, verb: str, who: str = "", progress: bool = True,
                first: str = "first batch: jit compile, minutes on a CPU", say=print,
                stop_after: int | None = None) -> None:
    """The study loop of both CLIs: per batch of row indices `idx`, result = evaluate(idx,
    advance) (timed, its JAX compilation apart: CompileClock; advance(n) moves the bar within
    the batch), then save(idx, result) (not timed); the session counts the batch and is saved.
    done, total: rows of the study saved before this session, and all of them. progress: a
    bar on stderr ("{who}{unit}s"; `first` its note until a batch is done) with the rate and
    ETA so far. stop_after: stop as on Ctrl-C after that many batches (tests).

    KeyboardInterrupt keeps every saved batch: the session is saved, `say` is told how many
    rows are saved under `out` and how to resume ("{prog}: {who}interrupted; ... to {verb}
    only the missing ones"), and the interrupt propagates."""
    bar = _progress_bar(total, done, unit, f"{who}{unit}s", first) if progress else None
    advance = (lambda n: None) if bar is None else bar.update
    try:
        for i, idx in enumerate(batches):
            t = time.perf_counter()
            with CompileClock() as clock:
                result = evaluate(idx, advance)
            dt, dc = time.perf_counter() - t, clock.seconds()
            save(idx, result)
            session.count(dt, dc, len(idx))
            if bar is not None:
                rec = session.rec
                rate = rec["sim_rollouts"] / rec["sim_time_s"] if rec["sim_time_s"] > 0 else 0.0
                left = total - done - rec["sim_rollouts"]
                eta = bar.format_interval(left / rate) if rate > 0 else "?"
                bar.set_postfix_str(f"{rate:.2f} {unit}s/s, ETA {eta}", refresh=False)
                bar.update(done + rec["sim_rollouts"] - bar.n)
            if stop_after is not None and i + 1 >= stop_after and i + 1 < len(batches):
                raise KeyboardInterrupt(f"stopped after {i + 1} chunk(s) (max_chunks)")
    except KeyboardInterrupt:
        if bar is not None:
            bar.close()  # before the message (closing twice is a no-op)
        session.save()
        say(f"\n{prog}: {who}interrupted; {done + session.rec['sim_rollouts']} of {total} {unit}s "
            f"are saved under {out}. Run the same command again with --resume --out {out} to "
            f"{verb} only the missing ones.")
        raise
    finally:
        if bar is not None:
            bar.close()


def _sum_runs(runs: list[dict]) -> dict:
    return {k: sum(r.get(src, 0.0) for r in runs)
            for k, src in (("wall_time_s", "wall_time_s"), ("compile_time_s", "compile_time_s"),
                           ("simulation_time_s", "sim_time_s"), ("timed_rollouts", "sim_rollouts"))}


def study_totals(out: Path) -> dict:
    """Timing of a results folder over all its sessions: those of DIR in sequence, plus those of
    the processes' parts (DIR/parts/process_K), which ran side by side (the slowest counts).
    rollouts_per_s is then the aggregate rate of all processes."""
    from mjxgrasp.report.results import chunk_dirs

    top = load_runs(out)
    parts = [load_runs(d.parent) for d in chunk_dirs(out) if d.parent != out]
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


def run_summary(out: Path, device, rate: str, rate_note: str, call: str) -> dict:
    """summary.json's common part of the results folder DIR: versions, device (the text of
    device(device_info)), device_info, and the timing over its sessions (study_totals):
    wall_time_s, `rate` (rows / simulation seconds) with its note `rate_note`,
    compile_time_s (inside the `call` calls), simulation_time_s, sessions, processes."""
    tot = study_totals(out)
    dev = tot["device_info"] or device_info()
    return {"versions": versions(), "device": device(dev), "device_info": dev,
            "wall_time_s": tot["wall_time_s"], "wall_time_note": WALL_NOTE,
            rate: tot["rollouts_per_s"], f"{rate}_note": rate_note,
            "compile_time_s": tot["compile_time_s"],
            "compile_time_note": f"seconds of JAX tracing, lowering and compilation inside the "
                                 f"{call} calls, summed over sessions",
            "simulation_time_s": tot["simulation_time_s"], "sessions": tot["sessions"],
            "processes": tot["processes"]}
