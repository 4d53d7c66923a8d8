"""The end of a study: the saved chunks merged into results.csv, table1.md, figures/, the
engine check, the phase pictures and, last, summary.json (`finish`); `merge_study` does it from
the saved chunks alone (a multi-process study, or one whose processes ended apart)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from mjxgrasp.config import GraspConfig
from mjxgrasp.errors import ResumeError
from mjxgrasp.metrics.failures import cause_names
from mjxgrasp.study.session import (
    Session,
    optional_step,
    run_summary,
    study_pairs,
    study_totals,
)

RATE_NOTE = ("simulation only: saved rollouts (padding excluded) / seconds spent in evaluate_grasp "
             "calls minus the JAX tracing, lowering and compilation inside them (jax.monitoring "
             "compile events); excludes compilation, file I/O and figures")


def default_scene():
    """scene.default_scene(), imported on first use (this module stays free of jax)."""
    from mjxgrasp.model.scene import default_scene as _default_scene

    return _default_scene()


def study_shape(scene):
    """The scene's object Shape (objects.py), or None for a stand-in scene (tests' fakes)."""
    return getattr(scene, "shape", None)


def finish(out: Path, cfg: GraspConfig, sizes: np.ndarray, meta: dict,
            extra_meta: dict | None, session: Session | None = None, *, render: bool = False,
            scene=None, say=print, engine_check: bool = False,
            recorded: dict | None = None) -> dict:
    """Merge the saved chunks of DIR (and its parts) into results.csv, trajectories.npz,
    table1.md, figures/ (with the phase pictures if render; the engine check if engine_check)
    and, last, summary.json; return the summary."""
    from mjxgrasp.report.plots import make_all
    from mjxgrasp.atomic import write_json
    from mjxgrasp.report.results import merge_results, read_results
    from mjxgrasp.report.tables import summarize, write_table1

    merge_results(out)
    rows = read_results(out)
    write_table1(out / "table1.md", rows, cfg.protocol)
    make_all(out)
    check, replayed = (_engine_check(rows, cfg, scene, say, recorded) if engine_check
                      else (None, None))
    if render:
        _render_pictures(out, rows, cfg, scene, say, replayed, recorded)
    if session is not None:
        session.close()
    common = run_summary(out, lambda d: f"{d['device_kind']} ({d['platform']})",
                         "rollouts_per_s", RATE_NOTE, "evaluate_grasp")
    n_seeds = meta["seeds"]["n"] if isinstance(meta["seeds"], dict) else len(meta["seeds"])
    summary = summarize(rows, cfg, common["versions"], common["device"],
                        common["wall_time_s"], common["rollouts_per_s"],
                        failure_names=cause_names(cfg))
    shape = study_shape(scene) or study_shape(default_scene())  # a stand-in scene: the default's
    summary.update(
        object=dict(shape=shape.name, parameters=list(shape.params)),  # objects.py
        hand=getattr(getattr(scene, "hand", None), "name", "dexhand"),
        failure_causes=list(cause_names(cfg)),  # failure code (evaluate_grasp's) -> name
        failure_codes={n: i for i, n in enumerate(cause_names(cfg))},  # results.csv's name -> code
        **common,
        fragile=_fragile_count(rows),
        study={"sizes": np.round(sizes, 9).tolist(), "seeds": meta["seeds"],
               "n_pairs": len(sizes) * n_seeds, "batch_size": study_totals(out)["batch_size"],
               "protocol": cfg.protocol, **(extra_meta or {})},
    )
    if check is not None:
        summary["engine_check"] = check
    write_json(out / "summary.json", summary)  # last: its presence marks a finished study
    return summary


def _fragile_count(rows: dict) -> dict | None:
    """summary.json's "fragile": rollouts whose verdict may flip in another engine or precision
    (GraspResult.fragile, mjxgrasp.metrics.margin); None for results without the column."""
    if "fragile" not in rows:
        return None
    f = np.asarray(rows["fragile"], bool)
    ok = np.asarray(rows["success"], bool)
    return {"n": int(f.sum()), "rate": float(f.mean()) if len(f) else None,
            "successes": int(np.sum(f & ok)), "failures": int(np.sum(f & ~ok))}


ENGINE_CHECK_NOTE = ("MJX (float32) against MuJoCo C replays of the same controls and object "
                     "forces: the pictures' rollouts (one success and one failure per size) and "
                     "the most fragile others (mjxgrasp.viz.render.study_sample); agreement on the "
                     "success verdict. A disagreement on a flagged (fragile) rollout is the "
                     "float32 precision issue of docs/engine_agreement.md; C is the reference.")


def _engine_check(rows: dict, cfg: GraspConfig, scene, say=print, recorded: dict | None = None):
    """(summary.json's "engine_check", the Replay) of the sample render.study_sample picks,
    replayed from the study's own recordings where they hold it (render.replay_sample);
    (None, None) where there is nothing to replay or the replay failed (a warning)."""
    import warnings

    try:
        from mjxgrasp.replay.crosscheck import agreement_summary
        from mjxgrasp.viz.render import replay_sample, study_sample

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
    from mjxgrasp.report.results import pair_keys, saved_meta, saved_pairs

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
    if "object" in meta or "hand" in meta:  # another shape than the box, another hand
        from mjxgrasp.model.scene import load_scene  # noqa: PLC0415

        hand = meta.get("hand", "dexhand")
        obj = meta.get("object", "box")
        kind, _, scale = obj.removeprefix("mesh:").rpartition("@")
        scene = (load_scene(object=kind, scale=float(scale), hand=hand)
                 if obj.startswith("mesh:") else
                 load_scene(object=None if obj == "box" else obj, hand=hand))
    return finish(out, cfg, sizes, meta, extra or None, scene=scene)


def _render_pictures(out: Path, rows: dict, cfg: GraspConfig, scene, say=print,
                     replayed=None, recorded: dict | None = None) -> None:
    """figures/phases_*.png (from `replayed`, the engine check's Replay, where given, else from
    the study's recordings); a failure (no OpenGL, above all) warns instead of ending the study."""
    with optional_step("mjxgrasp.sweep: no phase pictures"):
        from mjxgrasp.viz.render import render_study

        say("mjxgrasp.sweep: phase pictures (MuJoCo C replays of rollouts recorded as the study "
            "ran them; --no-render skips them)")
        t = time.perf_counter()
        n = len(render_study(out, rows, cfg, scene, replayed, recorded))
        say(f"mjxgrasp.sweep: {n} phase strips in {out / 'figures'} "
            f"({time.perf_counter() - t:.1f} s: MuJoCo C replay, rendering)")


def write_objects_summary(root, summaries: dict, skipped: dict | None = None) -> str:
    """ROOT/shapes.json and ROOT/shapes.md of a study per object (--preset shapes): per object
    its shape, sizes, rollouts, success rate with its 95% Wilson interval, mean Q1 and its
    failure causes (from each object's summary.json); returns the table's markdown."""
    from mjxgrasp.atomic import atomic_write, write_json

    root = Path(root)
    rows = {}
    for name, s in summaries.items():
        o = s["overall"]
        rows[name] = {"shape": s.get("object", {}).get("shape", name), "folder": name,
                      "sizes": len(s["sizes"]), "n": o["n"], "successes": o["successes"],
                      "success_rate": o["success_rate"], "ci_low": o["ci_low"],
                      "ci_high": o["ci_high"], "q1_mean": o["means"].get("q1"),
                      "failures": o["failures"]}
    write_json(root / "shapes.json", {"objects": rows, "skipped": dict(skipped or {})})
    pct = lambda x: "n/a" if x is None else f"{100 * x:.1f}%"  # noqa: E731
    lines = ["| object | sizes | rollouts | success | 95% CI | Q1 mean | failures |",
             "|---|---|---|---|---|---|---|"]
    for name, r in rows.items():
        fails = ", ".join(f"{k} {v}" for k, v in r["failures"].items() if v) or "none"
        q1 = "n/a" if r["q1_mean"] is None else f"{r['q1_mean']:.3f}"
        lines.append(f"| {name} | {r['sizes']} | {r['n']} | {pct(r['success_rate'])} | "
                     f"{pct(r['ci_low'])}-{pct(r['ci_high'])} | {q1} | {fails} |")
    lines += [f"| {name} | skipped: {why} | | | | | |" for name, why in (skipped or {}).items()]
    text = "\n".join(lines) + "\n"
    atomic_write(root / "shapes.md", text)
    return text
