"""Where an impl="warp" grasp rollout spends its time: bare steps, per-step pieces, stages.

    python benchmarks/warp_profile.py --batches 4096 16384 --out benchmarks/results/warp_profile.json

Three tables, one JSON row each, the file rewritten after every row (a run cut short keeps what
it measured):
  pieces   a vmapped lax.scan of MJX-Warp steps from a real grasp state (benchmarks/data/
           grasp_states.npz, the hand squeezing the cracker box at the judged step), with the
           rollout's per-step work added one piece at a time: the divergence freeze (finite
           checks and Data.where), the hand-object contact gathering (sort of the shared buffer,
           or this world's constraint rows), the contact reads with Algorithm 1 and the finger
           touch test. ms per step is the difference of a long and a short scan (setup cancels).
  variants the bare step under model variants (buffer sizes, solver iterations, cones, condim,
           the palm pair): which physics setting costs what.
  stages   evaluate_grasp's two compiled stages on a mixed batch: the plan (planner + IK on
           MJX-JAX) and the simulation (632 steps, force test off and on), timed apart.
  c_closed evaluate_grasp with impl="c" (the closed-loop rollout in MuJoCo C on --threads
           threads) on the same mixed worlds (at most --c-batch): the project's own CPU path.
The MuJoCo C pool (benchmarks/throughput.py's replay of recorded rollouts) runs first.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import pathlib
import sys
import time

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

import mjxgrasp as mg
from mjxgrasp import mjx_compat
from mjxgrasp.batch.sharding import local_mesh
from mjxgrasp.batch import plans
from mjxgrasp.sim import warp_backend as wb
from mjxgrasp.metrics.checks import validate_grasp
from mjxgrasp.sim.contacts import finger_touching, hand_contacts
from mjxgrasp.metrics.thresholds import state_ok

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from sorted_contacts import world_contacts  # noqa: E402
from step_profile import DATA, variants as model_variants  # noqa: E402

PIECES = ("step", "freeze", "gather_sort", "gather_rows", "contacts_sort", "contacts_rows",
          "state_freeze_rows")


def _warp_model(m_c: mujoco.MjModel, graph_mode=None) -> mjx.Model:
    with jax.ensure_compile_time_eval():
        m = mjx.put_model(m_c, impl="warp", device=jax.local_devices()[0], graph_mode=graph_mode)
    return m.replace(opt=m.opt.replace(_impl=m.opt._impl.replace(warn_overflow=0)))


def make_runner(scene, m_c, batch, per_world, njmax, piece, steps, graph_mode=None):
    """jit(qpos, qvel, ctrl (B, .)) -> summary after `steps` steps with the given piece set."""
    m = _warp_model(m_c, graph_mode)
    cap = wb.Capacity(nworld=batch, contact_slots=per_world * batch, njmax=njmax,
                      hand_slots=wb.capacity(scene, 1).hand_slots)
    tmpl = wb.template_data(m_c, njmax)
    cfg = mg.GraspConfig()

    def world(qpos, qvel, ctrl, w):
        d = mjx_compat.grow_contacts(tmpl, cap.contact_slots)
        d = mjx.forward(m, d.replace(qpos=qpos, qvel=qvel, ctrl=ctrl))

        def body(c, t):
            d, diverged, acc = c
            d_new = mjx.step(m, d)
            if piece != "step":
                ok = state_ok(d_new.qpos, d_new.qvel)
                slots = None
                if piece in ("gather_sort", "contacts_sort"):
                    wc = world_contacts(scene, d_new, w, cap)
                elif piece in ("gather_rows", "contacts_rows", "state_freeze_rows"):
                    wc = wb.world_contacts_rows(scene, d_new, cap)
                else:
                    wc = None
                if wc is not None:
                    slots = wc.slots
                    ok = ok & ~wc.truncated & ~wb.buffer_overflow(d_new)
                    acc = acc + jnp.sum(slots >= 0)
                diverged = diverged | ~ok
                if piece == "state_freeze_rows":
                    d_new = wb.freeze_state(d_new, d, diverged)
                else:
                    d_new = d_new.where(diverged, d)
                if piece.startswith("contacts") or piece == "state_freeze_rows":
                    con = hand_contacts(scene, d_new, slots)
                    valid = validate_grasp(con.pos, con.normal, con.mask, cfg).valid
                    touching = finger_touching(con, scene.hand.n_fingers)
                    acc = acc + valid + jnp.sum(touching) + jnp.sum(con.force)
            return (d_new, diverged, acc), None

        c0 = (d, jnp.array(False), jnp.zeros((), jnp.float32))
        (d, diverged, acc), _ = jax.lax.scan(body, c0, jnp.arange(steps))
        i = d._impl
        return dict(qpos=d.qpos, diverged=diverged, acc=acc, nefc=i.nefc,
                    niter=i.solver_niter, nacon=i.nacon[0],
                    overflow=wb.buffer_overflow(d))

    return jax.jit(jax.vmap(world, in_axes=(0, 0, 0, 0)))


def judge_state(scene, batch):
    z = np.load(DATA)
    k = list(z["phases"]).index("judge")
    nq, nv = int(z["nq"]), int(z["nv"])
    n = z["state"].shape[0]
    idx = np.arange(batch) % n
    state, ctrl = z["state"][idx, k], z["ctrl"][idx, k]
    f32 = np.float32
    return (jnp.asarray(state[:, 1:1 + nq], f32), jnp.asarray(state[:, 1 + nq:1 + nq + nv], f32),
            jnp.asarray(ctrl, f32), jnp.arange(batch, dtype=jnp.int32))


def time_piece(scene, m_c, batch, per_world, njmax, piece, short, long, repeats=3,
               graph_mode=None):
    args = judge_state(scene, batch)
    out, times, compile_s = {}, {}, 0.0
    for steps in (short, long):
        fn = make_runner(scene, m_c, batch, per_world, njmax, piece, steps, graph_mode)
        t0 = time.perf_counter()
        r = jax.block_until_ready(fn(*args))
        compile_s += time.perf_counter() - t0
        ts = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            r = jax.block_until_ready(fn(*args))
            ts.append(time.perf_counter() - t0)
        times[steps] = float(np.median(ts))
        out = r
    per_step = (times[long] - times[short]) / (long - short)
    niter = np.asarray(out["niter"])
    return dict(batch=batch, contacts_per_world=per_world, njmax=njmax, piece=piece,
                ms_per_step=1000 * per_step, steps_per_s=batch / per_step,
                first_calls_s=compile_s, short_s=times[short], long_s=times[long],
                steps=[short, long], diverged=int(np.sum(np.asarray(out["diverged"]))),
                finite=bool(np.all(np.isfinite(np.asarray(out["qpos"])))),
                nefc_max=int(np.max(np.asarray(out["nefc"]))),
                nefc_mean=float(np.mean(np.asarray(out["nefc"]))),
                nacon=int(np.asarray(out["nacon"]).ravel()[0]),
                solver_niter_mean=float(niter.mean()), solver_niter_max=int(niter.max()),
                overflowed=int(np.sum(np.asarray(out["overflow"]))))


def mixed_sizes(n, seed=0):
    """n box sizes across the robustness grid (x 30-120 mm, y 98-218 mm, z 150-210 mm)."""
    rng = np.random.default_rng(seed)
    return np.stack([rng.uniform(0.03, 0.12, n), rng.uniform(0.098, 0.218, n),
                     rng.uniform(0.15, 0.21, n)], axis=1)


def time_stages(scene, batch, cfg, repeats=1):
    """Plan stage and simulation stage of evaluate_grasp at `batch` mixed worlds, apart."""
    from mjxgrasp.grasp.planner import strategy_scene  # noqa: PLC0415

    given = scene
    scene = strategy_scene(scene, cfg.grasp_strategy)  # the hand mounted as evaluate_grasp does
    mesh = local_mesh()
    dtype = np.dtype(jnp.zeros(()).dtype)
    size = mixed_sizes(batch).astype(dtype)
    seed = np.arange(batch, dtype=np.uint32)
    row = dict(batch=batch, impl=cfg.impl, force_test=cfg.force_test,
               warp_contacts=cfg.warp_contacts, warp_njmax=cfg.warp_njmax,
               physics=getattr(cfg, "physics", "paper"))
    t0 = time.perf_counter()
    planned = jax.block_until_ready(plans._plan(scene, size, cfg, mesh))
    row["plan_first_s"] = time.perf_counter() - t0
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        planned = jax.block_until_ready(plans._plan(scene, size, cfg, mesh))
        ts.append(time.perf_counter() - t0)
    row["plan_s"] = float(np.median(ts))
    if importlib.util.find_spec("mjxgrasp.batch.engines") is not None:
        from mjxgrasp.batch import engines  # noqa: PLC0415
        from mjxgrasp.batch.worlds import Batch  # noqa: PLC0415

        engine, rcfg = engines.resolve(cfg)
        worlds = Batch.of(given, size, seed, rcfg)  # mounts the hand itself
        args = engine.stage_inputs(worlds, np.arange(batch))

        def sim():
            return engine.simulate(worlds, args, planned, False)[0]
        plan_in_sim = 0.0
    else:  # an older mjxgrasp (a baseline run): the whole call, less the plan timed above
        def sim():
            return mg.evaluate_grasp(scene, size, seed, cfg)
        plan_in_sim = row["plan_s"]
    t0 = time.perf_counter()
    res = jax.block_until_ready(sim())
    row["sim_first_s"] = time.perf_counter() - t0 - plan_in_sim
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = jax.block_until_ready(sim())
        ts.append(time.perf_counter() - t0 - plan_in_sim)
    row["sim_s"] = float(np.median(ts))
    row["rollouts_per_s"] = batch / (row["plan_s"] + row["sim_s"])
    row["sim_rollouts_per_s"] = batch / row["sim_s"]
    row["success_rate"] = float(np.mean(np.asarray(res.success)))
    row["failures"] = np.bincount(np.asarray(res.failure), minlength=len(mg.FAILURE_CAUSES)).tolist()
    row["overflowed"] = 0 if res.overflow is None else int(np.sum(np.asarray(res.overflow)))
    row["verdicts"] = "".join("1" if v else "0" for v in np.asarray(res.success))
    row["failure_codes"] = "".join(str(int(v)) for v in np.asarray(res.failure))
    for f in ("peak_contacts", "peak_rows"):
        v = getattr(res, f, None)
        if v is not None:
            v = np.asarray(v)
            row[f + "_max"], row[f + "_p99"] = int(v.max()), float(np.percentile(v, 99))
            row[f + "_mean"] = float(v.mean())
    stats = jax.devices()[0].memory_stats() or {}
    row["peak_gib"] = stats.get("peak_bytes_in_use", 0) / 2**30
    return row


def time_twice(scene, batch, cfg, repeats=1):
    """evaluate_grasp on `batch` mixed worlds (mixed_sizes, seeds 0..B-1): the first call (its
    compiles included), then `repeats` timed calls; seconds and rollouts_per_s are the median
    call's (seconds_each: every timed call), the verdicts those of the last call."""
    size, seed = mixed_sizes(batch), np.arange(batch)
    t0 = time.perf_counter()
    mg.evaluate_grasp(scene, size, seed, cfg)
    first = time.perf_counter() - t0
    each = []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        res = mg.evaluate_grasp(scene, size, seed, cfg)
        each.append(time.perf_counter() - t0)
    sec = float(np.median(each))
    return dict(batch=batch, first_call_s=first, seconds=sec, seconds_each=each,
                rollouts_per_s=batch / sec,
                held=int(np.sum(res.success)), success_rate=float(np.mean(res.success)),
                verdicts="".join("1" if v else "0" for v in np.asarray(res.success)),
                failure_codes="".join(str(int(v)) for v in np.asarray(res.failure)))


def time_c_closed(scene, batch, force_test, threads):
    """impl="c" (the closed-loop rollout in MuJoCo C on `threads` threads): time_twice."""
    cfg = mg.GraspConfig(impl="c", force_test=force_test, c_threads=threads)
    return dict(engine=f"mjxgrasp impl c, {threads} thread(s)", force_test=force_test,
                **time_twice(scene, batch, cfg))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--batches", type=int, nargs="+", default=[8])
    p.add_argument("--steps", type=int, nargs=2, default=[10, 60], metavar=("SHORT", "LONG"))
    p.add_argument("--tables", nargs="+", default=["c", "pieces", "stages", "variants"])
    p.add_argument("--pieces", nargs="+", default=list(PIECES))
    p.add_argument("--sizing", type=int, nargs=2, action="append", metavar=("CONTACTS", "NJMAX"),
                   help="buffer sizes for the pieces table (repeatable); default 38 252")
    p.add_argument("--only", nargs="*", help="substrings of variant names to run")
    p.add_argument("--stage-configs", nargs="+", default=["default"],
                   help="'default' or GraspConfig fields as 'physics=fast,warp_contacts=16' "
                        "(impl is warp), each with the force test as --force-test says")
    p.add_argument("--force-test", choices=["off", "on", "both"], default="both",
                   help="stages table: the simulation stage without and/or with the force test")
    p.add_argument("--threads", type=int, default=os.cpu_count())
    p.add_argument("--c-batch", type=int, default=1024,
                   help="c_closed table: at most this many worlds (MuJoCo C runs them in turn)")
    p.add_argument("--c-inputs", type=pathlib.Path,
                   default=pathlib.Path(__file__).parent / "data" / "c_inputs_nominal16.npz")
    p.add_argument("--out", type=pathlib.Path,
                   default=pathlib.Path(f"benchmarks/results/warp_profile_{jax.default_backend()}.json"))
    a = p.parse_args(argv)
    scene = mg.load_scene()
    dev = jax.devices()[0]
    doc = dict(device=f"{dev.platform} {dev.device_kind}", host_threads=os.cpu_count(),
               mjxgrasp=str(pathlib.Path(mg.__file__).parent),
               date=time.strftime("%Y-%m-%d"),
               versions=dict(jax=jax.__version__, mujoco=mujoco.__version__), rows=[])

    def add(row):
        doc["rows"].append(row)
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(doc, indent=1))
        print(json.dumps({k: v for k, v in row.items() if k != "verdicts"}), flush=True)

    if "c" in a.tables:
        from throughput import c_replay  # noqa: PLC0415
        rows, check = c_replay(scene, 16, mg.GraspConfig(force_test=False), a.threads, a.c_inputs)
        for r in rows:
            add(dict(table="c", **r))
        add(dict(table="c_check", **check))
    if "c_closed" in a.tables:
        for b in sorted({min(b, a.c_batch) for b in a.batches}):
            for ft in {"off": (False,), "on": (True,), "both": (False, True)}[a.force_test]:
                try:
                    add(dict(table="c_closed", **time_c_closed(scene, b, ft, a.threads)))
                except Exception as e:  # noqa: BLE001
                    add(dict(table="c_closed", batch=b, force_test=ft, error=repr(e)[:400]))
    sizing = a.sizing or [(38, 252)]
    if "pieces" in a.tables:
        for b in a.batches:
            for per, nj in sizing:
                for piece in a.pieces:
                    try:
                        add(dict(table="pieces", **time_piece(scene, scene.mj_model, b, per, nj,
                                                               piece, *a.steps)))
                    except Exception as e:  # keep going: one failing piece must not end the run
                        add(dict(table="pieces", batch=b, piece=piece, error=repr(e)[:400]))
    if "stages" in a.tables:
        from agreement import parse_config  # noqa: PLC0415

        for spec in a.stage_configs:
            base = mg.GraspConfig() if spec == "default" else parse_config(spec)
            for ft in {"off": (False,), "on": (True,), "both": (False, True)}[a.force_test]:
                cfg = base.replace(impl="warp", force_test=ft)
                for b in a.batches:
                    try:
                        add(dict(table="stages", **time_stages(scene, b, cfg)))
                    except Exception as e:  # noqa: BLE001
                        add(dict(table="stages", batch=b, force_test=ft, error=repr(e)[:400]))
    if "variants" in a.tables:
        per, nj = sizing[-1]
        from mujoco.mjx.warp import types as mjxw_types  # noqa: PLC0415

        named = dict(model_variants(scene))
        named["graph_mode JAX (XLA captures the step)"] = "JAX"
        named["graph_mode NONE (no CUDA graph)"] = "NONE"
        for name, edit in named.items():
            if a.only and not any(s in name for s in a.only):
                continue
            m_c = mujoco.MjModel.from_xml_path(str(scene.path))
            gm = None
            if isinstance(edit, str):
                gm = getattr(mjxw_types.GraphMode, edit)
            else:
                edit(m_c)
            for b in a.batches:
                try:
                    add(dict(table="variants", variant=name,
                             **time_piece(scene, m_c, b, per, nj, "step", *a.steps,
                                          graph_mode=gm)))
                except Exception as e:  # noqa: BLE001
                    add(dict(table="variants", variant=name, batch=b, error=repr(e)[:400]))
    print(f"device: {doc['device']}")
    for r in doc["rows"]:
        if "ms_per_step" in r:
            print(f"{r['table']:8s} {r.get('variant', r['piece'])[:38]:38s} B={r['batch']:6d} "
                  f"{r['contacts_per_world']:3d}/{r['njmax']:4d} {r['ms_per_step']:8.3f} ms/step "
                  f"{r['steps_per_s'] / 1e6:6.2f} M/s niter {r['solver_niter_mean']:.1f}")
        elif "sim_s" in r:
            print(f"stages   ft={r['force_test']!s:5s} B={r['batch']:6d} plan {r['plan_s']:.3f} s "
                  f"sim {r['sim_s']:.3f} s -> {r['rollouts_per_s']:.0f} rollouts/s "
                  f"(first calls {r['plan_first_s']:.0f}+{r['sim_first_s']:.0f} s)")
        elif "rollouts_per_s" in r:
            print(f"{r['table']:8s} {r['engine']:38s} B={r['batch']} {r['rollouts_per_s']:.1f} "
                  "rollouts/s")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
