"""The study loop behind `python -m mjxgrasp.sweep`: run (size, seed) pairs in batches into a results folder.

Every (object size, seed) pair is one rollout of evaluate_grasp. The pairs run in batches of
batch_size worlds (the last one padded; padded rows are not saved) and each finished batch is saved
at once as its own chunk (mjxgrasp.results.ResultsWriter), so an interrupted study loses at most
the batch in flight; resume=True runs only the missing pairs. Several processes (hosts) share a
study through jax.distributed (mjxgrasp.multihost): process K runs its slice into DIR/parts/
process_K and process 0 merges the parts. `run_study` is the loop, `merge_study` the merge alone.
"""

from __future__ import annotations

import dataclasses
import datetime
import importlib.metadata
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from mjxgrasp.columns import result_to_dict
from mjxgrasp.config import GraspConfig
from mjxgrasp.errors import ConfigError, InputError, ResumeError
from mjxgrasp.failures import cause_names
from mjxgrasp.sizespec import AXES, check_extent, unique_rows


RUNS_FILE = "sweep_runs.json"  # per-session timing of a results folder (summed over resumes)
RATE_NOTE = ("simulation only: saved rollouts (padding excluded) / seconds spent in evaluate_grasp "
             "calls minus the JAX tracing, lowering and compilation inside them (jax.monitoring "
             "compile events); excludes compilation, file I/O and figures")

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
            raise InputError(f"seeds: need at least one seed, got {seeds}")
        return np.arange(int(seeds), dtype=np.int64)
    a = np.asarray(seeds)
    if a.ndim != 1 or a.size == 0 or a.dtype.kind not in "iu":
        raise InputError("seeds must be a positive int or a 1-D array of integers")
    if len(np.unique(a)) != a.size:
        raise InputError("seeds must not repeat")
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


def default_scene():
    """scene.default_scene(), imported on first use (this module stays free of jax)."""
    from mjxgrasp.scene import default_scene as _default_scene

    return _default_scene()


def _shape(scene):
    """The scene's object Shape (objects.py), or None for a stand-in scene (tests' fakes)."""
    return getattr(scene, "shape", None)


def _object_key(scene) -> str:
    """How meta.json names a non-box object: its shape, or mesh:SOURCE@SCALE for a mesh."""
    mesh = getattr(scene, "object_mesh", None)
    return scene.object_shape if mesh is None else f"mesh:{mesh.source}@{mesh.scale:g}"


def _evaluate(scene, sizes, seeds, cfg) -> dict:
    from mjxgrasp.evaluate import evaluate_grasp

    res = evaluate_grasp(scene, sizes, seeds, cfg)
    return res.to_numpy()  # blocks until the batch is done


def _evaluate_recording(scene, sizes, seeds, cfg) -> tuple[dict, dict]:
    """_evaluate, with the recording a MuJoCo C replay needs (evaluate.record_rollouts, force
    test included): the phase pictures then replay these rollouts instead of recording them
    again, which would compile another program."""
    from mjxgrasp.evaluate import record_rollouts

    res, rec = record_rollouts(scene, sizes, seeds, cfg, force_test=True)
    return res.to_numpy(), rec


class _PictureRollouts:
    """The recorded rollouts the pictures and the engine check will replay, when this session
    ran them: per (object size, outcome) the lowest seed (render.study_picks), and the
    FRAGILE_KEPT most fragile others (render.study_sample's order)."""

    FRAGILE_KEPT = 16

    def __init__(self):
        self.best: dict = {}  # (size key, outcome) -> (seed, mjx row, recording row)
        self.fragile: list = []  # (sort key, size key, seed, mjx row, recording row)

    def add(self, result: dict, rec: dict, sizes, seeds, mask) -> None:
        from mjxgrasp.render import pick_key

        for i in np.flatnonzero(mask):
            row = ({f: v[i] for f, v in result.items()}, {f: v[i] for f, v in rec.items()})
            key = (pick_key(sizes[i]), bool(result["success"][i]))
            if key not in self.best or seeds[i] < self.best[key][0]:
                self.best[key] = (int(seeds[i]), *row)
            if "verdict_margin" in result:
                order = abs(float(result["verdict_margin"][i])) - 2.0 * bool(result["fragile"][i])
                self.fragile.append((order, key[0], int(seeds[i]), *row))
        self.fragile = sorted(self.fragile, key=lambda r: r[0])[:self.FRAGILE_KEPT]

    def recorded(self) -> dict:
        """{(size key, seed): (mjx row, recording row)} for render.replay_sample."""
        out = {(k, seed): (res, rec) for _, k, seed, res, rec in self.fragile}
        return out | {(k[0], seed): (res, rec) for k, (seed, res, rec) in self.best.items()}


def run_study(sizes, seeds, cfg: GraspConfig, out, batch_size: int, resume: bool = False,
              progress: bool = True, *, scene=None, max_chunks: int | None = None,
              extra_meta: dict | None = None, quiet: bool = False, render: bool = True,
              engine_check: bool | None = None) -> dict:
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
    engine_check: replay a sample of the rollouts in MuJoCo C (render.study_sample: the
    pictures' rollouts and the most fragile others, up to 8 a recording batch) and write the
    verdict agreement into summary.json's "engine_check"; None (default): when render is on,
    whose replay it shares, so it costs the C replay of a few rollouts only.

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
        raise ConfigError(f"cfg must be a GraspConfig, got {type(cfg).__name__}")
    if isinstance(batch_size, bool) or not isinstance(batch_size, (int, np.integer)) or batch_size < 1:
        raise InputError(f"batch_size must be a positive integer, got {batch_size!r}")
    sizes = np.asarray(sizes, dtype=np.float64).reshape(-1, 3)
    if sizes.shape[0] == 0:
        raise InputError("sizes: need at least one object size")
    for r in sizes:
        for v, a in zip(r, AXES):
            check_extent(float(v), f"sizes ({a})")
    sizes = unique_rows(sizes)
    seeds = _seed_array(seeds)
    if np.any(seeds < 0) or np.any(seeds >= 2**31):
        raise InputError("seeds must be integers in [0, 2**31)")
    from mjxgrasp.warp_backend import require_warp, resolve_impl  # noqa: PLC0415 (imports jax)

    cfg = resolve_impl(cfg)  # summary.json and the resume fingerprint name the backend that ran
    if cfg.impl == "warp":  # fail before anything is written
        require_warp("cfg.impl")
    batch_size = int(batch_size)
    out = Path(out)
    say = (lambda *a: None) if quiet else (lambda *a: print(*a, file=sys.stderr, flush=True))

    all_sizes, all_seeds = study_pairs(sizes, seeds)
    contiguous = np.array_equal(seeds, np.arange(seeds[0], seeds[0] + len(seeds)))
    if scene is None:
        scene = default_scene()
    shape = _shape(scene)
    if shape is not None:
        shape.check_extents(sizes, "sizes")
    meta = {"config": dataclasses.asdict(cfg), "sizes": np.round(sizes, 9).tolist(),
            "seeds": {"first": int(seeds[0]), "n": int(len(seeds))} if contiguous
            else seeds.tolist()}
    boxed = getattr(scene, "object_shape", "box") == "box"
    if not boxed:  # a box study's fingerprint is as it always was
        meta["object"] = _object_key(scene)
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
    # the process that draws the pictures records its rollouts for them as it runs them
    pictures = _PictureRollouts() if render and index == 0 else None
    try:
        for bi, idx in enumerate(batches):
            pad = batch_size - len(idx)
            take = np.concatenate([idx, np.full(pad, idx[-1])]) if pad else idx
            mask = np.arange(batch_size) < len(idx)
            b_sizes, b_seeds = all_sizes[take], all_seeds[take]
            t = time.perf_counter()
            with _CompileClock() as clock:
                if pictures is None:
                    result = _evaluate(scene, b_sizes, b_seeds, cfg)
                else:
                    result, rec = _evaluate_recording(scene, b_sizes, b_seeds, cfg)
                    pictures.add(result, rec, b_sizes, b_seeds, mask)
            dt, dc = time.perf_counter() - t, clock.seconds()
            if not boxed:  # the shape's parameters as columns
                result = {**result_to_dict(result), **shape.values(b_sizes)}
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
    check = render if engine_check is None else engine_check
    if count == 1:
        return _finish(out, cfg, sizes, meta, extra_meta, session, render=render, scene=scene,
                       say=say, engine_check=check,
                       recorded=pictures.recorded() if pictures else None)
    session.rec["completed"] = True
    session.save()
    barrier(_barrier_name("done", out), DONE_TIMEOUT_S)
    summary = (_finish(out, cfg, sizes, meta, extra_meta, render=render, scene=scene, say=say,
                       engine_check=check, recorded=pictures.recorded() if pictures else None)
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
            scene=None, say=print, engine_check: bool = False,
            recorded: dict | None = None) -> dict:
    """Merge the saved chunks of DIR (and its parts) into results.csv, trajectories.npz,
    table1.md, figures/ (with the phase pictures if render; the engine check if engine_check)
    and, last, summary.json; return the summary."""
    from mjxgrasp.plots import make_all
    from mjxgrasp.report import summarize, write_table1
    from mjxgrasp.results import merge_results, read_results, write_json

    merge_results(out)
    rows = read_results(out)
    write_table1(out / "table1.md", rows, cfg.protocol)
    make_all(out)
    check, replayed = (_engine_check(rows, cfg, scene, say, recorded) if engine_check
                      else (None, None))
    if render:
        _render_pictures(out, rows, cfg, scene, say, replayed, recorded)
    if session is not None:
        session.rec["completed"] = True
        session.save()
    tot = study_totals(out)
    dev = tot["device_info"] or device_info()
    n_seeds = meta["seeds"]["n"] if isinstance(meta["seeds"], dict) else len(meta["seeds"])
    summary = summarize(rows, cfg, versions(), f"{dev['device_kind']} ({dev['platform']})",
                        tot["wall_time_s"], tot["rollouts_per_s"],
                        failure_names=cause_names(cfg))
    shape = _shape(scene) or _shape(default_scene())  # a stand-in scene: the default's
    summary.update(
        object=dict(shape=shape.name, parameters=list(shape.params)),  # objects.py
        failure_causes=list(cause_names(cfg)),  # results.csv's failure code -> cause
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
        fragile=_fragile_count(rows),
        study={"sizes": np.round(sizes, 9).tolist(), "seeds": meta["seeds"],
               "n_pairs": len(sizes) * n_seeds, "batch_size": tot["batch_size"],
               "protocol": cfg.protocol, **(extra_meta or {})},
    )
    if check is not None:
        summary["engine_check"] = check
    write_json(out / "summary.json", summary)  # last: its presence marks a finished study
    return summary


def _fragile_count(rows: dict) -> dict | None:
    """summary.json's "fragile": rollouts whose verdict may flip in another engine or precision
    (GraspResult.fragile, mjxgrasp.margin); None for results without the column."""
    if "fragile" not in rows:
        return None
    f = np.asarray(rows["fragile"], bool)
    ok = np.asarray(rows["success"], bool)
    return {"n": int(f.sum()), "rate": float(f.mean()) if len(f) else None,
            "successes": int(np.sum(f & ok)), "failures": int(np.sum(f & ~ok))}


ENGINE_CHECK_NOTE = ("MJX (float32) against MuJoCo C replays of the same controls and object "
                     "forces: the pictures' rollouts (one success and one failure per size) and "
                     "the most fragile others (mjxgrasp.render.study_sample); agreement on the "
                     "success verdict. A disagreement on a flagged (fragile) rollout is the "
                     "float32 precision issue of docs/engine_agreement.md; C is the reference.")


def _engine_check(rows: dict, cfg: GraspConfig, scene, say=print, recorded: dict | None = None):
    """(summary.json's "engine_check", the Replay) of the sample render.study_sample picks,
    replayed from the study's own recordings where they hold it (render.replay_sample);
    (None, None) where there is nothing to replay or the replay failed (a warning)."""
    import warnings

    try:
        from mjxgrasp.crosscheck import agreement_summary
        from mjxgrasp.render import replay_sample, study_sample

        sizes, seeds, _ = study_sample(rows)
        if not len(seeds):
            return None, None
        t = time.perf_counter()
        scene = scene or default_scene()
        rp = replay_sample(scene, cfg, sizes, seeds, recorded)
        check = agreement_summary(rp.size, rp.seed, rp.mjx, rp.c, rp.deviation(scene))
        check["seconds"] = time.perf_counter() - t
        check["note"] = ENGINE_CHECK_NOTE
        say(f"mjxgrasp.sweep: MuJoCo C engine check of {check['n']} rollouts: verdict agreement "
            f"{check['agreement']:.3f} ({check['fragile']} flagged fragile; "
            f"{check['seconds']:.1f} s)")
        return check, rp
    except Exception as e:  # the results folder is complete without it
        warnings.warn(f"mjxgrasp.sweep: no engine check ({type(e).__name__}: {e})",
                      RuntimeWarning, stacklevel=2)
        return None, None


def merge_study(out) -> dict:
    """Write the results folder DIR from its saved chunks (DIR/chunks and every process's part,
    DIR/parts/process_K): results.csv, trajectories.npz, table1.md, figures/, summary.json, the
    same as one process running the whole study would. The study's settings come from the saved
    meta.json files; ValueError if they disagree or a rollout of the study is missing."""
    from mjxgrasp.results import pair_keys, saved_meta, saved_pairs

    out = Path(out)
    metas = saved_meta(out)
    if not metas:
        raise ResumeError(f"{out} holds no saved study (no chunks/meta.json in it or its parts)")
    meta = metas[0][1]
    for path, other in metas[1:]:
        if other != meta:
            raise ResumeError(f"{path} records other settings than {metas[0][0]}")
    cfg = GraspConfig(**meta["config"])
    sizes = np.asarray(meta["sizes"], dtype=np.float64).reshape(-1, 3)
    s = meta["seeds"]
    seeds = np.arange(s["first"], s["first"] + s["n"]) if isinstance(s, dict) else np.asarray(s)
    missing = set(pair_keys(*study_pairs(sizes, seeds))) - saved_pairs(out)
    if missing:
        raise ResumeError(f"{out}: {len(missing)} of {len(sizes) * len(seeds)} rollouts are not "
                         f"saved yet; run the study again with --resume --out {out}")
    extra = {k: v for k, v in meta.items() if k not in ("config", "sizes", "seeds")}
    scene = None
    if "object" in meta:  # a study of another shape than the box
        from mjxgrasp.scene import load_scene  # noqa: PLC0415

        kind, _, scale = meta["object"].removeprefix("mesh:").rpartition("@")
        scene = (load_scene(object=kind, scale=float(scale)) if meta["object"].startswith("mesh:")
                 else load_scene(object=meta["object"]))
    return _finish(out, cfg, sizes, meta, extra or None, scene=scene)


def _render_pictures(out: Path, rows: dict, cfg: GraspConfig, scene, say=print,
                     replayed=None, recorded: dict | None = None) -> None:
    """figures/phases_*.png (from `replayed`, the engine check's Replay, where given, else from
    the study's recordings); a failure (no OpenGL, above all) warns instead of ending the study."""
    import warnings

    try:
        from mjxgrasp.render import render_study

        say("mjxgrasp.sweep: phase pictures (MuJoCo C replays of rollouts recorded as the study "
            "ran them; --no-render skips them)")
        t = time.perf_counter()
        n = len(render_study(out, rows, cfg, scene, replayed, recorded))
        say(f"mjxgrasp.sweep: {n} phase strips in {out / 'figures'} "
            f"({time.perf_counter() - t:.1f} s: MuJoCo C replay, rendering)")
    except Exception as e:  # pictures are an extra: the results folder is complete without them
        warnings.warn(f"mjxgrasp.sweep: no phase pictures ({type(e).__name__}: {e})",
                      RuntimeWarning, stacklevel=2)
