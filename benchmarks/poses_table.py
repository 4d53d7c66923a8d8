"""Grasps you bring, the engines' table: evaluate_poses on one set of grasp files with MuJoCo C
(every CPU thread) and MJX-Warp / MJX-JAX, their rates and their verdicts' agreement.

    python benchmarks/poses_table.py GRASPS --hand HAND.xml [--object-root DIR]
        [--impls c warp] [--agree-seeds 2] [--seeds 1 16 64] [--limit N] --out DIR

Rows, each written to DIR/<row>.json as soon as it is measured:
  c_agree / <impl>_agree: every grasp at seeds 0 .. agree-seeds-1 (verdicts compared per world)
  <impl>_s<S>: every grasp at S seeds (S x 6 directions x 700 steps a grasp-seed), the rate.
Rates count grasp-seeds (one grasp at one seed, its six directions) per second; the first call of
an impl is timed apart (compiles).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np


def _device() -> str:
    try:
        import jax  # noqa: PLC0415

        d = jax.devices()[0]
        return f"{d.platform}:{getattr(d, 'device_kind', '')}"
    except Exception as e:  # noqa: BLE001
        return f"unknown ({e})"


def _run(mg, grasps, hand, impl, seeds, threads=None, batch_size=8192):
    cfg = mg.PoseConfig(impl=impl, seeds=seeds, threads=threads, batch_size=batch_size)
    t0 = time.perf_counter()
    r = mg.evaluate_poses(grasps, hand, cfg)
    dt = time.perf_counter() - t0
    return r, dt


def _write(out: str, name: str, row: dict) -> None:
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, f"{name}.json"), "w") as f:
        json.dump(row, f, indent=1)
    print(name, json.dumps({k: v for k, v in row.items() if not isinstance(v, list)}), flush=True)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("grasps")
    p.add_argument("--hand", required=True)
    p.add_argument("--object-root", default=".")
    p.add_argument("--impls", nargs="+", default=["c", "warp"])
    p.add_argument("--agree-seeds", type=int, default=2)
    p.add_argument("--seeds", type=int, nargs="+", default=[16])
    p.add_argument("--limit", type=int, default=0)
    p.add_argument("--batch-size", type=int, default=8192)
    p.add_argument("--out", required=True)
    a = p.parse_args(argv)
    import mjxgrasp as mg  # noqa: PLC0415

    g = mg.read_grasps(a.grasps, object_root=a.object_root)
    if a.limit:
        g = g.take(np.arange(len(g))[::max(1, len(g) // a.limit)][:a.limit])
    base = dict(n_grasps=len(g), cpu=os.cpu_count(), host=platform.node(), device=_device(),
                hand=a.hand, objects=len(set(g.obj_path)))
    ref = None
    for impl in a.impls:
        r, dt = _run(mg, g, a.hand, impl, a.agree_seeds, batch_size=a.batch_size)
        seeds_ok = r.seed_success.reshape(-1)
        row = dict(base, impl=impl, seeds=a.agree_seeds, wall_s=dt,
                   grasp_seeds_per_s=seeds_ok.size / dt, success=float(r.success.mean()),
                   verdicts=seeds_ok.astype(int).tolist(), steps=r.info["steps"])
        if impl == "c":
            ref = seeds_ok
        elif ref is not None:
            row["agreement_with_c"] = float((ref == seeds_ok).mean())
        _write(a.out, f"{impl}_agree", row)
        if impl == "c":
            continue
        for s in a.seeds:
            r, dt = _run(mg, g, a.hand, impl, s, batch_size=a.batch_size)
            n = len(g) * s
            _write(a.out, f"{impl}_s{s}", dict(
                base, impl=impl, seeds=s, wall_s=dt, grasp_seeds_per_s=n / dt,
                worlds=n * 6, success=float(r.success.mean()),
                robust_rate=float(r.robust_rate.mean()), steps=r.info["steps"]))


if __name__ == "__main__":
    main()
