"""Grasp success against object size: one line per size axis and a 2-D size map, with intervals.

    python experiments/robustness.py --scale small     # CPU, ~5-8 min (one jit compile)
    python experiments/robustness.py --scale full      # GPU: 108 sizes x 500 seeds

One study through mjxgrasp.sweep.run_study (protocol lift) over the union of
  - a 2-D grid over x (grasp axis) and y (width) at the cracker box's height z = 210 mm, which
    holds the x line (y = 158 mm) and the y line (x = 60 mm) through the cracker box, and
  - a z line (height) at the cracker box's x and y.
OUT is a results folder (results.csv, summary.json, table1.md, figures/ from mjxgrasp.report.plots) plus
figures/success_vs_x.png, success_vs_y.png, success_vs_z.png (each axis through the cracker box),
figures/success_xy.png and success_map_xy.png (the 2-D map), and robustness.md with the numbers and
their 95% Wilson intervals.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from mjxgrasp.atomic import atomic_write
from mjxgrasp.config import GraspConfig
from mjxgrasp.constants import CRACKER_BOX_SIZE
from mjxgrasp.report.plots import plot_success_vs_size
from mjxgrasp.report.results import read_results
from mjxgrasp.model.sizespec import parse_sizes
from mjxgrasp.study.session import default_out_dir
from mjxgrasp.sweep import run_study, sigterm_as_interrupt

AXES = ("x", "y", "z")
NAMES = ("x (grasp axis)", "y (width)", "z (height)")
# grid: 2-D x-y grid at z = 210 mm (contains 60 and 158 mm); zline: heights at x = 60, y = 158 mm.
SCALES = {
    "small": dict(grid="grid:x=0.04:0.08:3,y=0.118:0.198:3", zline="grid:z=0.15/0.25",
                  seeds=4, batch_size=11),
    "full": dict(grid="grid:x=0.02:0.12:11,y=0.078:0.238:9", zline="grid:z=0.09:0.27:10",
                 seeds=500, batch_size=1000),
}


def _on_line(sizes: np.ndarray, axis: int) -> np.ndarray:
    """Rows whose other two extents are the cracker box's."""
    others = [i for i in range(3) if i != axis]
    return np.all(np.isclose(sizes[:, others], np.asarray(CRACKER_BOX_SIZE)[others], atol=1e-9), axis=1)


def _subset(rows: dict, sel: np.ndarray) -> dict:
    return {k: np.asarray(v)[sel] for k, v in rows.items()}


def _entries(summary: dict, keep) -> list[dict]:
    return [e for e in summary["sizes"] if keep(np.asarray(e["size"]))]


def report_markdown(summary: dict) -> str:
    """robustness.md: success per size along each axis and over the x-y grid, 95% intervals."""
    lines = ["# Grasp success against object size", "",
             f"Protocol `{summary['config']['protocol']}`, {summary['n_rollouts']} rollouts over "
             f"{len(summary['sizes'])} sizes; success rate with 95% Wilson interval [low, high]. "
             "Cracker box: " + " x ".join(f"{1000 * v:.0f}" for v in CRACKER_BOX_SIZE) + " mm.", ""]
    cracker = np.asarray(CRACKER_BOX_SIZE)
    for a in range(3):
        others = [i for i in range(3) if i != a]
        es = sorted(_entries(summary, lambda s: np.allclose(s[others], cracker[others], atol=1e-9)),
                    key=lambda e: e["size"][a])
        fixed = ", ".join(f"{AXES[i]} = {1000 * cracker[i]:.0f} mm" for i in others)
        lines += [f"## Along {NAMES[a]} ({fixed})", "", f"| {AXES[a]} (mm) | n | success | 95% interval |",
                  "|---|---|---|---|"]
        for e in es:
            mark = " (cracker box)" if np.allclose(e["size"], cracker, atol=1e-9) else ""
            lines.append(f"| {1000 * e['size'][a]:.1f}{mark} | {e['n']} | {100 * e['success_rate']:.1f}% "
                         f"| [{100 * e['ci_low']:.1f}, {100 * e['ci_high']:.1f}] |")
        lines.append("")
    grid = _entries(summary, lambda s: np.isclose(s[2], cracker[2], atol=1e-9))
    xs = sorted({e["size"][0] for e in grid})
    ys = sorted({e["size"][1] for e in grid})
    cell = {(e["size"][0], e["size"][1]): e for e in grid}
    lines += [f"## 2-D map: success (%) over x (columns) and y (rows), z = {1000 * cracker[2]:.0f} mm",
              "", "| y \\ x (mm) | " + " | ".join(f"{1000 * x:.0f}" for x in xs) + " |",
              "|---|" + "---|" * len(xs)]
    for y in ys:
        vals = []
        for x in xs:
            e = cell.get((x, y))
            vals.append("" if e is None else f"{100 * e['success_rate']:.0f} "
                        f"[{100 * e['ci_low']:.0f}-{100 * e['ci_high']:.0f}]")
        lines.append(f"| {1000 * y:.0f} | " + " | ".join(vals) + " |")
    lines += ["", "Figures: figures/success_vs_x.png, success_vs_y.png, success_vs_z.png, "
              "success_xy.png, success_map_xy.png."]
    return "\n".join(lines) + "\n"


def make_figures(out: Path) -> list[Path]:
    """Success against each axis through the cracker box, and the x-y map, into out/figures/."""
    rows = read_results(out)
    sizes = np.stack([rows["size_x"], rows["size_y"], rows["size_z"]], axis=1)
    written = []
    for a in range(3):
        sel = _on_line(sizes, a)
        if sel.any():
            written += plot_success_vs_size(_subset(rows, sel), out / "figures" / f"success_vs_{AXES[a]}.png")
    sel = np.isclose(sizes[:, 2], CRACKER_BOX_SIZE[2], atol=1e-9)
    if sel.any():
        written += plot_success_vs_size(_subset(rows, sel), out / "figures" / "success_xy.png",
                                        out / "figures" / "success_map_xy.png")
    return written


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scale", choices=tuple(SCALES), default="small",
                    help="small: 11 sizes x 4 seeds, CPU in minutes; full: 108 sizes x 500 seeds, GPU")
    ap.add_argument("--out", type=Path, help="output folder (default results/robustness/<timestamp>)")
    ap.add_argument("--resume", action="store_true", help="continue an interrupted run in --out")
    ap.add_argument("--seeds", type=int, help="override the scale's seeds per size")
    ap.add_argument("--batch-size", type=int, help="override the scale's batch size")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    if args.resume and args.out is None:
        ap.error("--resume needs --out DIR")
    if args.seeds is not None and args.seeds < 1:
        ap.error("argument --seeds: must be >= 1")
    if args.batch_size is not None and args.batch_size < 1:
        ap.error("argument --batch-size: must be >= 1")
    scale = SCALES[args.scale]
    sizes = parse_sizes([scale["grid"], scale["zline"]])
    out = args.out or default_out_dir("results/robustness")
    seeds = args.seeds or scale["seeds"]
    print(f"robustness: {len(sizes)} sizes x {seeds} seeds -> {out}", file=sys.stderr)
    try:
        with sigterm_as_interrupt():
            summary = run_study(sizes, seeds, GraspConfig(protocol="lift"), out,
                                args.batch_size or scale["batch_size"], resume=args.resume,
                                progress=not args.no_progress,
                                extra_meta={"experiment": "robustness", "scale": args.scale})
    except KeyboardInterrupt:
        print(f"To finish it: python experiments/robustness.py --scale {args.scale} --out {out} "
              "--resume", file=sys.stderr)
        return 130
    make_figures(out)
    path = atomic_write(out / "robustness.md", report_markdown(summary))
    print(path.read_text())
    print(f"written: {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
