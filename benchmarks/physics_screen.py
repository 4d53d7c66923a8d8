"""Screen physics settings on the CPU: MuJoCo C replays of one recorded mixed batch.

    python benchmarks/physics_screen.py --worlds 64 --out benchmarks/results/physics_screen.json
    python benchmarks/physics_screen.py --worlds 64 --strategy opposition --torsional 0.005 \
        --rolling 0.0001 --inputs benchmarks/results/opposition_64.npz \
        --out benchmarks/results/physics_screen_opposition.json

The mixed batch of benchmarks/agreement.py (sizes across the robustness grid, frictions 0.3 /
0.6 / 1.0, masses 0.2 / 0.411 / 2 / 5 kg) is recorded once in MJX (controls and object forces
of every step; --inputs caches them in an .npz). Each variant edits the MuJoCo C model of every
world (solver iterations, tolerance, cone, condim, impratio, the palm pair), the recorded inputs
are replayed open loop with mujoco.rollout, and the protocol's checks are recomputed from the C
trajectory (crosscheck.c_verdicts). Reported per variant: verdict agreement with the paper
model's own C replay and with MJX, object-path difference, mean solver iterations and
constraint rows per step, and C's time per step (a first guide to what a setting costs; GPU
costs are measured by benchmarks/warp_profile.py). The closed loop (fingers that overshoot
until they touch) is replayed as recorded, so a variant that changes when fingers touch is
judged on the paper model's controls.

--strategy, --torsional and --rolling record and replay the batch under that GraspConfig
(grasp_strategy, torsional_friction, rolling_friction): the hand mounted for the strategy
(planner.strategy_scene) in MJX and in every C model, and those spin / roll coefficients on the
hand and the object. The point-contact variants (condim 3 / 4, both cones, fewer iterations, no
palm collisions) are meant for "opposition", which holds by Coulomb friction alone.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys
import time

import mujoco
import mujoco.rollout
import numpy as np

import mjxgrasp as mg
from mjxgrasp.model.c_model import c_model
from mjxgrasp.replay.crosscheck import CONTROL, c_verdicts, replay_inputs
from mjxgrasp.batch.evaluate import record_rollouts
from mjxgrasp.grasp.planner import strategy_scene

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from agreement import mixed_batch  # noqa: E402
from step_profile import condim_edit, no_palm_edit  # noqa: E402


def variants(scene):
    """name -> edit(m) of a compiled MjModel in place."""
    def opt(**kw):
        def f(m):
            for k, v in kw.items():
                setattr(m.opt, k, v)
        return f

    def condim(c, cone=None):
        return condim_edit(scene, c, cone)

    def both(*fs):
        def f(m):
            for g in fs:
                g(m)
        return f

    no_palm = no_palm_edit(scene)
    pyr = mujoco.mjtCone.mjCONE_PYRAMIDAL
    ell = mujoco.mjtCone.mjCONE_ELLIPTIC
    out = {
        "paper (condim 6 elliptic, Newton 30/20, tol 1e-8)": lambda m: None,
        "iterations 10/10": opt(iterations=10, ls_iterations=10),
        "iterations 5/5": opt(iterations=5, ls_iterations=5),
        "tolerance 1e-6": opt(tolerance=1e-6),
        "tolerance 1e-5, ls_tolerance 0.1": opt(tolerance=1e-5, ls_tolerance=0.1),
        "condim 4 elliptic + tolerance 1e-6": both(condim(4, ell), opt(tolerance=1e-6)),
        "condim 6 pyramidal": condim(6, pyr),
        "impratio 10 (DexGraspBench)": opt(impratio=10.0),
        "no palm-object pair": no_palm,
        "CG solver": opt(solver=mujoco.mjtSolver.mjSOL_CG),
    }
    # point contacts: condim 3 (sliding friction only) or 4 (plus torsional), either cone, with
    # fewer solver iterations and without the palm's collisions (no_palm_edit)
    for c in (3, 4):
        for cone_name, cone in (("pyramidal", pyr), ("elliptic", ell)):
            name = f"condim {c} {cone_name}"
            out[name] = condim(c, cone)
            for n in (10, 5):
                out[f"{name} + iterations {n}/{n}"] = both(condim(c, cone),
                                                            opt(iterations=n, ls_iterations=n))
            out[f"{name} + palm collisions off"] = both(condim(c, cone), no_palm)
            for n in (10, 5):
                out[f"{name} + palm collisions off + iterations {n}/{n}"] = both(
                    condim(c, cone), no_palm, opt(iterations=n, ls_iterations=n))
    return out


def screen_config(strategy="thumb_over", torsional=None, rolling=None):
    """The GraspConfig the batch is recorded and judged under (force test off)."""
    return mg.GraspConfig(force_test=False, grasp_strategy=strategy, torsional_friction=torsional,
                          rolling_friction=rolling)


def _recorded_under(cfg):
    return np.array([cfg.grasp_strategy, repr(cfg.torsional_friction), repr(cfg.rolling_friction)])


def record(scene, n, path=None, cfg=None):
    """Replay inputs and MJX verdicts of the n-world mixed batch under cfg (screen_config();
    friction and mass per world), cached in `path` (refused when cached under another
    strategy / torsional / rolling friction or worlds)."""
    cfg = screen_config() if cfg is None else cfg
    if path is not None and pathlib.Path(path).exists():
        z = np.load(path)
        rec = {k: z[k] for k in z.files}
        under = rec.get("recorded_under", _recorded_under(screen_config()))
        if list(under) != list(_recorded_under(cfg)) or len(rec["seeds"]) != n:
            raise SystemExit(f"--inputs {path}: recorded under {list(under)} with "
                             f"{len(rec['seeds'])} worlds, not {list(_recorded_under(cfg))}, {n}")
        return rec
    sizes, fr, ms, seeds = mixed_batch(n)
    keys = ("qpos0", "ctrl", "force", "object_pos")
    out = {k: [None] * n for k in keys + ("success", "failure", "plan_usable")}
    for f, m in sorted(set(zip(fr, ms))):
        idx = np.flatnonzero((fr == f) & (ms == m))
        res, rec = record_rollouts(scene, sizes[idx], seeds[idx],
                                   cfg.replace(friction=float(f), object_mass=float(m)))
        r = res.to_numpy()
        for j, i in enumerate(idx):
            for k in keys:
                out[k][i] = rec[k][j]
            for k in ("success", "failure", "plan_usable"):
                out[k][i] = r[k][j]
    out = {k: np.asarray(v) for k, v in out.items()}
    out.update(sizes=sizes, friction=fr, mass=ms, seeds=seeds, recorded_under=_recorded_under(cfg))
    if path is not None:
        pathlib.Path(path).parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, **out)
    return out


def replay_variant(scene, rec, edit, threads, cfg=None, repeats=1):
    """C replay of the recorded batch on models edited by `edit`; scene mounted for
    cfg.grasp_strategy (strategy_scene), cfg as recorded (screen_config()). The replay is
    timed `repeats` times (the fastest counts: a shared machine's noise only adds)."""
    cfg = screen_config() if cfg is None else cfg
    models = []
    for s, f, mass in zip(rec["sizes"], rec["friction"], rec["mass"]):
        m = c_model(scene, s, float(mass), float(f), torsional=cfg.torsional_friction,
                    rolling=cfg.rolling_friction)
        edit(m)
        models.append(m)
    init, control = replay_inputs(scene, models, rec["qpos0"], rec["ctrl"], rec["force"])
    nthread = max(1, min(threads, len(models)))
    datas = [mujoco.MjData(models[0]) for _ in range(nthread)]
    seconds = np.inf
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        state, _ = mujoco.rollout.rollout(models, datas, init, control, control_spec=CONTROL)
        seconds = min(seconds, time.perf_counter() - t0)
    nq = models[0].nq
    nv = models[0].nv
    qpos = np.concatenate([rec["qpos0"][:, None], state[:, :, 1:1 + nq]], axis=1)
    qvel = np.concatenate([np.zeros((len(models), 1, nv)), state[:, :, 1 + nq:1 + nq + nv]],
                          axis=1)  # the replay starts at rest
    v = c_verdicts(scene, cfg, models, qpos, rec["plan_usable"], qvel=qvel)
    # solver effort: one world's replay, step by step (mujoco.rollout keeps no per-step stats)
    iters, rows = [], []
    for w in range(min(8, len(models))):
        m, d = models[w], mujoco.MjData(models[w])
        mujoco.mj_setState(m, d, init[w], mujoco.mjtState.mjSTATE_FULLPHYSICS)
        for t in range(control.shape[1]):
            mujoco.mj_setState(m, d, control[w, t], CONTROL)
            mujoco.mj_step(m, d)
            iters.append(int(d.solver_niter[0]))
            rows.append(int(d.nefc))
    steps = control.shape[0] * control.shape[1]
    return v, qpos, dict(c_seconds=seconds, c_us_per_step_thread=1e6 * seconds * nthread / steps,
                         solver_iterations_mean=float(np.mean(iters)),
                         solver_iterations_p99=float(np.percentile(iters, 99)),
                         rows_mean=float(np.mean(rows)), rows_max=int(np.max(rows)))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--worlds", type=int, default=64)
    p.add_argument("--threads", type=int, default=os.cpu_count())
    p.add_argument("--inputs", type=pathlib.Path, help=".npz cache of the recorded batch")
    p.add_argument("--repeats", type=int, default=1,
                   help="time each variant's C replay this many times, report the fastest")
    p.add_argument("--only", nargs="*", help="substrings of variant names")
    p.add_argument("--strategy", default="thumb_over", choices=mg.config.GRASP_STRATEGIES,
                   help="GraspConfig.grasp_strategy of the recording and the C models")
    p.add_argument("--torsional", type=float, help="GraspConfig.torsional_friction, m")
    p.add_argument("--rolling", type=float, help="GraspConfig.rolling_friction, m")
    p.add_argument("--out", type=pathlib.Path,
                   default=pathlib.Path("benchmarks/results/physics_screen.json"))
    a = p.parse_args(argv)
    cfg = screen_config(a.strategy, a.torsional, a.rolling)
    scene = strategy_scene(mg.load_scene(), cfg.grasp_strategy)
    rec = record(scene, a.worlds, a.inputs, cfg)
    oq = scene.object_qpos
    rows, ref = [], None
    for name, edit in variants(scene).items():
        if a.only and not any(s in name for s in a.only) and ref is not None:
            continue
        v, qpos, stats = replay_variant(scene, rec, edit, a.threads, cfg, a.repeats)
        path = qpos[:, 1:, oq:oq + 3]
        if ref is None:
            ref = (v, path)
        dpath = np.linalg.norm(path - ref[1], axis=-1).max(axis=1)
        row = dict(variant=name, success_rate=float(np.mean(v["success"])),
                   agree_paper_c=float(np.mean(v["success"] == ref[0]["success"])),
                   failure_agree_paper_c=float(np.mean(v["failure"] == ref[0]["failure"])),
                   c_failures={c: int(np.sum(v["failure"] == i)) for i, c in
                               enumerate(mg.FAILURE_CAUSES) if np.any(v["failure"] == i)},
                   agree_mjx=float(np.mean(v["success"] == rec["success"])),
                   max_path_vs_paper_c_m=float(np.nanmax(dpath)),
                   median_path_vs_paper_c_m=float(np.nanmedian(dpath)), **stats)
        rows.append(row)
        print(f"{name:48s} held {row['success_rate']:.3f}  agree C-paper {row['agree_paper_c']:.3f}"
              f"  cause {row['failure_agree_paper_c']:.3f}  agree MJX {row['agree_mjx']:.3f}"
              f"  path max {1000 * row['max_path_vs_paper_c_m']:6.1f} mm"
              f"  iters {row['solver_iterations_mean']:5.1f}  rows {row['rows_mean']:5.1f}/"
              f"{row['rows_max']}  C {row['c_us_per_step_thread']:6.1f} us/step", flush=True)
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(dict(
            worlds=a.worlds, grasp_strategy=cfg.grasp_strategy,
            torsional_friction=cfg.torsional_friction, rolling_friction=cfg.rolling_friction,
            threads=a.threads, repeats=a.repeats,
            mjx_success_rate=float(np.mean(rec["success"])), rows=rows),
            indent=1))
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
