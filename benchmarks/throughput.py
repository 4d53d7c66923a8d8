"""Throughput of evaluate_grasp (MJX) against MuJoCo C doing the same physics, in one run.

    python benchmarks/throughput.py --batches 1024 4096 --out benchmarks/results/throughput.json

MJX: full grasp rollouts (plan, IK, approach, close, lift, perturbation) of the cracker box,
batch by batch; the first call's time is reported as compile time. `--impl warp` steps on MJX's
MuJoCo Warp backend (--warp-contacts / --warp-njmax size its buffers: GraspConfig.warp_*).
MuJoCo C: the controls and object forces of `--c-worlds` MJX rollouts are recorded and
replayed open-loop with mujoco.rollout, on one thread and on every host thread, so both engines
integrate the same model through the same inputs. The replay also gives a small cross-check: the lift verdict
recomputed from the C trajectories.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import time

import jax
import mujoco
import mujoco.rollout
import numpy as np

import mjxgrasp as mg
from mjxgrasp.config import IMPLS
from mjxgrasp.crosscheck import CONTROL, replay_inputs
from mjxgrasp.evaluate import record_rollouts
from mjxgrasp.rollout import Timeline


def mjx_throughput(scene, batch, repeats, cfg):
    sizes = np.tile(mg.CRACKER_BOX_SIZE, (batch, 1))
    seeds = np.arange(batch)
    t0 = time.perf_counter()
    jax.block_until_ready(mg.evaluate_grasp(scene, sizes, seeds, cfg))
    compile_s = time.perf_counter() - t0
    times = []
    for r in range(repeats):
        t0 = time.perf_counter()
        res = jax.block_until_ready(mg.evaluate_grasp(scene, sizes, seeds + batch * (r + 1), cfg))
        times.append(time.perf_counter() - t0)
    t = min(times)
    # physics steps per rollout; the force test's six parallel copies count as six steps each
    steps = Timeline.of(cfg).total + (6 * cfg.force_steps if cfg.force_test else 0)
    mem = None
    stats = jax.devices()[0].memory_stats() or {}
    if "peak_bytes_in_use" in stats:
        mem = stats["peak_bytes_in_use"] / 2**30
    overflow = 0 if res.overflow is None else int(np.count_nonzero(np.asarray(res.overflow)))
    return dict(engine=f"mjx-{cfg.impl}", batch=batch, overflowed=overflow, compile_s=compile_s, seconds=t,
                rollouts_per_s=batch / t, steps_per_s=batch * steps / t, peak_gib=mem,
                success_rate=float(np.mean(np.asarray(res.success))),
                # verdicts of the last batch (seeds batch*repeats ..), to compare variants
                verdicts="".join("1" if v else "0" for v in np.asarray(res.success)),
                failures=np.bincount(np.asarray(res.failure), minlength=len(mg.FAILURE_CAUSES)).tolist())


def c_replay(scene, n_worlds, cfg, threads):
    res, rec = record_rollouts(scene, np.tile(mg.CRACKER_BOX_SIZE, (n_worlds, 1)),
                               np.arange(n_worlds), cfg)
    m = scene.mj_model
    spec_ctrl = CONTROL
    init, control = replay_inputs(scene, [m] * n_worlds, rec["qpos0"], rec["ctrl"], rec["force"])
    T = control.shape[1]
    out = []
    for nthread in sorted({1, threads}):
        reps = 1 if nthread == 1 else max(1, (16 * nthread) // n_worlds)
        ini, ctl = np.tile(init, (reps, 1)), np.tile(control, (reps, 1, 1))
        datas = [mujoco.MjData(m) for _ in range(nthread)]
        t0 = time.perf_counter()
        state, _ = mujoco.rollout.rollout(m, datas, ini, ctl, control_spec=spec_ctrl)
        t = time.perf_counter() - t0
        out.append(dict(engine=f"mujoco-c rollout, {nthread} thread(s)", batch=len(ini),
                        seconds=t, rollouts_per_s=len(ini) / t,
                        steps_per_s=len(ini) * T / t))
    # lift verdict from the C trajectories (qpos follows time in the state vector)
    tl = Timeline.of(cfg)
    oq = 1 + scene.object_qpos
    z = state[:n_worlds, :, oq + 2]
    rise = z[:, tl.pert0 - 1] - z[:, tl.judge - 1]
    c_lift = rise >= cfg.lift_height - cfg.max_lift_slip
    agree = float(np.mean(c_lift == np.asarray(res.lift_passed)))
    return out, dict(worlds=n_worlds, lift_agreement=agree,
                     max_rise_difference_m=float(np.max(np.abs(rise - np.asarray(res.object_rise)))))


def solver_variant(iterations: int, ls_iterations: int) -> pathlib.Path:
    """A copy of the packaged models/ whose scene uses other solver iteration counts."""
    import re
    import shutil
    import tempfile

    src = mg.scene.default_scene_path().parent
    dst = pathlib.Path(tempfile.mkdtemp(prefix="mjxgrasp_models_"))
    for f in src.glob("*.xml"):
        shutil.copy(f, dst / f.name)
    text = (dst / "scene.xml").read_text()
    text = re.sub(r'iterations="\d+"', f'iterations="{iterations}"', text, count=1)
    text = re.sub(r'ls_iterations="\d+"', f'ls_iterations="{ls_iterations}"', text, count=1)
    (dst / "scene.xml").write_text(text)
    return dst / "scene.xml"


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--batches", type=int, nargs="+", default=[64])
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--c-worlds", type=int, default=16)
    p.add_argument("--threads", type=int, default=os.cpu_count())
    p.add_argument("--force-test", action=argparse.BooleanOptionalAction, default=False,
                   help="include the six-axis force test (720 more step-equivalents per rollout)")
    p.add_argument("--solver", type=int, nargs=2, metavar=("ITER", "LS"),
                   help="override the scene's solver iterations and line-search iterations")
    p.add_argument("--no-c", action="store_true", help="skip the MuJoCo C baseline")
    p.add_argument("--impl", choices=IMPLS, default="jax", help="MJX backend (default jax)")
    p.add_argument("--warp-contacts", type=int, default=0, metavar="N",
                   help="impl warp: contact slots per world (0: the model's full capacity, 38)")
    p.add_argument("--warp-njmax", type=int, default=0, metavar="N",
                   help="impl warp: constraint rows per world (0: as impl jax, 252)")
    p.add_argument("--out", type=pathlib.Path,
                   default=pathlib.Path(f"benchmarks/results/throughput_{jax.default_backend()}.json"))
    a = p.parse_args(argv)
    scene = mg.load_scene(solver_variant(*a.solver) if a.solver else None)
    cfg = mg.GraspConfig(force_test=a.force_test, impl=a.impl, warp_contacts=a.warp_contacts,
                         warp_njmax=a.warp_njmax)
    dev = jax.devices()[0]
    rows = [mjx_throughput(scene, b, a.repeats, cfg) for b in a.batches]
    if a.no_c:
        c_rows, check = [], {}
    else:
        c_rows, check = c_replay(scene, a.c_worlds, cfg, a.threads)
    rows += c_rows
    best_c = max([r["steps_per_s"] for r in c_rows] or [float("nan")])
    print(f"device: {dev.platform} {dev.device_kind}; host: {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} threads; steps per rollout {Timeline.of(cfg).total}")
    print(f"{'engine':34s} {'batch':>7s} {'rollouts/s':>11s} {'steps/s':>12s} {'x C pool':>9s} {'compile s':>9s}")
    for r in rows:
        print(f"{r['engine']:34s} {r['batch']:7d} {r['rollouts_per_s']:11.1f} {r['steps_per_s']:12.0f} "
              f"{r['steps_per_s'] / best_c:9.2f} {r.get('compile_s', float('nan')):9.1f}")
    if check:
        print(f"C replay lift-verdict agreement with MJX: {check['lift_agreement']:.3f} "
              f"({check['worlds']} worlds), max rise difference "
              f"{check['max_rise_difference_m'] * 1000:.2f} mm")
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(dict(device=f"{dev.platform} {dev.device_kind}", host_threads=os.cpu_count(),
                                     date=time.strftime("%Y-%m-%d"), rows=rows, crosscheck=check,
                                     versions={k: v.__version__ for k, v in
                                               dict(jax=jax, mujoco=mujoco, mjxgrasp=mg).items()}),
                                indent=2))
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
