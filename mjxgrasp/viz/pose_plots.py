"""Figures of an evaluation of generated grasps (python -m mjxgrasp.evaluate), into DIR/figures/:

  success_per_object.png   success rate per (object, scale) with 95% Wilson intervals
  motion_histograms.png    the object's displacement (mm) and rotation (degrees) at the check
                           each direction stopped at, seed 0, all directions pooled (grasps
                           failed unsimulated for penetration left out)
  phases_held.png          phase strips of one held and one dropped grasp: the pregrasp, the
  phases_dropped.png       grasp, the squeeze (lifted, under protocol lift) and the end of the
                           hold in the first failed direction (+x for a held grasp), replayed
                           in MuJoCo C as the C engine runs it (batch/figure_states.py) and
                           rendered headless (viz/offscreen.py: EGL or OSMesa)

Plots use matplotlib's object-oriented API (report/plots.py's helpers); `rows` is results.csv
as report.poses.read_pose_results returns it.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import mujoco
import numpy as np
from matplotlib.figure import Figure

from mjxgrasp.batch.figure_states import replay_phases
from mjxgrasp.batch.poses import scene_of  # the scene evaluate_poses simulates
from mjxgrasp.grasp import schedule
from mjxgrasp.report.plots import no_data, save_figure
from mjxgrasp.report.poses import direction_label, directions_of
from mjxgrasp.report.stats import wilson_interval
from mjxgrasp.viz.offscreen import FreeCamera, Offscreen
from mjxgrasp.viz.strip import phase_strip, pick_examples

WIDTH, HEIGHT = 320, 240  # px per strip panel
HAND_RGBA = (0.72, 0.76, 0.82, 1.0)
OBJECT_RGBA = (0.9, 0.55, 0.15, 1.0)
HIST_RANGE = 3.0  # histograms span 0 .. this x the hold's limit; larger values in the last bin


def plot_success_per_object(rows: Mapping, path) -> Path:
    """Success rate (%) per (object, scale) with 95% Wilson intervals, in order of appearance."""
    paths = np.asarray(rows.get("obj_path", []), str)
    scales = np.asarray(rows.get("obj_scale", []), np.float64)
    ok = np.asarray(rows.get("success", []), bool)
    keys = list(dict.fromkeys(zip(paths.tolist(), scales.tolist())))
    fig = Figure(figsize=(max(5.0, 0.6 * len(keys) + 2.5), 4.2), layout="constrained")
    ax = fig.subplots()
    if not keys:
        no_data(ax, "grasps")
        return save_figure(fig, path)
    n = np.array([np.sum((paths == p) & (scales == s)) for p, s in keys])
    k = np.array([np.sum(ok & (paths == p) & (scales == s)) for p, s in keys])
    lo, hi = wilson_interval(k, n)
    rate = k / n
    x = np.arange(len(keys))
    ax.errorbar(x, 100 * rate, yerr=100 * np.stack([rate - lo, hi - rate]), fmt="o", capsize=3,
                ms=5)
    for xi, r, m in zip(x, rate, n):
        ax.annotate(f"n={m}", (xi, 100 * r), textcoords="offset points", xytext=(6, 4),
                    fontsize=7, color="0.3")
    labels = [f"{os.path.basename(p) or p}\nx{s:g}" for p, s in keys]
    ax.set_xticks(x, labels, rotation=30 if len(keys) > 6 else 0, fontsize=8)
    ax.set_xlim(-0.7, len(keys) - 0.3)
    ax.set_ylim(-3, 103)
    ax.set_ylabel("success rate (%)")
    ax.set_xlabel("object, scale")
    ax.grid(alpha=0.3)
    ax.set_title(f"Success per object and scale\n{int(n.sum())} grasps, seed 0, 95% Wilson "
                 "intervals", fontsize=10)
    return save_figure(fig, path)


def plot_motion_histograms(rows: Mapping, path, max_translation: float,
                           max_rotation: float) -> Path:
    """Histograms of displacement_<d> (mm) and rotation_<d> (degrees), all directions pooled,
    of the simulated grasps; the hold's limits max_translation m and max_rotation degrees
    drawn as lines, values beyond HIST_RANGE x the limit counted in the last bin."""
    fig = Figure(figsize=(10, 3.8), layout="constrained")
    axes = fig.subplots(1, 2)
    sim = np.asarray(rows.get("cause", []), str) != "penetration"
    labels = directions_of(rows)
    for ax, (field, scale, unit, limit) in zip(axes, (
            ("displacement", 1000.0, "mm", max_translation * 1000.0),
            ("rotation", 1.0, "degrees", max_rotation))):
        data = [np.asarray(rows[f"{field}_{d}"], np.float64)[sim] for d in labels]
        v = np.concatenate(data) * scale if data else np.zeros(0)
        v = v[np.isfinite(v)]
        if not v.size:
            no_data(ax, f"{field} (no simulated grasp)")
            continue
        top = HIST_RANGE * limit
        ax.hist(np.clip(v, 0.0, top), bins=30, range=(0.0, top), color="#4c72b0")
        ax.axvline(limit, color="#d62728", lw=1.2, label=f"limit {limit:g} {unit}")
        ax.set_xlabel(f"object {field} at the last check ({unit}; >= {top:g} in the last bin)")
        ax.set_ylabel("directions")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(f"Object motion in the hold, seed 0, {int(sim.sum())} simulated grasps x "
                 f"{len(labels)} direction(s) pooled", fontsize=11)
    return save_figure(fig, path)


def _direction(rows: Mapping, i: int) -> int:
    """The direction index to hold row i in: its first failed one, else +x (fc) or 0 (lift)."""
    labels = directions_of(rows)
    passed = np.array([bool(rows[f"passed_{d}"][i]) for d in labels])
    if len(labels) != 6:
        return 0
    if not passed.all():
        return int(np.argmin(passed))
    return [direction_label(n) for n in schedule.DIRECTION_NAMES].index("px")


def _picture_model(scene) -> mujoco.MjModel:
    """A copy of the scene's model coloured for pictures (the object OBJECT_RGBA, the hand
    HAND_RGBA) under a brighter headlight; the scene's own model is left as it is."""
    m = scene.mj_model.__copy__()
    m.geom_rgba[scene.hand_geoms] = HAND_RGBA
    m.geom_rgba[scene.object_geoms] = OBJECT_RGBA
    m.vis.headlight.ambient[:] = 0.35
    m.vis.headlight.diffuse[:] = 0.75
    return m


def _frames(scene, states) -> list[np.ndarray]:
    m = _picture_model(scene)
    d = mujoco.MjData(m)
    d.qpos[:] = states[1][1]  # the camera is aimed at the grasp pose's hand and object
    mujoco.mj_forward(m, d)
    centre = d.xipos[scene.obj_body].copy()
    reach = np.linalg.norm(d.geom_xpos[scene.hand_geoms] - centre, axis=1).max(initial=0.0)
    distance = 2.5 * max(reach + float(scene.radius), 0.05)
    with Offscreen(m, WIDTH, HEIGHT, FreeCamera(centre, distance)) as cam:
        return [cam.rgb_at(m, q) for _, q in states]


def write_phase_strips(out_dir, rows: Mapping, grasps, hand, cfg) -> list[Path]:
    """out_dir/phases_held.png and phases_dropped.png: the first held grasp of `rows` and the
    first failed one that was simulated (else the first failed one); grasps: the
    GraspSet the rows came from (matched by source and index), hand: the MJCF path, cfg: the
    PoseConfig. Raises offscreen.RenderError without OpenGL. Returns the paths written."""
    where = {(str(s), int(i)): k for k, (s, i) in enumerate(zip(grasps.source, grasps.index))}
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    simulated = np.asarray(rows.get("cause", []), str) != "penetration"
    for i, held in pick_examples(rows.get("success", []), prefer=simulated):
        k = where.get((str(rows["source"][i]), int(rows["index"][i])))
        if k is None:
            continue
        one = grasps.take([k])
        scene = scene_of(hand, one.obj_path[0], one.obj_scale[0], cfg)
        states = replay_phases(scene, one, cfg, _direction(rows, i))
        cause = str(rows["cause"][i])
        verdict = "held" if bool(rows["success"][i]) else f"failed: {cause}"
        if cause == "penetration":
            verdict += " (not simulated; replayed for the picture)"
        title = (f"{os.path.basename(str(rows['obj_path'][i]))} x{float(rows['obj_scale'][i]):g}"
                 f", {os.path.basename(str(rows['source'][i]))} #{int(rows['index'][i])}: "
                 f"{verdict}")
        img = phase_strip(_frames(scene, states), [n for n, _ in states], title,
                          bool(rows["success"][i]))
        path = out_dir / f"phases_{'held' if held else 'dropped'}.png"
        img.save(path, optimize=True)
        written.append(path)
    return written


def write_figures(out_dir, rows: Mapping, cfg) -> list[Path]:
    """figures/success_per_object.png and motion_histograms.png of results.csv's rows."""
    fig_dir = Path(out_dir) / "figures"
    return [plot_success_per_object(rows, fig_dir / "success_per_object.png"),
            plot_motion_histograms(rows, fig_dir / "motion_histograms.png",
                                   cfg.max_translation, cfg.max_rotation)]


__all__: Sequence[str] = ("plot_success_per_object", "plot_motion_histograms",
                          "write_phase_strips", "write_figures")
