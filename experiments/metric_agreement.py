"""Do the cheap grasp metrics predict the simulated verdict? ROC curves and AUCs over a study.

    python experiments/metric_agreement.py --results results/robustness     # an existing study
    python experiments/metric_agreement.py --scale small --out results/agreement   # run one first
    python experiments/metric_agreement.py --physical --out results/metric_physical  # issue 15

--physical runs a study whose failures are physical, not the IK's (the robustness grid's are
mostly `ik`): the opposition grasp on the cracker box across sliding friction and object mass
(PHYSICAL_OPPOSITION: it slips out in the lift where friction is low or the box heavy), and the
thumb-over grasp across torsional = rolling friction (PHYSICAL_THUMB_OVER: it holds only near
the paper's 0.1 m), --seeds each, with the force test; MuJoCo's default spin and roll friction
for the opposition cells. Rows are written to OUT/physical_rows.npz after every cell.

Scores (higher = predicted to hold), each against the study's `success`:
  q1                  Ferrari-Canny epsilon of the judged contacts (analytic, point contacts)
  -normal_sum_norm    the paper's Algorithm 1 quantity (lower normal sum = "better")
  contact_count       hand-object contacts at the judged grasp
  grasp_valid         Algorithm 1's bit (a single-threshold ROC)
  force_margin_min    smallest of the six force margins (simulated after the protocol, N)
The AUC is the probability that a random success scores above a random failure (ties count 1/2);
0.5 is chance. Writes OUT/metric_agreement.md and .json and OUT/figures/metric_roc.png.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from mjxgrasp.atomic import atomic_write  # noqa: E402
from mjxgrasp.report.columns import DIRECTION_LABELS  # noqa: E402
from mjxgrasp.report.results import read_results  # noqa: E402
from mjxgrasp.report.stats import auc, roc_curve  # noqa: E402


PHYSICAL_OPPOSITION = [(mu, kg) for mu in (0.1, 0.15, 0.2, 0.3) for kg in (0.411, 2.0, 4.0)]
PHYSICAL_THUMB_OVER = [(mu, spin) for mu in (0.5, 1.0) for spin in (0.1, 0.03, 0.01)]


def physical_study(out: Path, seeds: int) -> dict:
    """Run the --physical cells; returns the results columns (flatten_result) of every rollout
    plus `strategy`, `friction`, `mass` and `spin` columns."""
    import mjxgrasp as mg
    from mjxgrasp.report.columns import flatten_result

    scene = mg.load_scene()
    box = np.tile(np.asarray(mg.CRACKER_BOX_SIZE), (seeds, 1))
    cells = ([("opposition", mu, kg, 0.005) for mu, kg in PHYSICAL_OPPOSITION]
             + [("thumb_over", mu, 0.411, spin) for mu, spin in PHYSICAL_THUMB_OVER])
    cols: dict[str, list] = {}
    for strategy, mu, kg, spin in cells:
        cfg = mg.GraspConfig(grasp_strategy=strategy, friction=mu, object_mass=kg,
                             torsional_friction=spin,
                             rolling_friction=0.0001 if strategy == "opposition" else spin)
        res = mg.evaluate_grasp(scene, box, np.arange(seeds), cfg)
        c, _ = flatten_result(res, box, np.arange(seeds), fingers=scene.hand.fingers)
        c.update(strategy=np.full(seeds, strategy), friction=np.full(seeds, mu),
                 mass=np.full(seeds, kg), spin=np.full(seeds, spin))
        for k, v in c.items():
            cols.setdefault(k, []).append(v)
        held = int(np.sum(c["success"]))
        causes = sorted({mg.FAILURE_CAUSES[f] for f in c["failure"][~c["success"]]})
        print(f"{strategy} mu={mu} mass={kg} spin={spin}: {held}/{seeds} held {causes}", flush=True)
        np.savez(out / "physical_rows.npz", **{k: np.concatenate(v) for k, v in cols.items()})
    return {k: np.concatenate(v) for k, v in cols.items()}


def scores(rows) -> dict[str, np.ndarray]:
    """name -> (N,) score from a results column dict (missing columns are skipped)."""
    out = {}
    if "q1" in rows:
        out["q1"] = np.asarray(rows["q1"], float)
    if "normal_sum_norm" in rows:
        out["-normal_sum_norm"] = -np.asarray(rows["normal_sum_norm"], float)
    if "contact_count" in rows:
        out["contact_count"] = np.asarray(rows["contact_count"], float)
    if "grasp_valid" in rows:
        out["grasp_valid"] = np.asarray(rows["grasp_valid"], float)
    cols = [f"force_margin_{d}" for d in DIRECTION_LABELS]
    if all(c in rows for c in cols):
        out["force_margin_min"] = np.min([np.asarray(rows[c], float) for c in cols], axis=0)
    return out


def agreement(rows) -> dict:
    label = np.asarray(rows["success"]).astype(bool)
    table = {}
    for name, s in scores(rows).items():
        table[name] = dict(auc=auc(s, label), n=int(np.isfinite(s).sum()),
                           mean_success=float(np.nanmean(s[label])) if label.any() else None,
                           mean_failure=float(np.nanmean(s[~label])) if (~label).any() else None)
    return dict(n=int(label.size), successes=int(label.sum()), metrics=table)


def plot(rows, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    label = np.asarray(rows["success"]).astype(bool)
    fig, ax = plt.subplots(figsize=(5, 5))
    for name, s in scores(rows).items():
        fpr, tpr = roc_curve(s, label)
        ax.plot(fpr, tpr, drawstyle="steps-post", label=f"{name} (AUC {auc(s, label):.2f})")
    ax.plot([0, 1], [0, 1], ":", color="grey", lw=1)
    ax.set(xlabel="false positive rate", ylabel="true positive rate", xlim=(0, 1), ylim=(0, 1),
           title=f"metrics vs simulated verdict ({label.sum()}/{label.size} held)")
    ax.legend(loc="lower right", fontsize=8)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write(rows, out: Path) -> dict:
    res = agreement(rows)
    lines = [f"# Metric agreement with the simulated verdict\n",
             f"{res['n']} rollouts, {res['successes']} held.\n",
             "| score | AUC | mean (held) | mean (failed) |", "|---|---|---|---|"]
    for name, e in res["metrics"].items():
        f = lambda v: "n/a" if v is None or not np.isfinite(v) else f"{v:.4g}"  # noqa: E731
        lines.append(f"| {name} | {f(e['auc'])} | {f(e['mean_success'])} | {f(e['mean_failure'])} |")
    atomic_write(out / "metric_agreement.md", "\n".join(lines) + "\n")
    atomic_write(out / "metric_agreement.json", json.dumps(res, indent=2, allow_nan=True))
    plot(rows, out / "figures" / "metric_roc.png")
    return res


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--results", type=Path, help="an existing results folder (results.csv)")
    p.add_argument("--scale", choices=["small", "full"], help="run experiments/robustness.py first")
    p.add_argument("--physical", action="store_true", help="run the physical-failure study first")
    p.add_argument("--seeds", type=int, default=8, help="--physical: seeds per cell")
    p.add_argument("--out", type=Path, help="output folder (default: the results folder)")
    a = p.parse_args(argv)
    if a.physical:
        if a.seeds < 1:
            p.error(f"--seeds must be >= 1, got {a.seeds}")
        out = a.out or Path("results/metric_physical")
        out.mkdir(parents=True, exist_ok=True)
        rows = physical_study(out, a.seeds)
    else:
        if a.results is None:
            if a.scale is None:
                p.error("give --results DIR, --scale small|full or --physical")
            import robustness

            a.results = a.out or Path("results/metric_agreement")
            robustness.main(["--scale", a.scale, "--out", str(a.results)])
        rows = read_results(a.results / "results.csv" if a.results.is_dir() else a.results)
        out = a.out or a.results
    res = write(rows, out)
    for name, e in res["metrics"].items():
        print(f"{name:18s} AUC {e['auc']:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
