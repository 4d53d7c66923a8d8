"""Throughput of evaluate_grasp (MJX) against MuJoCo C doing the same physics, in one run.

    python benchmarks/throughput.py --batches 1024 4096 --out benchmarks/results/throughput.json

MJX: full grasp rollouts (plan, IK, approach, close, lift, perturbation) of the cracker box,
batch by batch; the first call's time is reported as compile time. `--impls warp` steps on
MJX's MuJoCo Warp backend (--warp-contacts / --warp-njmax size its buffers: GraspConfig.warp_*).
MuJoCo C: the controls and object forces of `--c-worlds` MJX rollouts are recorded and
replayed open-loop with mujoco.rollout, on one thread and on every host thread, so both engines
integrate the same model through the same inputs. The replay also gives a small cross-check: the lift verdict
recomputed from the C trajectories.
"""

from __future__ import annotations

import argparse
import itertools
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
from mjxgrasp.replay.crosscheck import CONTROL, replay_inputs
from mjxgrasp.batch.evaluate import record_rollouts
from mjxgrasp.sim.rollout import Timeline


def mjx_throughput(scene, batch, repeats, cfg, chunk=0):
    """Full rollouts per second of evaluate_grasp at `batch` worlds. With chunk > 0 a batch runs
    as batch / chunk calls of `chunk` worlds, dispatched back to back (one compiled shape)."""
    sizes = np.tile(mg.CRACKER_BOX_SIZE, (batch, 1))
    step = chunk if 0 < chunk < batch else batch

    def run(seeds):
        parts = [mg.evaluate_grasp(scene, sizes[i:i + step], seeds[i:i + step], cfg)
                 for i in range(0, batch, step)]
        jax.block_until_ready(parts)
        return parts

    seeds = np.arange(batch)
    t0 = time.perf_counter()
    run(seeds)
    compile_s = time.perf_counter() - t0
    times = []
    for r in range(repeats):
        t0 = time.perf_counter()
        parts = run(seeds + batch * (r + 1))
        times.append(time.perf_counter() - t0)
    t = min(times)
    success = np.concatenate([np.asarray(p.success) for p in parts])
    failure = np.concatenate([np.asarray(p.failure) for p in parts])
    # physics steps per rollout; the force test's six parallel copies count as six steps each
    steps = Timeline.of(cfg).total + (6 * cfg.force_steps if cfg.force_test else 0)
    mem = None
    stats = jax.devices()[0].memory_stats() or {}
    if "peak_bytes_in_use" in stats:
        mem = stats["peak_bytes_in_use"] / 2**30
    overflow = sum(0 if p.overflow is None else int(np.count_nonzero(np.asarray(p.overflow)))
                   for p in parts)
    return dict(engine=f"mjx-{cfg.impl}", physics=cfg.physics, batch=batch, chunk=step,
                overflowed=overflow, compile_s=compile_s - t,
                first_call_s=compile_s, seconds=t, rollouts_per_s=batch / t,
                steps_per_s=batch * steps / t, steps_per_rollout=steps, peak_gib=mem,
                success_rate=float(np.mean(success)),
                # verdicts of the last batch (seeds batch*repeats ..), to compare variants
                verdicts="".join("1" if v else "0" for v in success[:4096]),
                failures=np.bincount(failure, minlength=len(mg.FAILURE_CAUSES)).tolist())


def c_inputs(scene, n_worlds, cfg, path=None):
    """MJX-recorded replay inputs of n_worlds nominal rollouts (seeds 0..n-1) and their MJX lift
    verdicts, read from `path` (.npz) when it exists, else recorded (and saved there if given).
    A file recorded on the CPU spares a GPU run the recording's own compile."""
    if path is not None and pathlib.Path(path).exists():
        z = np.load(path)
        if len(z["lift_passed"]) >= n_worlds:
            return {k: z[k][:n_worlds] for k in z.files}
    res, rec = record_rollouts(scene, np.tile(mg.CRACKER_BOX_SIZE, (n_worlds, 1)),
                               np.arange(n_worlds), cfg)
    out = dict(rec, lift_passed=np.asarray(res.lift_passed), object_rise=np.asarray(res.object_rise))
    if path is not None:
        pathlib.Path(path).parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, **{k: out[k] for k in ("qpos0", "ctrl", "force", "lift_passed",
                                                          "object_rise")})
    return out


def c_replay(scene, n_worlds, cfg, threads, inputs_path=None):
    rec = c_inputs(scene, n_worlds, cfg, inputs_path)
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
    agree = float(np.mean(c_lift == rec["lift_passed"]))
    return out, dict(worlds=n_worlds, lift_agreement=agree,
                     max_rise_difference_m=float(np.max(np.abs(rise - rec["object_rise"]))))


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
    p.add_argument("--c-inputs", type=pathlib.Path,
                   help=".npz of recorded replay inputs: read if it exists, else written")
    p.add_argument("--impls", nargs="+", default=["jax"], choices=mg.config.IMPLS,
                   help="MJX backends to time, one after another")
    p.add_argument("--warp-contacts", type=int, default=0, metavar="N",
                   help="impl warp: contact slots per world (0: the model's full capacity, 38)")
    p.add_argument("--warp-njmax", type=int, default=0, metavar="N",
                   help="impl warp: constraint rows per world (0: as impl jax, 252)")
    p.add_argument("--physics", nargs="+", default=["paper"], choices=mg.config.PHYSICS,
                   help="MJX physics profiles to time, one after another")
    p.add_argument("--chunk", type=int, default=0,
                   help="worlds per compiled call (0: the whole batch in one call)")
    p.add_argument("--out", type=pathlib.Path,
                   default=pathlib.Path(f"benchmarks/results/throughput_{jax.default_backend()}.json"))
    a = p.parse_args(argv)
    scene = mg.load_scene(solver_variant(*a.solver) if a.solver else None)
    dev = jax.devices()[0]
    rows, check = [], {}

    def write():  # after every row, so a run stopped at its time limit keeps what it measured
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(dict(
            device=f"{dev.platform} {dev.device_kind}", host_threads=os.cpu_count(),
            date=time.strftime("%Y-%m-%d"), solver=a.solver, force_test=a.force_test,
            rows=rows, crosscheck=check,
            versions={k: v.__version__ for k, v in dict(jax=jax, mujoco=mujoco, mjxgrasp=mg).items()}),
            indent=2))

    base = mg.GraspConfig(force_test=a.force_test, warp_contacts=a.warp_contacts,
                          warp_njmax=a.warp_njmax)
    if not a.no_c:  # first: the ratio needs it even if the MJX rows run out of time
        c_rows, check = c_replay(scene, a.c_worlds, base, a.threads, a.c_inputs)
        rows += c_rows
        write()
    for impl, physics, b in itertools.product(a.impls, a.physics, a.batches):
        rows.append(mjx_throughput(scene, b, a.repeats, base.replace(impl=impl, physics=physics),
                                   a.chunk))
        print(json.dumps({k: v for k, v in rows[-1].items() if k != "verdicts"}), flush=True)
        write()
    c_rows = [r for r in rows if r["engine"].startswith("mujoco-c")]
    best_c = max([r["steps_per_s"] for r in c_rows] or [float("nan")])
    print(f"device: {dev.platform} {dev.device_kind}; host: {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} threads; steps per rollout {Timeline.of(base).total}"
          f"{' + 6 x %d (force test)' % base.force_steps if base.force_test else ''}")
    print(f"{'engine':34s} {'batch':>7s} {'rollouts/s':>11s} {'steps/s':>12s} {'x C pool':>9s} "
          f"{'compile s':>9s} {'peak GiB':>8s}")
    for r in rows:
        name = r["engine"] + (" " + r["physics"] if "physics" in r else "")
        print(f"{name:34s} {r['batch']:7d} {r['rollouts_per_s']:11.1f} {r['steps_per_s']:12.0f} "
              f"{r['steps_per_s'] / best_c:9.2f} {r.get('compile_s', float('nan')):9.1f} "
              f"{r.get('peak_gib') or float('nan'):8.2f}")
    if check:
        print(f"C replay lift-verdict agreement with MJX: {check['lift_agreement']:.3f} "
              f"({check['worlds']} worlds), max rise difference "
              f"{check['max_rise_difference_m'] * 1000:.2f} mm")
    write()
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
