"""results.csv, summary.json and the console table of an evaluation of generated grasps
(python -m mjxgrasp.evaluate), from the arrays that mjxgrasp.batch.poses.evaluate_poses returns.

This module sits below the batch stage: it takes any object with PoseResult's fields (duck
typing) and the direction names (grasp.schedule.DIRECTION_NAMES, or ["lift"]) as arguments.

results.csv, one row per grasp, columns in this order:
  source            the grasp file the grasp came from (absolute path)
  index             the grasp's row in that file
  obj_path, obj_scale   the object (absolute path of its folder or mesh) and its uniform scale
  success, cause    seed 0 held in every direction; "" (held), "penetration", "diverged",
                    "no_contact" or "slip <dir>" (its first failed direction)
  passed_<d>, displacement_<d> (m), rotation_<d> (degrees)   seed 0 per direction d, at the
                    check it stopped at; d is the direction's name made csv-safe by
                    directions.label: '-x' -> 'nx', '+x' -> 'px', ... (the sweep's
                    force_margin_<d> names), 'lift' under protocol lift
  robust_rate, robust_low, robust_high   share of the seeds held and its 95% Wilson interval
  start_penetration, start_self_penetration (m)   the pregrasp's hand-object and hand-hand
                    overlap (seed 0)
  grasp_penetration, grasp_distance (m), links   at the grasp pose: deepest overlap, nearest
                    distance (within 1 cm), hand bodies within 2 mm of the object
  q1                Ferrari-Canny Q1 at the squeeze pose
  squeeze_links     hand bodies touching the object after the simulated approach
  diverged, derived   seed 0 diverged; pregrasp and squeeze were derived from the grasp
Values are written by report.columns.format_column (floats read back bit for bit).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from mjxgrasp.directions import label as direction_label
from mjxgrasp.report.columns import format_column, parse_column
from mjxgrasp.report.stats import rate_summary

KEY = ("source", "index")  # a grasp's identity in a results folder (resume)
TEXT_COLUMNS = ("source", "obj_path", "cause")  # kept as text when read back
PER_DIRECTION = ("passed", "displacement", "rotation")
TAIL = ("robust_rate", "robust_low", "robust_high", "start_penetration",
        "start_self_penetration", "grasp_penetration", "grasp_distance", "links", "q1",
        "squeeze_links", "diverged", "derived")
MISS_PENETRATION = 0.01  # m: a grasp pose deeper in the object than this misses it
MISS_DISTANCE = 0.01  # m: a grasp pose touching nothing within this misses it


def result_columns(directions: Sequence[str]) -> list[str]:
    """results.csv's header for the given direction names (module docstring)."""
    per = [f"{f}_{direction_label(d)}" for f in PER_DIRECTION for d in directions]
    return ["source", "index", "obj_path", "obj_scale", "success", "cause", *per, *TAIL]


def result_rows(res, directions: Sequence[str]) -> dict[str, np.ndarray]:
    """{column: (B,) array} of a PoseResult-like `res` (B grasps) in results.csv's order."""
    out = {"source": np.asarray(res.source, str), "index": np.asarray(res.index, np.int64),
           "obj_path": np.asarray(res.obj_path, str),
           "obj_scale": np.asarray(res.obj_scale, np.float64),
           "success": np.asarray(res.success, bool), "cause": np.asarray(res.cause, str)}
    for f in PER_DIRECTION:
        a = np.asarray(getattr(res, f))
        if a.ndim != 2 or a.shape[1] != len(directions):
            raise ValueError(f"{f}: shape (B, {len(directions)}) for directions "
                             f"{list(directions)} expected, got {a.shape}")
        for j, d in enumerate(directions):
            out[f"{f}_{direction_label(d)}"] = a[:, j]
    for k in TAIL:
        out[k] = np.asarray(getattr(res, k))
    return out


def csv_rows(cols: Mapping[str, np.ndarray], header: Sequence[str]) -> list[list[str]]:
    """The CSV text cells of column dict `cols`, one list per row, in `header`'s order."""
    texts = [[str(v) for v in cols[c]] if c in TEXT_COLUMNS else format_column(cols[c])
             for c in header]
    return [list(r) for r in zip(*texts)]


def row_keys(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[tuple[str, int]]:
    """Each text row's identity in a results folder (KEY: its grasp file and row there)."""
    i, j = (list(header).index(c) for c in KEY)
    return [(r[i], int(r[j])) for r in rows]


def read_csv_rows(path) -> tuple[list[str], list[list[str]], bool]:
    """(header, complete text rows, clean) of a results.csv, also one that evaluate appended
    to before it saved chunks: rows with another number of cells than the header (a line cut
    short by a crash mid-append) are dropped and clean is False."""
    text = Path(path).read_text()
    lines = list(csv.reader(io.StringIO(text)))
    if not lines:
        return [], [], text == ""
    header, body = lines[0], [r for r in lines[1:] if r]
    rows = [r for r in body if len(r) == len(header)]
    clean = len(rows) == len(body) and text.endswith("\n")
    if not text.endswith("\n") and rows and rows[-1] is body[-1]:
        rows, clean = rows[:-1], False  # a last line without its newline may be cut short
    return header, rows, clean


def parse_rows(header: Sequence[str], rows: Sequence[Sequence[str]]) -> dict[str, np.ndarray]:
    """{column: (N,) array} of text rows: TEXT_COLUMNS as str, the others by
    report.columns.parse_column (bool, int64 or float64)."""
    cols = list(zip(*rows)) if rows else [() for _ in header]
    return {c: (np.array(list(v), dtype=str) if c in TEXT_COLUMNS else parse_column(list(v)))
            for c, v in zip(header, cols)}


def read_pose_results(path) -> dict[str, np.ndarray]:
    """results.csv of an evaluation (or its folder) as {column: (N,) array} (parse_rows)."""
    path = Path(path)
    if path.is_dir():
        path = path / "results.csv"
    header, rows, _ = read_csv_rows(path)
    return parse_rows(header, rows)


def directions_of(rows: Mapping) -> list[str]:
    """The direction labels of a results table, from its passed_<d> columns, in order."""
    return [c.removeprefix("passed_") for c in rows if c.startswith("passed_")]


def _rate(success) -> dict:
    r = rate_summary(np.asarray(success, bool))
    return {k: (None if isinstance(v, float) and not np.isfinite(v) else v)
            for k, v in r.items()}


def pose_check(rows: Mapping, warnings_seen: Sequence[str] = ()) -> dict:
    """summary.json's "pose_check": the grasps missing the object at their grasp pose (deeper
    than MISS_PENETRATION, or nothing within MISS_DISTANCE: a wrong root offset or joint order)
    and the texts of the warnings evaluate_poses gave."""
    pen = np.asarray(rows.get("grasp_penetration", []), np.float64)
    dist = np.asarray(rows.get("grasp_distance", []), np.float64)
    miss = (pen > MISS_PENETRATION) | (dist >= MISS_DISTANCE - 1e-12)
    seen = list(dict.fromkeys(warnings_seen))
    return {"n_missing": int(miss.sum()), "share": float(miss.mean()) if len(miss) else None,
            "penetration_m": MISS_PENETRATION, "distance_m": MISS_DISTANCE,
            "warning": seen[0] if seen else None, "warnings": seen}


def summarize_poses(rows: Mapping) -> dict:
    """The statistics of summary.json from results.csv's columns: n, successes, success_rate,
    ci_low, ci_high (95% Wilson) overall; robust_rate_mean; "directions": per direction label
    the same rate of passed_<d>; "objects": per obj_path its rate and "scales": per scale
    (text of the float) its rate; "causes": grasps per failure cause, most frequent first."""
    ok = np.asarray(rows.get("success", []), bool)
    out = _rate(ok)
    rob = np.asarray(rows.get("robust_rate", []), np.float64)
    out["robust_rate_mean"] = float(rob.mean()) if rob.size else None
    out["directions"] = {d: _rate(rows[f"passed_{d}"]) for d in directions_of(rows)}
    objects = {}
    paths = np.asarray(rows.get("obj_path", []), str)
    scales = np.asarray(rows.get("obj_scale", []), np.float64)
    for p in dict.fromkeys(paths.tolist()):
        sel = paths == p
        entry = _rate(ok[sel])
        entry["scales"] = {format_column(np.array([s]))[0]: _rate(ok[sel & (scales == s)])
                           for s in sorted(set(scales[sel].tolist()))}
        objects[p] = entry
    out["objects"] = objects
    causes = np.asarray(rows.get("cause", []), str)
    names, counts = np.unique(causes[causes != ""], return_counts=True)
    order = sorted(zip(counts.tolist(), names.tolist()), key=lambda t: (-t[0], t[1]))
    out["causes"] = {name: int(k) for k, name in order}
    return out


def _pct(x) -> str:
    return "n/a" if x is None else f"{100 * x:.1f}%"


def format_pose_summary(summary: Mapping, max_objects: int = 10) -> str:
    """A short plain-text table of summary.json: per object (at most max_objects) and overall
    its grasps, success rate, 95% Wilson interval; then the most frequent failure causes."""
    def line(label, e):
        name = label if len(label) <= 40 else label[:39] + "~"
        return (f"{name:<40} {e['n']:>6} {_pct(e['success_rate']):>8} "
                f"[{_pct(e['ci_low'])}, {_pct(e['ci_high'])}]")

    out = [f"{'object':<40} {'n':>6} {'success':>8} 95% interval"]
    objs = list(summary.get("objects", {}).items())
    for path, e in objs[:max_objects]:
        out.append(line(Path(path).name or path, e))
    if len(objs) > max_objects:
        out.append(f"... {len(objs) - max_objects} more objects in summary.json")
    out.append(line("all", summary))
    causes = list(summary.get("causes", {}).items())[:5]
    out.append("top causes: " + (", ".join(f"{k} {v}" for k, v in causes) or "none"))
    return "\n".join(out)
