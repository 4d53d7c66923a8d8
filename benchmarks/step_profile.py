"""Where one batched MJX physics step of the grasp spends its time: model variants, same state.

    python benchmarks/step_profile.py --batches 2048 8192 --out benchmarks/results/step_profile.json

Each variant starts every world from a real grasp state (benchmarks/data/grasp_states.npz: the
hand squeezing the cracker box at the judged step and after the lift, recorded from a MuJoCo C
replay of an MJX rollout) and times a jit-compiled, vmapped lax.scan of `--steps` mjx.step calls.
Variants switch one thing at a time: solver iterations, solver type, contact dimension and cone,
which collision pairs exist, contacts or constraints disabled. The difference between variants
says where a step's time goes (collision, constraint solver, the rest of the dynamics); the
project's own per-step code is the difference to benchmarks/throughput.py's per-step time.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

import mjxgrasp as mg

DATA = pathlib.Path(__file__).parent / "data" / "grasp_states.npz"


def _hand_object_geoms(scene):
    return [g for g in range(scene.mj_model.ngeom) if scene.geom_finger[g] >= 0] + [scene.object_geom]


def condim_edit(scene, c, cone=None):
    """edit(m): contact dimension c on every hand and object geom (and cone, if given)."""
    ho = _hand_object_geoms(scene)

    def f(m):
        m.geom_condim[ho] = c
        if cone is not None:
            m.opt.cone = cone
    return f


def no_palm_edit(scene):
    """edit(m): the palm collides with nothing."""
    palm = [g for g in range(scene.mj_model.ngeom) if scene.geom_finger[g] == 5]

    def f(m):
        m.geom_contype[palm] = 0
        m.geom_conaffinity[palm] = 0
    return f


def variants(scene):
    """name -> function editing a fresh copy of the C model in place."""

    def base(m):
        pass

    def iters(n, ls):
        def f(m):
            m.opt.iterations, m.opt.ls_iterations = n, ls
        return f

    def cg(m):
        m.opt.solver = mujoco.mjtSolver.mjSOL_CG

    def condim(c, cone=None):
        return condim_edit(scene, c, cone)

    no_palm = no_palm_edit(scene)

    def flags(bits):
        def f(m):
            m.opt.disableflags |= bits
        return f

    def combo(m):
        condim(3, mujoco.mjtCone.mjCONE_PYRAMIDAL)(m)
        iters(4, 4)(m)
        no_palm(m)

    return {
        "base (condim 6 elliptic, Newton 30/20)": base,
        "solver iterations 8/8": iters(8, 8),
        "solver iterations 4/4": iters(4, 4),
        "solver iterations 1/1": iters(1, 1),
        "CG solver": cg,
        "condim 4 elliptic": condim(4),
        "condim 3 elliptic": condim(3),
        "condim 3 pyramidal": condim(3, mujoco.mjtCone.mjCONE_PYRAMIDAL),
        "no palm-object collision": no_palm,
        "condim 3 pyramidal + 4/4 + no palm": combo,
        "contacts disabled": flags(mujoco.mjtDisableBit.mjDSBL_CONTACT),
        "constraints disabled": flags(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT),
    }


def time_variant(m_c, qpos, qvel, ctrl, batch, steps, repeats=3):
    m = mjx.put_model(m_c)
    d = mjx.make_data(m)
    d = d.replace(qpos=jnp.asarray(qpos), qvel=jnp.asarray(qvel), ctrl=jnp.asarray(ctrl))
    d = mjx.forward(m, d)
    ncon = int(np.sum(np.asarray(d._impl.contact.dist) < 0))
    slots = int(d._impl.contact.dist.shape[0])
    nefc = int(d._impl.efc_J.shape[0]) if hasattr(d._impl, "efc_J") else -1
    db = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (batch,) + x.shape), d)

    @jax.jit
    def run(db):
        def body(d, _):
            return jax.vmap(mjx.step, in_axes=(None, 0))(m, d), None
        return jax.lax.scan(body, db, None, length=steps)[0]

    t0 = time.perf_counter()
    out = jax.block_until_ready(run(db))
    compile_s = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = jax.block_until_ready(run(out))
        times.append(time.perf_counter() - t0)
    t = min(times)
    finite = bool(np.all(np.isfinite(np.asarray(out.qpos))))
    return dict(batch=batch, steps=steps, compile_s=compile_s, ms_per_step=1000 * t / steps,
                steps_per_s=batch * steps / t, contacts_active=ncon, contact_slots=slots,
                efc_rows=nefc, finite=finite)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--batches", type=int, nargs="+", default=[64])
    p.add_argument("--steps", type=int, default=50)
    p.add_argument("--phase", default="judge", choices=["approach_end", "judge", "lifted"])
    p.add_argument("--only", nargs="*", help="substrings of variant names to run")
    p.add_argument("--impl", choices=["jax", "warp"], default="jax",
                   help="warp: the same variants as MJX-Warp steps (benchmarks/warp_profile.py's "
                        "variants table, which also has the per-step pieces and the stages)")
    p.add_argument("--out", type=pathlib.Path,
                   default=pathlib.Path(f"benchmarks/results/step_profile_{jax.default_backend()}.json"))
    a = p.parse_args(argv)
    if a.impl == "warp":
        import sys  # noqa: PLC0415

        sys.path.insert(0, str(pathlib.Path(__file__).parent))
        import warp_profile  # noqa: PLC0415 (this folder)

        return warp_profile.main(["--tables", "variants", "--batches", *map(str, a.batches),
                                  "--steps", str(max(1, a.steps // 5)), str(a.steps),
                                  "--out", str(a.out), *(["--only", *a.only] if a.only else [])])
    scene = mg.load_scene()
    z = np.load(DATA)
    k = list(z["phases"]).index(a.phase)
    nq, nv = int(z["nq"]), int(z["nv"])
    state, ctrl = z["state"][0, k], z["ctrl"][0, k]
    qpos, qvel = state[1:1 + nq], state[1 + nq:1 + nq + nv]
    dev = jax.devices()[0]
    print(f"device: {dev.platform} {dev.device_kind}; phase {a.phase}; {a.steps} steps per call")
    rows = []
    for name, edit in variants(scene).items():
        if a.only and not any(s in name for s in a.only):
            continue
        m_c = mujoco.MjModel.from_xml_path(str(scene.path))
        edit(m_c)
        for b in a.batches:
            try:
                r = dict(variant=name, **time_variant(m_c, qpos, qvel, ctrl, b, a.steps))
            except Exception as e:  # e.g. MJX 3.17 fails on a model with contacts disabled
                rows.append(dict(variant=name, batch=b, error=f"{type(e).__name__}: {e}"))
                print(f"{name:40s} B={b:6d} failed: {rows[-1]['error'][:100]}", flush=True)
                continue
            rows.append(r)
            print(f"{name:40s} B={b:6d} {r['ms_per_step']:8.2f} ms/step {r['steps_per_s']:11.0f} "
                  f"steps/s  compile {r['compile_s']:5.1f} s  contacts {r['contacts_active']}/"
                  f"{r['contact_slots']} efc {r['efc_rows']} finite {r['finite']}", flush=True)
            # written after every row, so a run cut short keeps what it measured
            a.out.parent.mkdir(parents=True, exist_ok=True)
            a.out.write_text(json.dumps(dict(device=f"{dev.platform} {dev.device_kind}",
                                             date=time.strftime("%Y-%m-%d"), phase=a.phase,
                                             rows=rows), indent=2))
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
