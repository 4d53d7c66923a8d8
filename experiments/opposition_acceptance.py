"""Issue 15's acceptance cases for the opposition grasp, with enough seeds to state a rate.

    python experiments/opposition_acceptance.py --out results/opposition_acceptance

Lift protocol, grasp_strategy="opposition", MuJoCo's default torsional and rolling friction
(0.005, 0.0001 m) unless a case says otherwise; the force test is off (`success` does not read
it). Each case: held / seeds with the 95% Wilson interval, the smallest Q1 of the held grasps and
the failure causes of the rest, against the issue's bar (held >= `min` for cases that must hold,
held == 0 for cases that must be rejected). Friction, mass and size are traced: one compile.
Writes OUT/opposition_acceptance.json after every case and a markdown table at the end.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

import mjxgrasp as mg
from mjxgrasp.report.stats import wilson_interval

MUJOCO_DEFAULT = dict(friction=1.0, torsional_friction=0.005, rolling_friction=0.0001)
BOX = np.array(mg.CRACKER_BOX_SIZE)


def cases(seeds: int) -> list[dict]:
    """(name, sizes (n, 3), config overrides, bar) of every case; `seeds` for the headline cases,
    a quarter of it per thickness and per rejection case."""
    small = max(2, seeds // 4)
    out = [dict(name="cracker box", size=BOX, n=seeds, cfg={}, min_rate=0.95, q1_positive=True),
           dict(name="sliding friction 0.5", size=BOX, n=seeds, cfg=dict(friction=0.5),
                min_rate=0.90)]
    for w in (0.03, 0.04, 0.05, 0.06, 0.07, 0.08, 0.09):
        out.append(dict(name=f"{1000 * w:.0f} mm thick", size=np.array([w, BOX[1], BOX[2]]),
                        n=small, cfg={}, min_rate=0.90, group="30-90 mm"))
    out += [dict(name="sliding friction 0.2", size=BOX, n=small, cfg=dict(friction=0.2),
                 max_rate=0.0),
            dict(name="5 kg box", size=BOX, n=small, cfg=dict(object_mass=5.0), max_rate=0.0),
            dict(name="150 mm thick", size=np.array([0.15, BOX[1], BOX[2]]), n=small, cfg={},
                 max_rate=0.0),
            dict(name="200 mm thick", size=np.array([0.20, BOX[1], BOX[2]]), n=small, cfg={},
                 max_rate=0.0)]
    return out


def run_case(scene, case: dict, seed0: int) -> dict:
    cfg = mg.GraspConfig(grasp_strategy="opposition", force_test=False,
                         **{**MUJOCO_DEFAULT, **case["cfg"]})
    n = case["n"]
    r = mg.evaluate_grasp(scene, np.tile(case["size"], (n, 1)), seed0 + np.arange(n), cfg)
    r = r.to_numpy()
    ok = np.asarray(r["success"], bool)
    lo, hi = wilson_interval(int(ok.sum()), n)
    causes = [mg.FAILURE_CAUSES[c] for c in r["failure"][~ok]]
    row = dict(name=case["name"], group=case.get("group"), n=n, held=int(ok.sum()),
               ci_low=float(lo), ci_high=float(hi), size=[float(x) for x in case["size"]],
               config=case["cfg"],
               q1_min_held=float(r["q1"][ok].min()) if ok.any() else None,
               failures={c: causes.count(c) for c in sorted(set(causes))},
               diverged=int(np.sum(r["diverged"])))
    rate = row["held"] / n
    if "min_rate" in case:
        row["bar"] = f">= {100 * case['min_rate']:.0f}% held"
        row["meets"] = bool(rate >= case["min_rate"]) and (
            not case.get("q1_positive") or bool(np.all(r["q1"][ok] > 0)))
    else:
        row["bar"] = "rejected (0 held)"
        row["meets"] = bool(rate <= case["max_rate"])
    return row


def table(rows: list[dict]) -> str:
    lines = ["| case | held | 95% Wilson | smallest Q1 held | failures | bar | meets |",
             "|---|---|---|---|---|---|---|"]
    for c in rows:
        q1 = "" if c["q1_min_held"] is None else f"{c['q1_min_held']:.3f}"
        fail = ", ".join(f"{k} {v}" for k, v in c["failures"].items())
        lines.append(f"| {c['name']} | {c['held']}/{c['n']} | {100 * c['ci_low']:.0f}-"
                     f"{100 * c['ci_high']:.0f}% | {q1} | {fail} | {c['bar']} | "
                     f"{'yes' if c['meets'] else 'no'} |")
    groups = {}
    for c in rows:
        if c["group"]:
            groups.setdefault(c["group"], []).append(c)
    for g, cs in groups.items():
        held, n = sum(c["held"] for c in cs), sum(c["n"] for c in cs)
        lo, hi = wilson_interval(held, n)
        lines.append(f"| {g} together | {held}/{n} | {100 * lo:.0f}-{100 * hi:.0f}% | | | | |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, default=64, help="seeds of the headline cases")
    p.add_argument("--seed0", type=int, default=0, help="first seed")
    p.add_argument("--out", type=Path, default=Path("results/opposition_acceptance"))
    a = p.parse_args(argv)
    if a.seeds < 1:
        p.error(f"--seeds must be >= 1, got {a.seeds}")
    a.out.mkdir(parents=True, exist_ok=True)
    scene = mg.load_scene()
    rows = []
    for case in cases(a.seeds):
        rows.append(run_case(scene, case, a.seed0))
        print(json.dumps(rows[-1]), flush=True)
        (a.out / "opposition_acceptance.json").write_text(json.dumps(rows, indent=1))
    (a.out / "opposition_acceptance.md").write_text(table(rows))
    print(table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
