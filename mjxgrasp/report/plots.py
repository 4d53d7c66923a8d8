"""Figures of a results folder (PNG, into DIR/figures/), from results.csv and trajectories.npz.

Uses matplotlib's object-oriented Figure API (Agg rendering, no pyplot), so it runs headless
and never changes the process-wide matplotlib backend; figures are freed when they go out of scope.
"""

from __future__ import annotations

import sys
import warnings
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from mjxgrasp.report.columns import (AXES, PARAMETER_COLUMNS, SIZE_COLUMNS, finger_array,
                                     finger_axis_array, fingers_of, n_rows,
                                     parameter_columns)
from mjxgrasp.report.results import read_results, read_trajectories
from mjxgrasp.report.stats import finite_mean, finite_std, size_groups, wilson_interval
from mjxgrasp.report.tables import PAPER_TABLE1

DPI = 110
FINGER_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd")
AXIS_COLORS = ("#4c72b0", "#dd8452", "#55a868")
AXIS_LABELS = ("x (grasp axis)", "y (width)", "z (height)")


def save_figure(fig: Figure, path) -> Path:
    """fig written to path (PNG at DPI, its folder made); returns path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    return path


def no_data(ax, what: str) -> None:
    """ax left blank but for the text 'no <what>'."""
    ax.text(0.5, 0.5, f"no {what}", ha="center", va="center", transform=ax.transAxes, color="0.4")
    ax.set_xticks([])
    ax.set_yticks([])


def _finite(a) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64).reshape(-1)
    return a[np.isfinite(a)]


def plot_per_finger_metrics(rows: Mapping, path) -> Path:
    """Paper Fig. 1: per finger, this run's mean (± std) beside the paper's Table I value of
    distance to target (mm), total movement (mm), efficiency, and reach success (%)."""
    panels = (("fingertip_error", "distance to target (mm)", 1000.0, "distance_mm", 1.0),
              ("total_movement", "total movement (mm)", 1000.0, "movement_mm", 1.0),
              ("movement_efficiency", "movement efficiency", 1.0, "efficiency", 1.0),
              ("reach_success", "reach success (%)", 100.0, "success", 100.0))
    fig = Figure(figsize=(13, 3.6), layout="constrained")
    axes = fig.subplots(1, 4)
    fingers = fingers_of(rows)
    x = np.arange(len(fingers))
    w = 0.38
    colors = [FINGER_COLORS[j % len(FINGER_COLORS)] for j in range(len(fingers))]
    for ax, (field, label, scale, paper_key, paper_scale) in zip(axes, panels):
        a = finger_array(rows, field)
        # the paper's Table I has the DexHand's fingers only: another hand's get no paper bar
        paper = [PAPER_TABLE1[f][paper_key] * paper_scale if f in PAPER_TABLE1 else np.nan
                 for f in fingers]
        ax.bar(x + w / 2, paper, w, color="white", edgecolor="0.35", hatch="//", label="paper")
        if a is not None and a.shape[0]:
            a = a.astype(np.float64) * scale
            means = [finite_mean(a[:, j])[0] for j in range(len(fingers))]
            stds = [finite_std(a[:, j]) for j in range(len(fingers))]
            ax.bar(x - w / 2, means, w, yerr=None if field == "reach_success" else stds,
                   color=colors, capsize=3, label="this run")
        else:
            ax.text(0.5, 0.9, "no data for this run", ha="center", transform=ax.transAxes, color="0.4")
        ax.set_xticks(x, fingers, rotation=30)
        ax.set_title(label, fontsize=10)
        if field == "movement_efficiency":
            ax.set_ylim(0, 1.1)
        if field == "reach_success":
            ax.set_ylim(0, 110)
    axes[0].legend(fontsize=8, loc="upper right")
    fig.suptitle(f"Per-finger metrics ({n_rows(rows)} rollouts; hatched: paper's Table I)", fontsize=11)
    return save_figure(fig, path)


def plot_trajectories(traj: Mapping, path, n_examples: int = 3) -> Path:
    """Paper Fig. 3: fingertip x, y, z (mm) over the closing phase (steps), per finger: the mean
    over stored rollouts (thick) and n_examples single rollouts (thin).
    traj["trajectory"]: (M, T, F, 3) m; traj["fingers"]: their names (default their indices)."""
    t = np.asarray(traj["trajectory"], dtype=np.float64) * 1000.0
    fingers = ([str(f) for f in traj["fingers"]] if "fingers" in traj
               else [f"finger {j}" for j in range(t.shape[2])])
    m, steps = t.shape[0], np.arange(t.shape[1])
    fig = Figure(figsize=(13, 3.8), layout="constrained")
    axes = fig.subplots(1, 3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN slices of diverged rollouts
        mean = np.nanmean(t, axis=0)
    for k, ax in enumerate(axes):
        for j, f in enumerate(fingers):
            color = FINGER_COLORS[j % len(FINGER_COLORS)]
            for e in range(min(n_examples, m)):
                ax.plot(steps, t[e, :, j, k], color=color, lw=0.7, alpha=0.35)
            ax.plot(steps, mean[:, j, k], color=color, lw=2.0, label=f)
        ax.set_xlabel("step")
        ax.set_ylabel(f"fingertip {AXES[k]} (mm)")
        ax.set_title(AXIS_LABELS[k], fontsize=10)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"Fingertip trajectories: mean of {m} rollouts (thick), "
                 f"{min(n_examples, m)} examples (thin)", fontsize=11)
    return save_figure(fig, path)


def plot_errors(rows: Mapping, path) -> Path:
    """Paper Fig. 4: box plot of the signed per-axis error p_final - p_target (mm) per finger,
    and mean ± std of the distance to target (mm) per finger."""
    fig = Figure(figsize=(12, 4), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2, width_ratios=(1.6, 1))
    fingers = fingers_of(rows)
    n = len(fingers)
    xyz = finger_axis_array(rows, "fingertip_error_xyz")
    if xyz is not None and xyz.shape[0]:
        xyz = xyz.astype(np.float64) * 1000.0
        for k in range(3):
            data = [_finite(xyz[:, j, k]) for j in range(n)]
            pos = np.arange(n) + (k - 1) * 0.27
            keep = [i for i, d in enumerate(data) if d.size]
            if not keep:
                continue
            bp = ax1.boxplot([data[i] for i in keep], positions=pos[keep], widths=0.22,
                             patch_artist=True, showfliers=True, flierprops={"markersize": 2},
                             medianprops={"color": "black"})
            for box in bp["boxes"]:
                box.set_facecolor(AXIS_COLORS[k])
            ax1.plot([], [], "s", color=AXIS_COLORS[k], label=AXES[k])
        ax1.axhline(0.0, color="0.5", lw=0.8)
        ax1.set_xticks(np.arange(n), fingers)
        ax1.set_ylabel("error p_final - p_target (mm)")
        ax1.legend(title="axis", fontsize=8)
    else:
        no_data(ax1, "per-axis errors (fingertip_error_xyz)")
    ax1.set_title("per-axis fingertip error", fontsize=10)
    dist = finger_array(rows, "fingertip_error")
    if dist is not None and dist.shape[0]:
        dist = dist.astype(np.float64) * 1000.0
        means = [finite_mean(dist[:, j])[0] for j in range(n)]
        stds = [finite_std(dist[:, j]) for j in range(n)]
        ax2.bar(np.arange(n), means, yerr=stds, capsize=4, color=[FINGER_COLORS[j % len(FINGER_COLORS)] for j in range(n)])
        ax2.set_xticks(np.arange(n), fingers)
        ax2.set_ylabel("distance to target (mm)")
    else:
        no_data(ax2, "distances (fingertip_error)")
    ax2.set_title("distance to target, mean ± std", fontsize=10)
    return save_figure(fig, path)


def _plot_axes(rows: Mapping) -> tuple[list[str], list[tuple[str, float, str]]]:
    """The columns success is plotted against and their (label, factor, unit): a shape's
    parameters (radius, height, mesh scale) where results.csv has them, else the box's sides."""
    params = parameter_columns(rows)
    if params:
        return params, [PARAMETER_COLUMNS[c] for c in params]
    return list(SIZE_COLUMNS), [(f"object size {a}", 1000.0, "mm") for a in AXIS_LABELS]


def _fmt(v: float, axis: tuple[str, float, str], digits: int = 1) -> str:
    _, factor, unit = axis
    return f"{factor * v:.{digits}f}" + (f" {unit}" if unit else "")


def _size_stats(rows: Mapping, cols):
    sizes = np.stack([np.asarray(rows[c], dtype=np.float64) for c in cols], axis=1)
    unique, inverse = size_groups(sizes)
    success = np.asarray(rows["success"])
    success = success if success.dtype.kind == "b" else np.nan_to_num(success.astype(np.float64)) > 0.5
    n = np.bincount(inverse, minlength=len(unique))
    k = np.bincount(inverse, weights=success, minlength=len(unique))
    low, high = wilson_interval(k, n)
    return unique, n, k / np.maximum(n, 1), np.atleast_1d(low), np.atleast_1d(high)


def _axis_title(axis: tuple[str, float, str]) -> str:
    return axis[0] + (f" ({axis[2]})" if axis[2] else "")


def plot_success_vs_size(rows: Mapping, path, map_path=None) -> list[Path]:
    """Success rate with 95% Wilson intervals against object size, or against the shape's
    parameters (radius, height, mesh scale) for a study of another shape than the box. One
    varying axis: against it; two: against the first, one line per value of the second, plus a
    heat map at map_path (if given); one size or three varying axes: against the size index."""
    fig = Figure(figsize=(7, 4.2), layout="constrained")
    ax = fig.subplots()
    written = []
    if "success" not in rows or n_rows(rows) == 0:
        no_data(ax, "success data")
        return [save_figure(fig, path)]
    cols, axes = _plot_axes(rows)
    unique, n, rate, low, high = _size_stats(rows, cols)
    varying = [i for i in range(len(cols)) if len(np.unique(unique[:, i])) > 1]

    def errbar(xs, sel, **kw):
        ax.errorbar(xs, 100 * rate[sel], yerr=100 * np.stack([rate[sel] - low[sel], high[sel] - rate[sel]]),
                    fmt="o-", capsize=3, ms=4, **kw)

    if len(varying) in (1, 2):
        a = varying[0]
        if len(varying) == 1:
            errbar(axes[a][1] * unique[:, a], np.arange(len(unique)))
        else:
            b = varying[1]
            values = np.unique(unique[:, b])
            for v in values:
                sel = np.nonzero(unique[:, b] == v)[0]
                errbar(axes[a][1] * unique[sel, a], sel, label=f"{axes[b][0]} = {_fmt(v, axes[b])}")
            if len(values) <= 8:
                ax.legend(fontsize=8)
        ax.set_xlabel(_axis_title(axes[a]))
    else:
        idx = np.arange(len(unique))
        errbar(idx, idx)
        if len(unique) <= 20:
            labels = ["×".join(f"{f * v:.3g}" for v, (_, f, _) in zip(s, axes)) for s in unique]
            ax.set_xticks(idx, labels, rotation=30 if len(unique) > 1 else 0, fontsize=8)
        names = " × ".join(a[0].removeprefix("object size ").split(" (")[0] for a in axes)
        ax.set_xlabel(f"{names} ({axes[0][2]})" if axes[0][2] else names)
        if len(unique) == 1:
            ax.set_xlim(-1, 1)
    ax.set_ylim(-3, 103)
    ax.set_ylabel("success rate (%)")
    ax.grid(alpha=0.3)
    what = "object size" if cols == list(SIZE_COLUMNS) else " and ".join(a[0] for a in axes)
    ax.set_title(f"Success rate vs {what} ({int(n.sum())} rollouts, 95% Wilson intervals)",
                 fontsize=10)
    written.append(save_figure(fig, path))
    if len(varying) == 2 and map_path is not None:
        written.append(_plot_success_map(unique, rate, n, [axes[i] for i in varying], varying,
                                         map_path))
    return written


def _plot_success_map(unique, rate, n, axes, varying, path) -> Path:
    a, b = varying
    xs, ys = np.unique(unique[:, a]), np.unique(unique[:, b])
    grid = np.full((len(ys), len(xs)), np.nan)
    for s, r in zip(unique, rate):  # sizes sharing (a, b) but differing elsewhere cannot occur here
        grid[np.searchsorted(ys, s[b]), np.searchsorted(xs, s[a])] = r
    fig = Figure(figsize=(1.2 + 0.55 * max(len(xs), 5), 1.2 + 0.45 * max(len(ys), 5)), layout="constrained")
    ax = fig.subplots()
    im = ax.imshow(100 * grid, origin="lower", vmin=0, vmax=100, cmap="viridis", aspect="auto")
    fig.colorbar(im, ax=ax, label="success rate (%)")
    ax.set_xticks(np.arange(len(xs)), [f"{axes[0][1] * v:.3g}" for v in xs], fontsize=8)
    ax.set_yticks(np.arange(len(ys)), [f"{axes[1][1] * v:.3g}" for v in ys], fontsize=8)
    ax.set_xlabel(_axis_title(axes[0]))
    ax.set_ylabel(_axis_title(axes[1]))
    if len(xs) * len(ys) <= 144:
        for i in range(len(ys)):
            for j in range(len(xs)):
                if np.isfinite(grid[i, j]):
                    ax.text(j, i, f"{100 * grid[i, j]:.0f}", ha="center", va="center", fontsize=7,
                            color="white" if grid[i, j] < 0.6 else "black")
    per_size = f"{int(n.min())}" if n.min() == n.max() else f"{int(n.min())}-{int(n.max())}"
    ax.set_title(f"Success rate (%), {per_size} rollouts per size", fontsize=10)
    return save_figure(fig, path)


def make_all(out_dir, *, strict: bool = False) -> list[Path]:
    """Write every figure of a results folder into out_dir/figures/ and return their paths:
    per_finger_metrics.png, trajectories.png (only with trajectories.npz), errors.png,
    success_vs_size.png, success_map.png (2-D size grids). A figure that fails is reported as a
    warning and skipped, unless strict=True (then the error propagates)."""
    out_dir = Path(out_dir)
    fig_dir = out_dir / "figures"
    rows = read_results(out_dir)
    traj = read_trajectories(out_dir)
    jobs = [
        ("per_finger_metrics.png", lambda: [plot_per_finger_metrics(rows, fig_dir / "per_finger_metrics.png")]),
        ("errors.png", lambda: [plot_errors(rows, fig_dir / "errors.png")]),
        ("success_vs_size.png", lambda: plot_success_vs_size(
            rows, fig_dir / "success_vs_size.png", fig_dir / "success_map.png")),
    ]
    if traj is not None and "trajectory" in traj and traj["trajectory"].shape[0]:
        jobs.insert(1, ("trajectories.png", lambda: [plot_trajectories(traj, fig_dir / "trajectories.png")]))
    else:
        print(f"mjxgrasp.report.plots: no trajectories in {out_dir} (run with record_trajectory=True); "
              "skipping trajectories.png", file=sys.stderr)
    written: list[Path] = []
    for name, job in jobs:
        try:
            written += job()
        except Exception as exc:  # a broken figure must not lose the rest of the run's output
            if strict:
                raise
            warnings.warn(f"mjxgrasp.report.plots: could not draw {name}: {exc!r}")
    return written
