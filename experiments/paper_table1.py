"""Reproduce the paper's Table I and Figs. 1, 3, 4 under both protocols, and compare them.

    python experiments/paper_table1.py --scale small       # CPU, ~6-12 min (two jit compiles)
    python experiments/paper_table1.py --scale full        # GPU: 1000 seeds per protocol

Runs the YCB cracker box with the same seeds twice through mjxgrasp.sweep.run_study:
  OUT/paper/  protocol "paper": the seed paper's Algorithms 1 and 2 with the box on the table
  OUT/lift/   protocol "lift": the box lifted off the table and held through the perturbation
Each is a full results folder (results.csv, summary.json, table1.md, figures/: Fig. 1
per_finger_metrics.png, Fig. 3 trajectories.png, Fig. 4 errors.png). OUT/comparison.md puts the
paper's Table I beside both runs, the success rates with 95% Wilson intervals, and how often the
paper's Algorithm 1 (unit normals), its force-weighted variant and the physical lift verdict disagree.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from mjxgrasp.atomic import atomic_write
from mjxgrasp.report.columns import finger_array
from mjxgrasp.config import GraspConfig
from mjxgrasp.constants import CRACKER_BOX_SIZE, FINGERS
from mjxgrasp.report.tables import PAPER_TABLE1
from mjxgrasp.report.results import read_results
from mjxgrasp.report.stats import finite_mean, rate_summary
from mjxgrasp.study.session import default_out_dir
from mjxgrasp.sweep import run_study, sigterm_as_interrupt

SCALES = {  # seeds per protocol, worlds per batch
    "small": dict(seeds=8, batch_size=8),
    "full": dict(seeds=1000, batch_size=250),
}
PROTOCOLS = ("paper", "lift")


def _pct(r: dict) -> str:
    return (f"{100 * r['success_rate']:.1f}% ({r['successes']}/{r['n']}) "
            f"[{100 * r['ci_low']:.1f}, {100 * r['ci_high']:.1f}]")


def _finger_means(rows, field: str, scale: float) -> list[float]:
    a = finger_array(rows, field)
    if a is None:
        return [float("nan")] * len(FINGERS)
    return [finite_mean(a[:, j].astype(np.float64) * scale)[0] for j in range(len(FINGERS))]


def _alg1_force(rows, cfg: GraspConfig) -> np.ndarray:
    """Algorithm 1 with force-weighted normals, from the saved columns."""
    return ((rows["contact_count"] >= cfg.min_contacts)
            & (rows["contact_spread"] <= cfg.max_spread)
            & (rows["normal_sum_norm_force"] <= cfg.max_normal_sum))


def _crosstab(a: np.ndarray, b: np.ndarray, name_a: str, name_b: str) -> list[str]:
    n = len(a)
    cells = [int(np.sum(a & b)), int(np.sum(a & ~b)), int(np.sum(~a & b)), int(np.sum(~a & ~b))]
    dis = cells[1] + cells[2]
    r = rate_summary(a != b)
    return [f"| {name_a} | {name_b} | {cells[0]} | {cells[1]} | {cells[2]} | {cells[3]} "
            f"| {dis}/{n} = {100 * dis / max(n, 1):.1f}% [{100 * r['ci_low']:.1f}, "
            f"{100 * r['ci_high']:.1f}] |"]


def comparison_markdown(rows: dict, cfgs: dict, out: Path) -> str:
    """comparison.md: Table I (paper vs both protocols), verdicts, and disagreement counts."""
    p, lf = rows["paper"], rows["lift"]
    lines = ["# Table I: the paper against mjxgrasp under both protocols", "",
             f"YCB cracker box {' x '.join(f'{1000 * v:.0f}' for v in CRACKER_BOX_SIZE)} mm, "
             f"{len(p['seed'])} rollouts per protocol (the same seeds). Means over rollouts. "
             "Folders: [paper](paper/table1.md), [lift](lift/table1.md).", "",
             "| finger | metric | paper (PyBullet) | mjxgrasp, protocol paper | mjxgrasp, protocol lift |",
             "|---|---|---|---|---|"]
    metrics = (("distance to target (mm)", "fingertip_error", 1000.0, "distance_mm", 1.0, "{:.1f}"),
               ("total movement (mm)", "total_movement", 1000.0, "movement_mm", 1.0, "{:.1f}"),
               ("efficiency", "movement_efficiency", 1.0, "efficiency", 1.0, "{:.3f}"),
               ("reach success (%)", "reach_success", 100.0, "success", 100.0, "{:.0f}"))
    for label, field, scale, key, pscale, fmt in metrics:
        mp, ml = _finger_means(p, field, scale), _finger_means(lf, field, scale)
        for j, f in enumerate(FINGERS):
            lines.append(f"| {f} | {label} | {fmt.format(PAPER_TABLE1[f][key] * pscale)} "
                         f"| {fmt.format(mp[j])} | {fmt.format(ml[j])} |")
    lines += ["", "## Verdicts (95% Wilson intervals)", "",
              "| verdict | protocol paper | protocol lift |", "|---|---|---|"]
    for label, col in (("success (the protocol's verdict)", "success"),
                       ("Algorithm 1: grasp valid (unit normals)", "grasp_valid"),
                       ("Algorithm 2: perturbation passed", "perturbation_passed"),
                       ("lift passed", "lift_passed"), ("IK converged", "ik_converged"),
                       ("diverged", "diverged")):
        lines.append(f"| {label} | {_pct(rate_summary(p[col]))} | {_pct(rate_summary(lf[col]))} |")
    lines.append(f"| Algorithm 1, force-weighted normals | "
                 f"{_pct(rate_summary(_alg1_force(p, cfgs['paper'])))} | "
                 f"{_pct(rate_summary(_alg1_force(lf, cfgs['lift'])))} |")
    lines += ["", "Under protocol paper the box stays on the table, where a 1 N perturbation "
              "cannot move a 0.411 kg box with friction 1 (static friction ~4 N): Algorithm 2 "
              "passes with or without a grasp. Protocol lift asks the hand to hold it in the air.",
              "", "## Where the verdicts disagree (same seeds)", "",
              "| A | B | A and B | A only | B only | neither | disagree [95% interval] |",
              "|---|---|---|---|---|---|---|"]
    physical = lf["success"]
    lines += _crosstab(lf["grasp_valid"], physical, "Alg. 1 unit normals (lift run)", "lift success")
    lines += _crosstab(_alg1_force(lf, cfgs["lift"]), physical,
                       "Alg. 1 force-weighted (lift run)", "lift success")
    if np.array_equal(p["seed"], lf["seed"]):
        lines += _crosstab(p["success"], physical, "protocol paper success", "protocol lift success")
    lines += ["", "## Figures", ""]
    for proto in PROTOCOLS:
        for fig, name in (("Fig. 1", "per_finger_metrics"), ("Fig. 3", "trajectories"),
                          ("Fig. 4", "errors")):
            if (out / proto / "figures" / f"{name}.png").exists():
                lines.append(f"- {fig}, protocol {proto}: [{name}.png]({proto}/figures/{name}.png)")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scale", choices=tuple(SCALES), default="small",
                    help="small: 8 seeds per protocol, CPU in minutes; full: 1000 seeds, for a GPU")
    ap.add_argument("--out", type=Path, help="output folder (default results/paper_table1/<timestamp>)")
    ap.add_argument("--resume", action="store_true", help="continue an interrupted run in --out")
    ap.add_argument("--seeds", type=int, help="override the scale's seeds per protocol")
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
    seeds = args.seeds or scale["seeds"]
    batch = args.batch_size or scale["batch_size"]
    out = args.out or default_out_dir("results/paper_table1")
    sizes = np.array([CRACKER_BOX_SIZE], dtype=np.float64)
    cfgs, rows = {}, {}
    try:
        with sigterm_as_interrupt():
            for proto in PROTOCOLS:
                cfgs[proto] = GraspConfig(protocol=proto, record_trajectory=True)
                print(f"paper_table1: protocol {proto}, {seeds} seeds -> {out / proto}",
                      file=sys.stderr)
                run_study(sizes, seeds, cfgs[proto], out / proto, batch, resume=args.resume,
                          progress=not args.no_progress,
                          extra_meta={"experiment": "paper_table1", "scale": args.scale})
                rows[proto] = read_results(out / proto)
    except KeyboardInterrupt:
        print(f"To finish it: python experiments/paper_table1.py --scale {args.scale} "
              f"--out {out} --resume", file=sys.stderr)
        return 130
    path = atomic_write(out / "comparison.md", comparison_markdown(rows, cfgs, out))
    print(path.read_text())
    print(f"written: {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
