"""summary.json content, table1.md, and a console summary, from flat result columns.

`rows` everywhere is a column dict {name: (N,) array} as returned by results.read_results or
columns.flatten_result.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, is_dataclass
from pathlib import Path

import numpy as np

from mjxgrasp.atomic import atomic_write
from mjxgrasp.report.columns import (KEY_COLUMNS, SIZE_COLUMNS, finger_array, fingers_of,
                                     n_rows, parameter_columns)
from mjxgrasp.report.stats import finite_mean, finite_std, rate_summary, size_groups

# The paper's Table I: "Contact-based Grasp Control and Inverse Kinematics
# for a Five-fingered Robotic Hand", PyBullet, DexHand v2, YCB cracker box. Reference numbers of
# THE PAPER, not of this package: distance to target (mm), total movement (mm), movement
# efficiency, success (fingertip within 0.1 of its target, fraction).
PAPER_TABLE1 = {
    "thumb": {"distance_mm": 51.9, "movement_mm": 34.4, "efficiency": 0.879, "success": 1.0},
    "index": {"distance_mm": 28.3, "movement_mm": 18.4, "efficiency": 0.996, "success": 1.0},
    "middle": {"distance_mm": 27.6, "movement_mm": 18.5, "efficiency": 0.979, "success": 1.0},
    "ring": {"distance_mm": 27.5, "movement_mm": 18.5, "efficiency": 0.990, "success": 1.0},
    "pinky": {"distance_mm": 26.7, "movement_mm": 18.7, "efficiency": 0.966, "success": 1.0},
}


def _bool(a) -> np.ndarray:
    a = np.asarray(a)
    return a if a.dtype.kind == "b" else np.nan_to_num(a.astype(np.float64)) > 0.5


def _numeric(a) -> bool:
    return np.asarray(a).dtype.kind in "biuf"


def failure_counts(rows: Mapping, config: Mapping | None = None,
                   failure_names: Sequence[str] | None = None) -> dict[str, int]:
    """Failure causes over all rows given.

    With a `failure` column of cause names (results.csv): rollouts per name other than
    "success". With an integer one: rollouts per nonzero code (0 is success), named
    failure_names[code] (else str(code)), e.g. failures.cause_names(cfg).
    Otherwise non-exclusive counts of: failed (not success), diverged, ik (the plan unusable,
    or under "lift" the IK off its tolerance in a failed grasp: a held grasp whose IK missed
    the tolerance is no failure), too_few_contacts (contact_count < config min_contacts, default 4), grasp_invalid,
    perturbation_failed, lift_failed (skipped under protocol "paper"), for the columns present.
    """
    config = dict(config or {})
    n = n_rows(rows)
    if "failure" in rows and np.asarray(rows["failure"]).dtype.kind in "UO":
        names, counts = np.unique(np.asarray(rows["failure"], dtype=str), return_counts=True)
        return {str(k): int(v) for k, v in zip(names, counts) if k not in ("success", "")}
    if "failure" in rows:
        codes = np.asarray(rows["failure"])
        codes = codes[np.isfinite(codes.astype(np.float64))].astype(np.int64)
        out = {}
        for code, count in zip(*np.unique(codes, return_counts=True)):
            code = int(code)
            if code == 0:  # success
                continue
            name = failure_names[code] if failure_names and 0 <= code < len(failure_names) else str(code)
            out[name] = int(count)
        return out
    out = {}
    if "success" in rows:
        out["failed"] = int(n - np.count_nonzero(_bool(rows["success"])))
    if "diverged" in rows:
        out["diverged"] = int(np.count_nonzero(_bool(rows["diverged"])))
    if config.get("protocol") != "paper" and ("ik_converged" in rows or "plan_usable" in rows):
        ik = np.zeros(n, bool)
        if "plan_usable" in rows:
            ik |= ~_bool(rows["plan_usable"])
        if "ik_converged" in rows:
            missed = ~_bool(rows["ik_converged"])
            ik |= missed & ~_bool(rows["success"]) if "success" in rows else missed
        out["ik"] = int(np.count_nonzero(ik))
    if "contact_count" in rows:
        cc = np.asarray(rows["contact_count"], dtype=np.float64)
        out["too_few_contacts"] = int(np.count_nonzero(~(cc >= config.get("min_contacts", 4))))
    for col, name in (("grasp_valid", "grasp_invalid"), ("perturbation_passed", "perturbation_failed"),
                      ("lift_passed", "lift_failed")):
        if col in rows and not (col == "lift_passed" and config.get("protocol") == "paper"):
            out[name] = int(n - np.count_nonzero(_bool(rows[col])))
    return out


def _group_entry(rows: Mapping, config: Mapping, failure_names) -> dict:
    n = n_rows(rows)
    entry = rate_summary(rows["success"]) if "success" in rows else {
        "n": n, "successes": None, "success_rate": None, "ci_low": None, "ci_high": None}
    means, nonfinite = {}, {}
    for name, a in rows.items():
        if name in KEY_COLUMNS or not _numeric(a):
            continue
        means[name], bad = finite_mean(a)
        if bad:
            nonfinite[name] = bad
    entry.update(means=means, nonfinite=nonfinite, failures=failure_counts(rows, config, failure_names))
    return entry


def summarize(rows: Mapping, config, versions: Mapping, device: str, wall_time_s: float,
              rollouts_per_s: float, failure_names: Sequence[str] | None = None) -> dict:
    """The summary.json dict (its keys: docs/usage.md).

    rows: column dict. config: GraspConfig or dict (its min_contacts / protocol feed the failure
    counts). versions: {"mjxgrasp", "mujoco", "mujoco-mjx", "jax", ...}. device: text.
    Keys: config, versions, device, wall_time_s, rollouts_per_s, n_rollouts, overall, sizes.
    Each sizes entry (sorted by x, y, z): size [x, y, z] m, n, successes, success_rate, ci_low,
    ci_high (95% Wilson), parameters {radius, height or scale: value}
    (another shape than the box only), means {column: mean of finite values; bools as fractions},
    nonfinite {column: count of non-finite values, only where > 0}, failures (failure_counts).
    Write it with results.write_json (NaN -> null).
    """
    cfg = asdict(config) if is_dataclass(config) else dict(config or {})
    rows = {k: np.asarray(v) for k, v in rows.items()}
    sizes = []
    if all(c in rows for c in SIZE_COLUMNS) and n_rows(rows):
        unique, inverse = size_groups(np.stack([rows[c] for c in SIZE_COLUMNS], axis=1))
        for g, size in enumerate(unique):
            sel = inverse == g
            entry = {"size": [float(v) for v in size]}
            params = parameter_columns(rows)
            if params:  # another shape than the box: its parameters (radius, height, scale)
                entry["parameters"] = {c: float(rows[c][sel][0]) for c in params}
            entry.update(_group_entry({k: v[sel] for k, v in rows.items()}, cfg, failure_names))
            sizes.append(entry)
    return {
        "config": cfg,
        "versions": dict(versions),
        "device": device,
        "wall_time_s": float(wall_time_s),
        "rollouts_per_s": float(rollouts_per_s),
        "n_rollouts": n_rows(rows),
        "overall": _group_entry(rows, cfg, failure_names),
        "sizes": sizes,
    }


def _pct(x) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{100 * x:.1f}%"


def _mean_std(a, scale: float, digits: int) -> str:
    if a is None:
        return "n/a"
    m, s = finite_mean(a * scale)[0], finite_std(a * scale)
    return "n/a" if not np.isfinite(m) else f"{m:.{digits}f} ± {s:.{digits}f}"


def write_table1(path, rows: Mapping, protocol_label: str) -> Path:
    """Write table1.md: the paper's Table I layout with this run's means (± std over rollouts)
    beside the paper's numbers, then the overall success rate with its 95% Wilson interval."""
    rows = {k: np.asarray(v) for k, v in rows.items()}
    n = n_rows(rows)
    n_sizes = len(size_groups(np.stack([rows[c] for c in SIZE_COLUMNS], axis=1))[0]) \
        if n and all(c in rows for c in SIZE_COLUMNS) else 0
    dist = finger_array(rows, "fingertip_error")
    move = finger_array(rows, "total_movement")
    eff = finger_array(rows, "movement_efficiency")
    reach = finger_array(rows, "reach_success")
    lines = [
        "# Table I: per-finger grasp metrics",
        "",
        f"This run: {n} rollouts, {n_sizes} object size(s), protocol `{protocol_label}`; "
        "mean ± standard deviation over rollouts.",
        "Paper: Table I of \"Contact-based Grasp Control and Inverse Kinematics for a "
        "Five-fingered Robotic Hand\" (PyBullet, YCB cracker box).",
        "",
        "| finger | distance to target (mm) | paper | total movement (mm) | paper "
        "| efficiency | paper | success | paper |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for j, f in enumerate(fingers_of(rows)):
        p = PAPER_TABLE1.get(f)  # the paper's DexHand fingers only
        col = lambda a: None if a is None else a[:, j].astype(np.float64)  # noqa: E731
        if p is None:
            pd = pm = pe = ps = "n/a"
        else:
            pd, pm = f"{p['distance_mm']:.1f}", f"{p['movement_mm']:.1f}"
            pe, ps = f"{p['efficiency']:.3f}", f"{100 * p['success']:.0f}%"
        rs = col(reach)
        lines.append(
            f"| {f} | {_mean_std(col(dist), 1000.0, 1)} | {pd} "
            f"| {_mean_std(col(move), 1000.0, 1)} | {pm} "
            f"| {_mean_std(col(eff), 1.0, 3)} | {pe} "
            f"| {_pct(finite_mean(rs)[0]) if rs is not None else 'n/a'} | {ps} |")
    lines.append("")
    if "success" in rows:
        r = rate_summary(rows["success"])
        lines.append(
            f"**Overall success** (protocol `{protocol_label}`): {_pct(r['success_rate'])} "
            f"({r['successes']} / {r['n']} rollouts), 95% Wilson interval "
            f"[{_pct(r['ci_low'])}, {_pct(r['ci_high'])}].")
    else:
        lines.append("**Overall success**: n/a (no `success` column).")
    lines += ["", "The paper's \"success\" column is reach success (fingertip within 0.1 m of its "
              "target, `reach_success`), not a stability verdict; the overall success is the "
              "protocol's verdict (`success`)."]
    return atomic_write(path, "\n".join(lines) + "\n")


def format_summary(summary: Mapping, max_rows: int = 20) -> str:
    """A short plain-text table of a summary dict: one line per size (at most max_rows, then the
    overall line): size in mm, n, success rate, 95% interval, the largest failure counts."""
    def line(label, e):
        fails = sorted(((v, k) for k, v in (e.get("failures") or {}).items()
                        if v and k != "failed"), reverse=True)[:3]
        ftxt = ", ".join(f"{k} {v}" for v, k in fails) or "-"
        return (f"{label:<22} {e['n']:>7} {_pct(e.get('success_rate')):>8} "
                f"[{_pct(e.get('ci_low'))}, {_pct(e.get('ci_high'))}]".ljust(60) + f" {ftxt}")
    out = [f"{'size (mm)':<22} {'n':>7} {'success':>8} 95% interval".ljust(60) + " failures"]
    sizes = summary.get("sizes", [])
    for e in sizes[:max_rows]:
        out.append(line("x".join(f"{1000 * v:.1f}" for v in e["size"]), e))
    if len(sizes) > max_rows:
        out.append(f"... {len(sizes) - max_rows} more sizes in summary.json")
    out.append(line("all", summary["overall"]))
    return "\n".join(out)
