"""impl="c" against the physics limit: MuJoCo C stepping the same worlds' recorded controls open
loop, in one run on one machine.

    python benchmarks/physics_limit.py --out benchmarks/results/physics_limit.json

Per world set (`study`: 8 sizes x 16 seeds, the shape of a robustness study; `mixed`: 64 worlds
of distinct sizes, seeds 0..63; sizes across the robustness grid) and force test (off, on):

- impl c closed loop (evaluate_grasp, GraspConfig(impl="c")): a first call, then --repeats
  timed calls; rollouts/s of the median call;
- the limit: the controls and object forces impl c applied (record_rollouts), replayed open
  loop by mujoco.rollout on every thread with the worlds' own models (built outside the clock),
  --repeats timed replays, median; with the force test on, the limit's time also counts the
  force test's steps at the same step rate (6 directions x force_steps for each world that held
  its object, as impl c steps them);
- MJX-JAX (float32) at --mjx-batch worlds of the set (one compile serves force test on and off),
  a timed second call;
- impl c's share of the limit, and the verdicts of MJX-JAX against impl c on its worlds.

The JSON is rewritten after every row.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import sys
import time

import numpy as np


def world_sets(n_sizes: int = 8, n_seeds: int = 16, n_mixed: int = 64) -> dict:
    """{name: (sizes (B, 3) m, seeds (B,))}: a study of sizes x seeds, and distinct sizes."""
    sys.path.insert(0, str(pathlib.Path(__file__).parent))
    from warp_profile import mixed_sizes  # noqa: PLC0415

    grid = mixed_sizes(n_sizes, seed=1)
    return {"study": (np.repeat(grid, n_seeds, axis=0), np.tile(np.arange(n_seeds), n_sizes)),
            "mixed": (mixed_sizes(n_mixed), np.arange(n_mixed))}


def _median_time(fn, repeats: int) -> tuple[float, list]:
    each = []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        fn()
        each.append(time.perf_counter() - t0)
    return float(np.median(each)), each


def closed_loop(mg, scene, sizes, seeds, cfg, repeats: int) -> tuple[dict, object]:
    t0 = time.perf_counter()
    mg.evaluate_grasp(scene, sizes, seeds, cfg)
    first = time.perf_counter() - t0
    out = {}
    sec, each = _median_time(lambda: out.update(res=mg.evaluate_grasp(scene, sizes, seeds, cfg)),
                             repeats)
    res = out["res"]
    return dict(first_call_s=first, seconds=sec, seconds_each=each,
                rollouts_per_s=len(seeds) / sec,
                verdicts="".join("1" if v else "0" for v in np.asarray(res.success))), res


def open_loop(mg, scene, sizes, seeds, cfg, repeats: int) -> dict:
    """The limit: impl c's recorded controls stepped open loop on every thread."""
    from mjxgrasp.batch.evaluate import record_rollouts  # noqa: PLC0415
    from mjxgrasp.grasp.planner import strategy_scene  # noqa: PLC0415
    from mjxgrasp.model.c_model import c_model  # noqa: PLC0415
    from mjxgrasp.replay.crosscheck import replay  # noqa: PLC0415
    from mjxgrasp.sim.c_rollout import world_model_keys  # noqa: PLC0415
    from mjxgrasp.sim.force_sequential import holds_object  # noqa: PLC0415

    res, rec = record_rollouts(scene, sizes, seeds, cfg.replace(force_test=False))
    sc = strategy_scene(scene, cfg.grasp_strategy)
    models = [c_model(sc, np.array(s), mass, cfg.friction, cfg.physics, cfg.torsional_friction,
                      cfg.rolling_friction) for s, mass in world_model_keys(sc, cfg, sizes)]
    sec, each = _median_time(
        lambda: replay(sc, models, rec["qpos0"], rec["ctrl"], rec["force"]), repeats)
    b, t = rec["ctrl"].shape[:2]
    held = int(np.sum(holds_object(cfg, np.asarray(res.lift_passed), np.asarray(res.diverged))))
    force_steps = held * 6 * cfg.force_steps if cfg.force_test else 0
    step_rate = b * t / sec
    limit_s = (b * t + force_steps) / step_rate
    return dict(steps_per_world=t, force_test_steps=force_steps, replay_seconds=sec,
                replay_seconds_each=each, steps_per_s=step_rate, limit_seconds=limit_s,
                rollouts_per_s=b / limit_s, threads=os.cpu_count())


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sets", nargs="+", default=["study", "mixed"])
    p.add_argument("--force-test", nargs="+", choices=("off", "on"), default=["off", "on"])
    p.add_argument("--repeats", type=int, default=3, help="timed calls (median)")
    p.add_argument("--mjx-batch", type=int, default=8, help="MJX-JAX worlds (0: skip)")
    p.add_argument("--study-seeds", type=int, default=16, help="seeds per size of `study`")
    p.add_argument("--mixed-worlds", type=int, default=64, help="worlds of `mixed`")
    p.add_argument("--pools", nargs="+", choices=("threads", "processes"), default=["threads"],
                   help="impl c's workers (GraspConfig.c_processes), a row each")
    p.add_argument("--out", type=pathlib.Path, required=True)
    a = p.parse_args(argv)
    import jax  # noqa: PLC0415

    import mjxgrasp as mg  # noqa: PLC0415

    scene = mg.load_scene()
    doc = dict(cpu=platform.processor() or platform.machine(), cores=os.cpu_count(),
               jax=jax.__version__, date=time.strftime("%Y-%m-%d %H:%M"), rows=[])

    def write(row):
        doc["rows"].append(row)
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(doc, indent=1))
        print(json.dumps({k: v for k, v in row.items() if not k.endswith("each")
                          and k != "verdicts"}), flush=True)

    sets = world_sets(n_seeds=a.study_seeds, n_mixed=a.mixed_worlds)
    for name in a.sets:
        sizes, seeds = sets[name]
        for force in a.force_test:
            for pool in a.pools:
                cfg = mg.GraspConfig(impl="c", force_test=force == "on",
                                     c_processes=pool == "processes")
                c, res = closed_loop(mg, scene, sizes, seeds, cfg, a.repeats)
                limit = open_loop(mg, scene, sizes, seeds, cfg, a.repeats)
                row = dict(set=name, worlds=len(seeds),
                           distinct_sizes=len(np.unique(sizes, axis=0)),
                           force_test=cfg.force_test, pool=pool, impl_c=c, limit=limit,
                           share_of_limit=c["rollouts_per_s"] / limit["rollouts_per_s"])
                if a.mjx_batch:
                    k = a.mjx_batch
                    jcfg = cfg.replace(impl="jax")
                    j, jres = closed_loop(mg, scene, sizes[:k], seeds[:k], jcfg, 1)
                    row["mjx_jax"] = dict(j, worlds=k, agreement_with_c=float(np.mean(
                        np.asarray(jres.success) == np.asarray(res.success)[:k])))
                    row["c_over_mjx"] = c["rollouts_per_s"] / j["rollouts_per_s"]
                write(row)
    return 0


if __name__ == "__main__":
    sys.exit(main())
