"""Which of a searched grasp's parameters carries its gain: the study's best grasp with one
parameter put back to its default, and the default grasp with only that parameter searched, on
the held-out seeds of the search (MuJoCo C, force test off, as experiments/search_study.sh).

    PYTHONPATH=. python experiments/search_ablation.py docs/data/search_dexhand_5kg.json squeeze \
        docs/data/search_fourfinger_mu02.json lateral > docs/data/search_ablation.json
"""

import dataclasses
import json
import sys
import time

import numpy as np

import mjxgrasp as mg
from mjxgrasp.report.stats import rate_summary


def ablate(path: str, name: str) -> dict:
    d = json.load(open(path))
    cfg = mg.GraspConfig(**{k: tuple(v) if k == "checks" and v else v
                            for k, v in d["config"].items()})
    scene = mg.load_scene(hand=d["hand"]) if d["object"] == "box" else mg.load_scene(
        object=d["object"], hand=d["hand"])
    best, default = mg.GraspParams(**d["best"]), mg.GraspParams(**d["default"])
    rows = {"default": default, f"default, {name} searched": default.replace(
        **{name: getattr(best, name)}), f"searched, {name} default": best.replace(
        **{name: getattr(default, name)}), "searched": best}
    n, first = d["holdout"]["seeds"]["n"], d["holdout"]["seeds"]["first"]
    seeds = np.tile(first + np.arange(n), len(rows))
    t = time.perf_counter()
    res = mg.evaluate_grasp(scene, np.tile(d["size"], (len(seeds), 1)), seeds, cfg,
                            params=np.repeat(np.stack([r.row() for r in rows.values()]), n, 0))
    ok = np.asarray(res.success).reshape(len(rows), n)
    return dict(case=path, parameter=name, wall_time_s=time.perf_counter() - t,
                rows={k: dict(rate_summary(ok[i]), params=dataclasses.asdict(r))
                      for i, (k, r) in enumerate(rows.items())})


if __name__ == "__main__":
    a = sys.argv[1:]
    print(json.dumps([ablate(a[i], a[i + 1]) for i in range(0, len(a), 2)], indent=1))
