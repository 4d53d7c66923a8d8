"""Throughput of mjxgrasp.solve_ik on random reachable fingertip targets.

Targets are MuJoCo C forward kinematics of joint angles drawn uniformly inside the limits; every
solve starts from the `home` finger pose with the default GraspConfig (100 iterations, 1e-5 m).
Per batch size it reports the first call (compile + run), the steady-state time per batch
(median of --repeats calls, fresh targets each call), solves/s, the distribution of iterations
and residuals, and the fraction converged.

    python benchmarks/ik_bench.py                 # B = 256 on CPU; 256, 4096, 16384 on GPU
    python benchmarks/ik_bench.py --batch 64 1024 --out /tmp/ik.json
"""

from __future__ import annotations

import argparse
import json
import pathlib
import platform
import re
import statistics
import sys
import time
from importlib import metadata

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from mjxgrasp.config import GraspConfig
from mjxgrasp.grasp.ik import _compiled_solve_ik, solve_ik
from mjxgrasp.model.scene import load_scene

GPU_BATCHES = (256, 4096, 16384)
CPU_BATCHES = (256,)


def reachable_targets(scene, rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 5, 3) tip positions (MuJoCo C FK) of uniform random finger angles, wrist at home."""
    m = scene.mj_model
    d = mujoco.MjData(m)
    q = rng.uniform(scene.finger_lower, scene.finger_upper, (n, 21))
    out = np.empty((n, 5, 3))
    d.qpos[:] = scene.home_qpos
    for i in range(n):
        d.qpos[scene.finger_qpos] = q[i]
        mujoco.mj_kinematics(m, d)
        out[i] = d.site_xpos[scene.tip_site]
    return out


_NOT_KERNELS = {"parameter", "get-tuple-element", "tuple", "bitcast", "constant"}


def loop_kernels(hlo: str) -> int:
    """Instructions in the largest while loop's body of compiled HLO text that launch work (on
    a GPU each is a kernel, a copy or a library call per iteration): fusions, custom calls, ..."""
    comps = dict(re.findall(r"^(%[\w.\-]+) \(.*?\{\n(.*?)^\}", hlo, re.M | re.S))
    best = 0
    for body in re.findall(r"while\(.*?body=(%[\w.\-]+)", hlo):
        ops = re.findall(r"^\s+(?:ROOT )?%[\w.\-]+ = .*? ([a-z][\w\-]*)\(", comps.get(body, ""),
                         re.M)
        best = max(best, sum(o not in _NOT_KERNELS for o in ops))
    return best


def _block(res):
    return jax.tree_util.tree_map(lambda x: np.asarray(jax.block_until_ready(x)), res)


def bench(scene, batch: int, repeats: int, seed: int, cfg: GraspConfig) -> dict:
    rng = np.random.default_rng(seed)
    sets = [reachable_targets(scene, rng, batch) for _ in range(repeats + 1)]
    t0 = time.perf_counter()
    results = [_block(solve_ik(scene, sets[0], cfg=cfg))]
    first = time.perf_counter() - t0
    times = []
    for targets in sets[1:]:
        t0 = time.perf_counter()
        results.append(_block(solve_ik(scene, targets, cfg=cfg)))
        times.append(time.perf_counter() - t0)
    run = statistics.median(times)
    fn = _compiled_solve_ik(scene, cfg.ik_iterations, cfg.ik_tolerance)
    dtype = jnp.zeros(()).dtype
    hlo = fn.lower(jnp.asarray(sets[0], dtype),
                   jnp.zeros((batch, scene.hand.n_joints), dtype)).compile().as_text()
    it = np.concatenate([r.iterations for r in results]).astype(np.float64)
    resid = np.concatenate([r.residual for r in results]).astype(np.float64)
    conv = np.concatenate([r.converged for r in results])
    return {
        "batch": batch,
        "repeats": repeats,
        "first_call_s": first,
        "compile_s": max(first - run, 0.0),
        "ms_per_batch": 1e3 * run,
        "ms_per_batch_min": 1e3 * min(times),
        "solves_per_s": batch / run,
        "iterations_p50": float(np.percentile(it, 50)),
        "iterations_p90": float(np.percentile(it, 90)),
        "iterations_max": float(it.max()),
        "residual_p50_m": float(np.percentile(resid, 50)),
        "residual_p99_m": float(np.percentile(resid, 99)),
        "residual_max_m": float(resid.max()),
        "converged_frac": float(conv.mean()),
        "within_1e-4_frac": float((resid <= 1e-4).mean()),
        "n_problems": int(conv.size),
        "loop_kernels": loop_kernels(hlo),
    }


def _version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "n/a"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, nargs="+", default=None,
                   help=f"batch sizes (default {CPU_BATCHES} on CPU, {GPU_BATCHES} on GPU)")
    p.add_argument("--repeats", type=int, default=5, help="timed calls per batch size")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=pathlib.Path, default=None,
                   help="JSON path (default benchmarks/results/ik_<backend>.json)")
    a = p.parse_args(argv)
    if a.repeats < 1 or (a.batch and min(a.batch) < 1):
        p.error("--repeats and --batch must be >= 1")

    backend = jax.default_backend()
    batches = a.batch or (GPU_BATCHES if backend == "gpu" else CPU_BATCHES)
    out = a.out or pathlib.Path(__file__).resolve().parent / "results" / f"ik_{backend}.json"
    scene = load_scene()
    cfg = GraspConfig()

    rows = []
    for b in batches:
        rows.append(bench(scene, b, a.repeats, a.seed, cfg))
        r = rows[-1]
        print(f"  B={b}: {r['ms_per_batch']:.1f} ms/batch, {r['solves_per_s']:.0f} solves/s",
              file=sys.stderr)

    head = (f"{'B':>6} {'compile s':>9} {'ms/batch':>9} {'solves/s':>10} {'it p50/p90/max':>15} "
            f"{'res p50 / p99 / max (m)':>28} {'conv':>6} {'loop ops':>8}")
    print(f"solve_ik on {backend} ({jax.devices()[0].device_kind}), "
          f"{cfg.ik_iterations} iterations, tolerance {cfg.ik_tolerance} m")
    print(head)
    print("-" * len(head))
    for r in rows:
        its = f"{r['iterations_p50']:.0f}/{r['iterations_p90']:.0f}/{r['iterations_max']:.0f}"
        res = f"{r['residual_p50_m']:.1e} / {r['residual_p99_m']:.1e} / {r['residual_max_m']:.1e}"
        print(f"{r['batch']:>6} {r['compile_s']:>9.1f} {r['ms_per_batch']:>9.1f} "
              f"{r['solves_per_s']:>10.0f} {its:>15} {res:>28} {100 * r['converged_frac']:>5.1f}% {r['loop_kernels']:>8}")

    report = {
        "benchmark": "solve_ik",
        "backend": backend,
        "device": str(jax.devices()[0].device_kind),
        "n_devices": jax.device_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "versions": {n: _version(n) for n in ("mjxgrasp", "mujoco", "mujoco-mjx", "jax", "jaxlib")},
        "x64": bool(jax.config.jax_enable_x64),
        "config": {"ik_iterations": cfg.ik_iterations, "ik_tolerance": cfg.ik_tolerance},
        "seed": a.seed,
        "results": rows,
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
