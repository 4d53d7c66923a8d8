"""Both grasp strategies against the contact's friction and the box's thickness (issue 15).

    python experiments/friction_study.py --seeds 8 --out results/friction_study

Three studies on the lift protocol (CPU or GPU; impl from GraspConfig's default):
  spin/roll  torsional and rolling friction together (m), from the paper's 0.1 down to 0.0005,
             at sliding friction 0.3, 0.5 and 1.0, on the cracker box
  thickness  boxes 30-100 mm thick (x), 0.158 x 0.210 m otherwise, MuJoCo's default torsional
             and rolling friction (0.005, 0.0001 m)
For each cell: successes of `--seeds` seeds with the 95% Wilson interval (mjxgrasp.report.stats), the
median over held grasps of the smallest force margin (N) and of Q1. Friction is traced, so each
strategy compiles once. Writes OUT/friction_study.json, OUT/friction_study.md and
OUT/friction_study.png (a figure per study, both strategies).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

import mjxgrasp as mg
from mjxgrasp.report.stats import wilson_interval

STRATEGIES = ("thumb_over", "opposition")
SPIN = (0.1, 0.01, 0.0005)  # m, torsional = rolling friction
SLIDING = (0.3, 0.5, 1.0)
THICKNESS = (0.03, 0.04, 0.05, 0.06, 0.07, 0.08, 0.09, 0.10)  # m
MUJOCO_DEFAULT = dict(torsional_friction=0.005, rolling_friction=0.0001)


def cell(res: dict) -> dict:
    """Summary of one cell's results (GraspResult.to_numpy())."""
    ok = np.asarray(res["success"], bool)
    lo, hi = wilson_interval(int(ok.sum()), ok.size)
    margin = np.asarray(res["force_margin"]).min(axis=1)
    return dict(n=int(ok.size), held=int(ok.sum()), ci_low=float(lo), ci_high=float(hi),
                min_force_margin_n=float(np.median(margin[ok])) if ok.any() else None,
                q1=float(np.median(res["q1"][ok])) if ok.any() else None,
                failures=sorted({mg.FAILURE_CAUSES[c] for c in res["failure"][~ok]}))


def run_study(scene, seeds: int) -> dict:
    box = np.array(mg.CRACKER_BOX_SIZE)
    out = {"spin": [], "thickness": []}
    for strategy in STRATEGIES:
        base = mg.GraspConfig(grasp_strategy=strategy)
        for mu in SLIDING:
            for spin in SPIN:
                cfg = base.replace(friction=mu, torsional_friction=spin, rolling_friction=spin)
                r = mg.evaluate_grasp(scene, np.tile(box, (seeds, 1)), np.arange(seeds), cfg)
                out["spin"].append(dict(strategy=strategy, friction=mu, spin=spin,
                                        **cell(r.to_numpy())))
                print(out["spin"][-1], flush=True)
        sizes = np.array([[w, box[1], box[2]] for w in THICKNESS])
        r = mg.evaluate_grasp(scene, sizes, np.zeros(len(sizes), int),
                              base.replace(**MUJOCO_DEFAULT)).to_numpy()
        for i, w in enumerate(THICKNESS):
            out["thickness"].append(dict(strategy=strategy, thickness=w,
                                         **cell({k: v[i:i + 1] for k, v in r.items()})))
            print(out["thickness"][-1], flush=True)
    return out


def table(out: dict) -> str:
    lines = ["| strategy | sliding | torsional = rolling, m | held | 95% interval | min force margin, N | Q1 |",
             "|---|---|---|---|---|---|---|"]
    for c in out["spin"]:
        fm = "" if c["min_force_margin_n"] is None else f"{c['min_force_margin_n']:.1f}"
        q1 = "" if c["q1"] is None else f"{c['q1']:.3f}"
        lines.append(f"| {c['strategy']} | {c['friction']} | {c['spin']} | {c['held']}/{c['n']} | "
                     f"{100 * c['ci_low']:.0f}-{100 * c['ci_high']:.0f}% | {fm} | {q1} |")
    lines += ["", "| strategy | thickness, m | held | min force margin, N | Q1 |", "|---|---|---|---|---|"]
    for c in out["thickness"]:
        fm = "" if c["min_force_margin_n"] is None else f"{c['min_force_margin_n']:.1f}"
        q1 = "" if c["q1"] is None else f"{c['q1']:.3f}"
        lines.append(f"| {c['strategy']} | {c['thickness']} | {c['held']}/{c['n']} | {fm} | {q1} |")
    return "\n".join(lines) + "\n"


def figure(out: dict, path: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 3.6))
    axes = fig.subplots(1, 3)
    style = {"thumb_over": dict(color="tab:blue", marker="o"),
             "opposition": dict(color="tab:red", marker="s")}
    for strategy in STRATEGIES:
        for mu, ls in zip(SLIDING, (":", "--", "-")):
            cs = [c for c in out["spin"] if c["strategy"] == strategy and c["friction"] == mu]
            x = [c["spin"] for c in cs]
            rate = np.array([c["held"] / c["n"] for c in cs])
            err = np.array([[r - c["ci_low"], c["ci_high"] - r] for r, c in zip(rate, cs)]).T
            axes[0].errorbar(x, rate, yerr=err, ls=ls, capsize=2, label=f"{strategy}, μ={mu}",
                             **style[strategy])
            fm = [c["min_force_margin_n"] or 0.0 for c in cs]
            axes[1].plot(x, fm, ls=ls, **style[strategy])
        cs = [c for c in out["thickness"] if c["strategy"] == strategy]
        axes[2].plot([1000 * c["thickness"] for c in cs], [c["held"] / c["n"] for c in cs],
                     label=strategy, **style[strategy])
    for ax in axes[:2]:
        ax.set_xscale("log")
        ax.set_xlabel("torsional = rolling friction, m")
    axes[0].set_ylabel("held (95% Wilson)")
    axes[1].set_ylabel("median smallest force margin, N")
    axes[2].set_xlabel("box thickness, mm (MuJoCo default spin/roll)")
    axes[2].set_ylabel("held")
    axes[0].legend(fontsize=6)
    axes[2].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, default=8, help="seeds per friction cell")
    p.add_argument("--out", type=Path, default=Path("results/friction_study"))
    p.add_argument("--replot", action="store_true", help="only redraw from OUT's JSON")
    a = p.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    js = a.out / "friction_study.json"
    if a.replot:
        out = json.loads(js.read_text())
    else:
        out = run_study(mg.load_scene(), a.seeds)
        js.write_text(json.dumps(out, indent=1))
    (a.out / "friction_study.md").write_text(table(out))
    figure(out, a.out / "friction_study.png")
    print(table(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
