"""Grasps you bring, the engines' table in one run: evaluate_poses on one set of grasp files with
MuJoCo Warp (the union of every group, sim/engines/warp.py), MuJoCo C on threads and on worker
processes, and the field's way (benchmarks/fc_fieldway.py: a re-implementation of DexGraspBench's
evaluator, a stand-in for its own code) on a process pool; rates and verdict agreement.

    python benchmarks/poses_table.py GRASPS --hand HAND.xml [--object-root DIR] --out DIR
        [--rows warp_s1 warp_s1 c_threads ...] [--workers 16] [--batch-size 8192]
    (a row ROW@N runs at batch size N)

Rows (each written to DIR/<n>_<row>.json as soon as it is measured, in the order given):
  warp_s<S>      MuJoCo Warp, every grasp at S seeds (the first warp row includes Warp's
                 kernel compile when its cache is cold; repeat a row to time it warm)
  c_threads      MuJoCo C, --workers threads, seed 0 of every grasp
  c_processes    MuJoCo C, --workers worker processes (c_start: their start, on one grasp)
  c_one          MuJoCo C, one thread, the first group: MuJoCo C's own step rate per core
  fieldway       the field's way on --workers processes (first failure stops a grasp)
  profile        ms per mjw.step and its pieces on a batch of the union's worlds at the squeeze
Warp rows record the agreement of their seed-0 verdicts with the last MuJoCo C row's, the
engine's buffers and bytes per world. Rates: grasp-seeds (a grasp at a seed, its 6 directions)
per second of the evaluate_poses call; world-steps per second from its step count.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import sys
import time

os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")  # GPU memory left to Warp

import numpy as np  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent


def _fieldway():
    sys.path.insert(0, str(HERE))  # a module of its own name: its pool pickles its functions
    import fc_fieldway  # noqa: PLC0415

    return fc_fieldway


def _write(out: pathlib.Path, name: str, row: dict) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{name}.json").write_text(json.dumps(row, indent=1))
    print(name, json.dumps({k: v for k, v in row.items() if not isinstance(v, list)}),
          flush=True)


def _evaluate(mg, bp, grasps, hand, cfg, engine=None):
    """evaluate_poses with `engine` (None: cfg's) and its wall time."""
    real = bp.engines.of
    if engine is not None:
        bp.engines.of = lambda c: engine
    try:
        t0 = time.perf_counter()
        r = mg.evaluate_poses(grasps, hand, cfg)
        return r, time.perf_counter() - t0
    finally:
        bp.engines.of = real


def _rates(r, dt: float, n_grasp_seeds: int) -> dict:
    return dict(wall_s=dt, grasp_seeds_per_s=n_grasp_seeds / dt, steps=int(r.info["steps"]),
                world_steps_per_s=r.info["steps"] / dt, success=float(r.success.mean()))


def _profile(mg, bp, g, hand, batch: int, k: int = 50) -> dict:
    """Where a step of the union's worlds goes: batch worlds at their squeeze (the approach
    run), the first direction's wrench on; ms per call of k graph-launched calls of mjw.step,
    its pieces (fwd_position: kinematics, inertia, collision, constraint rows; collision alone;
    forward: fwd_position, velocity, actuation, acceleration, the solver with noslip) and
    mjw.step without noslip."""
    from mjxgrasp import mjx_compat  # noqa: PLC0415
    from mjxgrasp.grasp import schedule  # noqa: PLC0415
    from mjxgrasp.sim import warp_backend as wb  # noqa: PLC0415
    from mjxgrasp.sim import warp_union  # noqa: PLC0415
    from mjxgrasp.sim.engines import warp as weng  # noqa: PLC0415

    wp, mjw = mjx_compat.mujoco_warp()
    cfg = mg.PoseConfig(impl="warp")
    seeds = np.arange(-(-batch // len(g)))
    items = []
    for idx in bp.groups(g):
        sc = bp.scene_of(hand, g.obj_path[idx[0]], g.obj_scale[idx[0]], cfg)
        items.append((sc, schedule.build(sc, bp.prepare(g.take(idx), sc), seeds)))
    u = warp_union.build([sc for sc, _ in items])
    x = weng._inputs(u, [s for _, s in items])
    n = min(batch, x["W"])
    pad = np.arange(n)
    b = weng._Batch(u, n, 64, wb.rows_needed(u.mj_model, 64))
    b.set_groups(x["gidx"][pad])
    b.reset({key: v[pad] for key, v in x["start"].items()}, x["force"][pad, 0])
    weng._approach(b, pad, x)

    def timed(fn) -> float:
        with wp.ScopedCapture() as cap:
            for _ in range(k):
                fn()
        wp.capture_launch(cap.graph)
        wp.synchronize()
        t0 = time.perf_counter()
        for _ in range(3):
            wp.capture_launch(cap.graph)
        wp.synchronize()
        return (time.perf_counter() - t0) / (3 * k) * 1e3

    ms = {"step": timed(lambda: mjw.step(b.m, b.d)),
          "fwd_position": timed(lambda: mjw.fwd_position(b.m, b.d)),
          "collision": timed(lambda: mjw.collision(b.m, b.d)),
          "forward": timed(lambda: mjw.forward(b.m, b.d))}
    b.m.opt.noslip_iterations = 0
    ms["step_no_noslip"] = timed(lambda: mjw.step(b.m, b.d))
    c, r = b.usage()
    return dict(worlds=n, ms_per_call=ms, us_per_world_step={
        key: v * 1e3 / n for key, v in ms.items()}, contacts_per_world=c,
        rows_max=int(r.max()), ngeom=int(u.mj_model.ngeom), nmesh=int(u.mj_model.nmesh))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("grasps")
    p.add_argument("--hand", required=True)
    p.add_argument("--object-root", default=".")
    p.add_argument("--rows", nargs="+", default=["c_threads", "warp_s1", "warp_s1"])
    p.add_argument("--workers", type=int, default=os.cpu_count())
    p.add_argument("--batch-size", type=int, default=8192)
    p.add_argument("--limit", type=int, default=0)
    p.add_argument("--out", required=True)
    a = p.parse_args(argv)
    import mjxgrasp as mg  # noqa: PLC0415
    from mjxgrasp import mjx_compat  # noqa: PLC0415
    from mjxgrasp.batch import poses as bp  # noqa: PLC0415
    from mjxgrasp.batch.engines.mjx import WarpEngine  # noqa: PLC0415

    if os.environ.get("WARP_CUDA_OUTPUT"):  # "cubin" / "ptx": Warp's CUDA output
        wp, _ = mjx_compat.mujoco_warp()
        wp.config.cuda_output = os.environ["WARP_CUDA_OUTPUT"]
    out = pathlib.Path(a.out)
    g = mg.read_grasps(a.grasps, object_root=a.object_root)
    if a.limit:
        g = g.take(np.arange(len(g))[::max(1, len(g) // a.limit)][:a.limit])
    base = dict(n_grasps=len(g), groups=len(bp.groups(g)), cpu=os.cpu_count(),
                host=platform.node(), hand=a.hand, workers=a.workers)
    ref = None
    for i, spec in enumerate(a.rows):
        t_row = time.perf_counter()
        row, _, bs = spec.partition("@")  # ROW@N: this row at batch size N
        batch = int(bs) if bs else a.batch_size
        name = f"{i:02d}_{row}" + (f"_b{batch}" if bs else "")
        if row.startswith("warp_s"):
            seeds = int(row[6:])
            eng = WarpEngine(batch_size=batch)
            cfg = mg.PoseConfig(impl="warp", seeds=seeds, batch_size=batch)
            r, dt = _evaluate(mg, bp, g, a.hand, cfg, eng)
            wp, _ = mjx_compat.mujoco_warp()
            dev = wp.get_device()
            res = dict(base, row=row, seeds=seeds, batch_size=batch, device=eng.device(None),
                       gpu_free_gb=(dev.free_memory / 2**30) if dev.is_cuda else None,
                       **_rates(r, dt, len(g) * seeds), usage=eng.usage,
                       robust_rate=float(r.robust_rate.mean()))
            if ref is not None:
                res.update(agreement_with_c=float((r.success == ref.success).mean()),
                           cause_agreement=float((r.cause == ref.cause).mean()),
                           disagree=[str(s) for s in g.source[r.success != ref.success]])
        elif row in ("c_threads", "c_processes", "c_start", "c_one"):
            sub = g.take(bp.groups(g)[0]) if row == "c_one" else \
                g.take([0]) if row == "c_start" else g
            cfg = mg.PoseConfig(impl="c", c_threads=1 if row == "c_one" else a.workers,
                                c_processes=row in ("c_processes", "c_start"))
            r, dt = _evaluate(mg, bp, sub, a.hand, cfg)
            res = dict(base, row=row, n=len(sub), **_rates(r, dt, len(sub)),
                       steps_per_s_per_worker=r.info["steps"] / dt / cfg.c_threads)
            if row in ("c_threads", "c_processes"):
                ref = r
        elif row == "fieldway":
            fw = _fieldway()
            verdicts, dt = fw.fieldway(list(g.source), os.path.abspath(a.hand),
                                       os.path.abspath(a.object_root), a.workers)
            succ = np.array([v["succ"] for v in verdicts])
            res = dict(base, row=row, wall_s=dt, grasps_per_s=len(g) / dt,
                       success=float(succ.mean()), note="re-implementation of DexGraspBench's "
                       "evaluator (a stand-in), first failure stops a grasp")
            if ref is not None:
                res["agreement_with_c"] = float((succ == ref.success).mean())
        elif row == "profile":
            res = dict(base, row=row, **_profile(mg, bp, g, a.hand, batch))
        else:
            raise SystemExit(f"unknown row {row!r}")
        res["row_wall_s"] = time.perf_counter() - t_row
        _write(out, name, res)


if __name__ == "__main__":
    main()
