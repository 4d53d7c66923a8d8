"""The study loop behind `python -m mjxgrasp.sweep`: run (size, seed) pairs in batches into a results folder.

Every (object size, seed) pair is one rollout of evaluate_grasp. The pairs run in batches of
batch_size worlds (the last one padded; padded rows are not saved) and each finished batch is saved
at once as its own chunk (mjxgrasp.report.results.ResultsWriter), so an interrupted study loses at most
the batch in flight; resume=True runs only the missing pairs. Several processes (hosts) share a
study through jax.distributed (mjxgrasp.batch.multihost): process K runs its slice into DIR/parts/
process_K and process 0 merges the parts. `run_study` is the loop, `merge_study` the merge alone.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np

from mjxgrasp.batching import chunk_rows, pad_index
from mjxgrasp.config import GraspConfig
from mjxgrasp.errors import ConfigError, InputError
from mjxgrasp.hands.dexhand import DEXHAND
from mjxgrasp.metrics.failures import cause_names
from mjxgrasp.model.sizespec import AXES, check_extent, unique_rows
from mjxgrasp.report.columns import result_to_dict
from mjxgrasp.study.finish import default_scene, finish, study_shape
from mjxgrasp.study.session import Session, run_batches, seed_array, study_pairs

def _object_key(scene) -> str:
    """How meta.json names a non-box object: its shape, or mesh:SOURCE@SCALE for a mesh."""
    mesh = getattr(scene, "object_mesh", None)
    return scene.object_shape if mesh is None else f"mesh:{mesh.source}@{mesh.scale:g}"


def _evaluate(scene, sizes, seeds, cfg) -> dict:
    from mjxgrasp.batch.evaluate import evaluate_grasp

    res = evaluate_grasp(scene, sizes, seeds, cfg)
    return res.to_numpy()  # blocks until the batch is done


def _evaluate_recording(scene, sizes, seeds, cfg) -> tuple[dict, dict]:
    """_evaluate, with the recording a MuJoCo C replay needs (evaluate.record_rollouts, force
    test included): the phase pictures then replay these rollouts instead of recording them
    again, which would compile another program."""
    from mjxgrasp.batch.evaluate import record_rollouts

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
        from mjxgrasp.viz.render import pick_key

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
    mjxgrasp.viz.render.render_study); without OpenGL they are skipped with a warning.
    engine_check: replay a sample of the rollouts in MuJoCo C (render.study_sample: the
    pictures' rollouts and the most fragile others, up to 8 a recording batch) and write the
    verdict agreement into summary.json's "engine_check"; None (default): when render is on,
    whose replay it shares, so it costs the C replay of a few rollouts only.

    KeyboardInterrupt (Ctrl-C, or SIGTERM under main()) leaves every saved chunk in place, prints
    how many rollouts are saved, and propagates; run again with resume=True to finish.
    """
    sizes, seeds, cfg, batch_size = _validated(sizes, seeds, cfg, batch_size)
    from mjxgrasp.batch.engines import engine  # noqa: PLC0415 (imports jax)

    out = Path(out)
    say = (lambda *a: None) if quiet else (lambda *a: print(*a, file=sys.stderr, flush=True))
    note = engine(cfg.impl).note()
    if note:
        say(note)
    scene = default_scene() if scene is None else scene
    meta = _fingerprint(scene, cfg, sizes, seeds, extra_meta)
    st = _resume(out, meta, resume, scene, *study_pairs(sizes, seeds), say, cause_names(cfg))
    session, pictures = _execute(st, scene, cfg, batch_size, progress, render, max_chunks, say)
    check = render if engine_check is None else engine_check
    recorded = pictures.recorded() if pictures else None
    return _finish_study(st, cfg, sizes, meta, extra_meta, session, render, scene, say, check,
                         recorded)


def _validated(sizes, seeds, cfg, batch_size):
    """run_study's inputs checked: (sizes (S, 3) m without duplicates, seeds (N,), cfg with its
    backend resolved, batch_size int); InputError / ConfigError naming the bad one."""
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
    seeds = seed_array(seeds)
    if np.any(seeds < 0) or np.any(seeds >= 2**31):
        raise InputError("seeds must be integers in [0, 2**31)")
    from mjxgrasp.batch.engines import require, resolve_impl  # noqa: PLC0415 (imports jax)

    cfg = resolve_impl(cfg)  # summary.json and the resume fingerprint name the backend that ran
    require(cfg.impl, "cfg.impl")  # fail before anything is written
    return sizes, seeds, cfg, int(batch_size)


def _fingerprint(scene, cfg: GraspConfig, sizes, seeds, extra_meta) -> dict:
    """The study's settings as saved in its folder (a resume must match them)."""
    shape = study_shape(scene)
    if shape is not None:
        shape.check_extents(sizes, "sizes")
    contiguous = np.array_equal(seeds, np.arange(seeds[0], seeds[0] + len(seeds)))
    meta = {"config": dataclasses.asdict(cfg), "sizes": np.round(sizes, 9).tolist(),
            "seeds": {"first": int(seeds[0]), "n": int(len(seeds))} if contiguous
            else seeds.tolist()}
    if getattr(scene, "object_shape", "box") != "box":  # a box study's is as it always was
        meta["object"] = _object_key(scene)
    hand = getattr(scene, "hand", None)  # None: a stand-in scene (tests' fakes)
    if hand is not None and hand.name != "dexhand":  # so is a DexHand study's
        meta["hand"] = getattr(hand, "key", hand.name)  # a user's hand: its table file
    if extra_meta:
        meta.update(extra_meta)
    return meta


class _Run(NamedTuple):
    """Where this process's part of a study stands before its first batch."""

    out: Path  # the study's folder
    part: Path  # this process's (out itself for one process)
    index: int  # this process, of count
    count: int
    writer: object  # ResultsWriter of part
    all_sizes: np.ndarray  # (P, 3) m: every (size, seed) pair of the study
    all_seeds: np.ndarray  # (P,)
    todo: np.ndarray  # indices into the pairs that this process still runs
    n_total: int  # this process's pairs
    n_skip: int  # of them already saved
    who: str  # "process K of N: " or ""


def _resume(out: Path, meta: dict, resume: bool, scene, all_sizes, all_seeds, say,
            failure_names: tuple[str, ...]) -> _Run:
    """Check the folder against the settings and find this process's pairs still to run.

    Several processes: each runs its slice of the pairs into DIR/parts/process_K; all of them
    check the folder before any writes (the start barrier), process 0 merges after the last."""
    from mjxgrasp.batch.multihost import START_TIMEOUT_S, barrier, process_info, process_slice
    from mjxgrasp.report.results import (ResultsWriter, check_meta, has_chunks, pair_keys,
                                         part_dir, saved_meta, saved_pairs)

    index, count = process_info()
    part = out if count == 1 else part_dir(out, index)
    if not resume and has_chunks(out):
        raise FileExistsError(f"{out} already holds result chunks; resume them (--resume) or "
                              "choose another output folder")
    for path, _ in saved_meta(out):
        check_meta(path, meta, out)
    done = saved_pairs(out)
    barrier(_barrier_name("start", out), START_TIMEOUT_S)
    # the per-finger columns are named by the hand that ran (a stand-in scene: the default's)
    hand = getattr(scene, "hand", None)
    writer = ResultsWriter(part, resume=resume or count > 1, meta=meta,
                           fingers=(DEXHAND if hand is None else hand).fingers,
                           failure_names=failure_names)
    mine = np.arange(len(all_seeds))[process_slice(len(all_seeds), index, count)]
    todo = mine[np.array([k not in done for k in pair_keys(all_sizes[mine], all_seeds[mine])],
                         dtype=bool)]
    n_total, n_skip = len(mine), len(mine) - len(todo)
    who = f"process {index} of {count}: " if count > 1 else ""
    if resume and n_skip:
        say(f"mjxgrasp.sweep: {who}resuming {out}: {n_skip} of {n_total} rollouts already saved, "
            f"{len(todo)} to run")
    return _Run(out, part, index, count, writer, all_sizes, all_seeds, todo, n_total,
                n_skip, who)


def _execute(st: _Run, scene, cfg: GraspConfig, batch_size: int, progress: bool, render: bool,
             max_chunks, say):
    """Run this process's pairs in batches of batch_size (session.run_batches), saving each
    batch as it finishes: (Session, the recorded rollouts for the pictures or None)."""
    shape = study_shape(scene)
    boxed = getattr(scene, "object_shape", "box") == "box"
    session = Session(st.part, batch_size)
    # the process that draws the pictures records its rollouts for them as it runs them
    pictures = _PictureRollouts() if render and st.index == 0 else None

    def evaluate(idx, _advance):
        take = idx[pad_index(len(idx), batch_size)]  # every call one shape: one compile
        b_sizes, b_seeds = st.all_sizes[take], st.all_seeds[take]
        if pictures is None:
            return _evaluate(scene, b_sizes, b_seeds, cfg), b_sizes, b_seeds
        result, rec = _evaluate_recording(scene, b_sizes, b_seeds, cfg)
        pictures.add(result, rec, b_sizes, b_seeds, np.arange(batch_size) < len(idx))
        return result, b_sizes, b_seeds

    def save(idx, out):
        result, b_sizes, b_seeds = out
        if not boxed:  # the shape's parameters as columns
            result = {**result_to_dict(result), **shape.values(b_sizes)}
        st.writer.write_chunk(result, b_sizes, b_seeds, mask=np.arange(batch_size) < len(idx))

    try:
        run_batches(chunk_rows(st.todo, batch_size), evaluate, save, session, done=st.n_skip,
                    total=st.n_total, out=st.out, prog="mjxgrasp.sweep", unit="rollout",
                    verb="run", who=st.who, progress=progress, say=say, stop_after=max_chunks)
    except KeyboardInterrupt:
        raise
    except BaseException:
        st.writer.abandon()  # nothing saved: leave no fingerprint
        raise
    return session, pictures


def _finish_study(st: _Run, cfg, sizes, meta, extra_meta, session, render, scene, say,
                  engine_check, recorded) -> dict:
    """Write the results folder (one process), or wait for every process and let process 0
    merge their parts; summary.json's dict."""
    from mjxgrasp.batch.multihost import DONE_TIMEOUT_S, barrier  # noqa: PLC0415

    out = st.out
    if st.count == 1:
        return finish(out, cfg, sizes, meta, extra_meta, session, render=render, scene=scene,
                      say=say, engine_check=engine_check, recorded=recorded)
    session.rec["completed"] = True
    session.save()
    barrier(_barrier_name("done", out), DONE_TIMEOUT_S)
    summary = (finish(out, cfg, sizes, meta, extra_meta, render=render, scene=scene, say=say,
                      engine_check=engine_check, recorded=recorded)
               if st.index == 0 else None)
    barrier(_barrier_name("merged", out), DONE_TIMEOUT_S)  # the others end once the folder is whole
    if summary is None:
        summary = json.loads((out / "summary.json").read_text())
    return summary


def _barrier_name(stage: str, out: Path) -> str:
    _BARRIERS[stage] = _BARRIERS.get(stage, 0) + 1  # a barrier name serves once
    return f"mjxgrasp.sweep:{stage}:{_BARRIERS[stage]}:{out.name}"


_BARRIERS: dict[str, int] = {}


