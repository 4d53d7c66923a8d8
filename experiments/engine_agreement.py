"""Issue 16: why MuJoCo C drops the 0.065 x 0.17 x 0.20 m box (friction 0.8, 0.9 kg) that MJX holds.

Stages (each its own process; heavy, run with nice and JAX_COMPILATION_CACHE_DIR):

  record   record_rollouts (MJX-JAX, float32) for the box, seeds 0..S-1 -> OUT/rec.npz
  c        open-loop replay of rec.npz in MuJoCo C (mj_step loop) -> OUT/c_<tag>.npz
           [--iterations N --tolerance T --ls-iterations N --no-warmstart]
  mjx      open-loop replay of rec.npz in MJX-JAX (lax.scan of mjx.step, same model as
           evaluate_grasp builds) -> OUT/mjx_<tag>.npz [--x64 --iterations N --tolerance T
           --no-warmstart]
  compare  object-path deviations between every pair of saved runs, the first step they part,
           and per-step hand-object contact count / normal force / solver iterations there

    PYTHONPATH=. nice -n 10 python experiments/engine_agreement.py record --out /tmp/agree_out

Findings (CPU, mujoco 4.0.1, mujoco-mjx 3.17.0, jax 0.10.2; seeds 0 and 1 give the same path up
to the perturbation, world 0 quoted; rise = object z gain from the judged step 339 to 531):

  models   every physics field agrees within float32 rounding (tests/test_crosscheck.py::
           test_mjx_and_c_models_agree). Differing fields, none read by MJX-JAX's step: dof_M0
           (object dofs stay at 0.411 kg; MJX-JAX never reads it), stat.* (MJX scales the
           solver's stopping rule by trace(M), not stat.meaninertia), cam/light_poscom0
           (rendering), _impl.geom_rbound_hfield (only for height-field collisions).
  paths    recorded MJX rollout (float32, batch of 8): rise 96.1 mm, held.
           open-loop replays of the same ctrl/force:
             C, paper settings (tol 1e-8, 30 it)      rise  4.2 mm  dropped (niter <= 10)
             C, tol 1e-14, 200 it, 100 ls it           rise  2.7 mm  dropped
             C, tol 1e-5 ("fast")                      rise 88.8 mm  held
             MJX float32 (single world)                rise 84.6 mm  held (12 mm off the recording)
             MJX float32, 100 it, 50 ls it             rise 86.0 mm  held
             MJX float64                               rise  2.7 mm  dropped, 0.00 mm from tight C
             MJX float64, tol 1e-5                     rise  2.7 mm  dropped (same path)
           Paths part at step ~174-176 (0.01 mm, closing), by 0.3 mm at the judge (339), and
           > 1 mm at 364-373, in the lift: the converged solves lose the hand contacts (5 -> 1
           by step 380, 0 by 410), float32 MJX loses them too (0 at 370) but regrips (5 from
           400 on). Contact count and summed normal force at the judge: 5 / 57.7 N (f64, tight
           C), 5 / 59.7 N (C paper), 5 / 65.2 N (MJX f32).
  verdict  an engine-precision difference at a marginal grip, not a model bug: the converged
           float64 physics (two engines, identical to 0.00 mm) drops the box; float32 MJX (any
           iteration count) and loosely converged C hold it. C is right here.
  mixed    benchmarks/crosscheck_table.py (64 worlds, docs/engine_agreement.md): paper float32
           agrees with C on 63/64 verdicts (the one miss is this box), fast on 62/64, float64
           on 62/64 (both misses a contact count at the judged step: MJX 1, C 5, on boxes
           both lift). In its 8-world batch float32 MJX holds this box with nothing to tell
           it from a robust hold (>= 1 contact all through the lift, the usual sag), so the
           fragility flag (mjxgrasp.metrics.margin) does not catch it; the sweep's engine check does.
"""

from __future__ import annotations

import argparse
import glob
import os
import sys

import numpy as np

SIZE = (0.065, 0.17, 0.20)
FRICTION, MASS = 0.8, 0.9


def _cfg():
    import mjxgrasp as mg
    return mg.GraspConfig(friction=FRICTION, object_mass=MASS, impl="jax")


def record(a):
    import mjxgrasp as mg
    from mjxgrasp.batch.evaluate import record_rollouts
    scene = mg.load_scene()
    size = np.tile(np.array(SIZE), (a.seeds, 1))
    res, rec = record_rollouts(scene, size, np.arange(a.seeds), _cfg())
    np.savez(f"{a.out}/rec.npz", success=np.asarray(res.success),
             lift=np.asarray(res.lift_passed), **rec)
    print("MJX success", np.asarray(res.success), "rise", np.asarray(res.object_rise))


def _hand_obj(scene, g1, g2):
    o = scene.object_geom
    return ((g1 == o) & (scene.geom_finger[g2] >= 0)) | ((g2 == o) & (scene.geom_finger[g1] >= 0))


def c_replay(a):
    import mujoco
    import mjxgrasp as mg
    from mjxgrasp.model.c_model import c_model
    scene = mg.load_scene()
    rec = np.load(f"{a.out}/rec.npz")
    m = c_model(scene, SIZE, MASS, FRICTION)
    if a.iterations:
        m.opt.iterations = a.iterations
    if a.ls_iterations:
        m.opt.ls_iterations = a.ls_iterations
    if a.tolerance is not None:
        m.opt.tolerance = a.tolerance
    if a.no_warmstart:
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_WARMSTART
    d = mujoco.MjData(m)
    b, t = rec["ctrl"].shape[:2]
    ob, oq = scene.object_body, scene.object_qpos
    out = {k: np.zeros((b, t) + s) for k, s in
           dict(obj=(3,), ncon=(), fn=(), niter=(), mind=()).items()}
    for w in range(b):
        mujoco.mj_resetData(m, d)
        d.qpos[:] = rec["qpos0"][w]
        mujoco.mj_forward(m, d)
        for k in range(t):
            d.ctrl[:] = rec["ctrl"][w, k]
            d.xfrc_applied[:] = 0
            d.xfrc_applied[ob, :3] = rec["force"][w, k]
            mujoco.mj_step(m, d)
            out["obj"][w, k] = d.qpos[oq:oq + 3]
            sel = [i for i in range(d.ncon)
                   if _hand_obj(scene, d.contact[i].geom1, d.contact[i].geom2)
                   and d.contact[i].dist < 0]
            out["ncon"][w, k] = len(sel)
            out["fn"][w, k] = sum(d.efc_force[d.contact[i].efc_address] for i in sel)
            out["mind"][w, k] = min([d.contact[i].dist for i in sel], default=0.0)
            out["niter"][w, k] = d.solver_niter[0]
    np.savez(f"{a.out}/c_{a.tag}.npz", **out)
    _report(scene, rec, out, f"c_{a.tag}")


def mjx_replay(a):
    import jax
    if a.x64:
        jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    from mujoco import mjx
    import mjxgrasp as mg
    from mjxgrasp.sim.world import jax_model, with_friction
    from mjxgrasp.model.scene import object_model
    scene = mg.load_scene()
    rec = np.load(f"{a.out}/rec.npz")
    dt = jnp.float64 if a.x64 else jnp.float32
    # the model evaluate_grasp integrates (batch.stages.compiled_simulation), one world
    base = mjx.put_model(scene.mj_model) if a.x64 else jax_model(scene, "paper")
    base = with_friction(scene, base, jnp.asarray(FRICTION, dt))
    m = object_model(scene, base, jnp.asarray(SIZE, dt), jnp.asarray(MASS, dt))
    opt = {}
    if a.iterations:
        opt["iterations"] = a.iterations
    if a.ls_iterations:
        opt["ls_iterations"] = a.ls_iterations
    if a.tolerance is not None:
        opt["tolerance"] = jnp.asarray(a.tolerance, dt)
    if a.no_warmstart:
        opt["disableflags"] = m.opt.disableflags | mjx.DisableBit.WARMSTART
    if opt:
        m = m.replace(opt=m.opt.replace(**opt))
    ob, oq = scene.object_body, scene.object_qpos
    o = scene.object_geom
    gf = jnp.asarray(scene.geom_finger)

    def run(q0, ctrl, force):
        d0 = mjx.make_data(m)
        d0 = mjx.forward(m, d0.replace(qpos=q0))

        def step(d, x):
            c, f = x
            d = mjx.step(m, d.replace(ctrl=c, xfrc_applied=d.xfrc_applied.at[ob, :3].set(f)))
            con = d._impl.contact
            g1, g2 = con.geom[:, 0], con.geom[:, 1]
            sel = (((g1 == o) & (gf[g2] >= 0)) | ((g2 == o) & (gf[g1] >= 0))) & (con.dist < 0)
            fn = jnp.where(sel, d._impl.efc_force[con.efc_address], 0.0).sum()
            return d, dict(obj=d.qpos[oq:oq + 3], ncon=sel.sum(), fn=fn,
                           mind=jnp.where(sel, con.dist, 0.0).min(),
                           niter=d._impl.solver_niter)  # MJX-JAX leaves this 0

        return jax.lax.scan(step, d0, (ctrl, force))[1]

    f = jax.jit(run)
    outs = [f(jnp.asarray(rec["qpos0"][w], dt), jnp.asarray(rec["ctrl"][w], dt),
              jnp.asarray(rec["force"][w], dt)) for w in range(rec["ctrl"].shape[0])]
    out = {k: np.stack([np.asarray(o_[k]) for o_ in outs]) for k in outs[0]}
    np.savez(f"{a.out}/mjx_{a.tag}.npz", **out)
    _report(scene, rec, out, f"mjx_{a.tag}")


def _report(scene, rec, out, name):
    from mjxgrasp.sim.rollout import Timeline
    tl = Timeline.of(_cfg())
    dev = np.linalg.norm(out["obj"] - rec["object_pos"], axis=-1)
    rise = out["obj"][:, tl.pert0 - 1, 2] - out["obj"][:, tl.judge - 1, 2]
    for w in range(dev.shape[0]):
        first = {e: int(np.argmax(dev[w] > e)) if np.any(dev[w] > e) else -1
                 for e in (1e-5, 1e-4, 1e-3, 1e-2)}
        print(f"{name} world {w}: rise {1000 * rise[w]:.1f} mm, max dev from recorded MJX "
              f"{1000 * dev[w].max():.2f} mm, first step dev > 0.01/0.1/1/10 mm: {first}")


def compare(a):
    rec = np.load(f"{a.out}/rec.npz")
    runs = {os.path.basename(p)[:-4]: np.load(p) for p in sorted(glob.glob(f"{a.out}/*_*.npz"))}
    names = list(runs)
    print("pairwise max object deviation, mm (world 0):")
    for i, x in enumerate(names):
        row = [f"{1000 * np.linalg.norm(runs[x]['obj'][0] - runs[y]['obj'][0], axis=-1).max():7.2f}"
               for y in names]
        print(f"{x:>18s}", " ".join(row))
    print("columns:", names)
    from mjxgrasp.sim.rollout import Timeline
    tl = Timeline.of(_cfg())
    print("timeline", tl)
    for n, r in runs.items():
        for st in a.steps:
            print(f"{n:>18s} step {st}: z {1000 * r['obj'][0, st, 2]:.2f} mm ncon {int(r['ncon'][0, st])} "
                  f"sum fn {r['fn'][0, st]:.2f} N min dist {1000 * r['mind'][0, st]:.3f} mm "
                  f"niter {int(r['niter'][0, st])}")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("stage", choices=["record", "c", "mjx", "compare"])
    p.add_argument("--out", default="/tmp/agree_out")
    p.add_argument("--seeds", type=int, default=1)
    p.add_argument("--tag", default="base")
    p.add_argument("--x64", action="store_true")
    p.add_argument("--iterations", type=int, default=0)
    p.add_argument("--ls-iterations", type=int, default=0)
    p.add_argument("--tolerance", type=float, default=None)
    p.add_argument("--no-warmstart", action="store_true",
                   help="c, mjx: the solver starts from the unconstrained acceleration")
    p.add_argument("--steps", type=int, nargs="*", default=[])
    a = p.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    dict(record=record, c=c_replay, mjx=mjx_replay, compare=compare)[a.stage](a)


if __name__ == "__main__":
    sys.exit(main())
