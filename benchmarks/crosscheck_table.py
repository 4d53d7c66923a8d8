"""Issue 16's agreement table: MJX verdicts against MuJoCo C replays on a mixed set of worlds.

    python benchmarks/crosscheck_table.py run --physics paper --out benchmarks/results/xc_paper.npz
    python benchmarks/crosscheck_table.py run --physics fast --out benchmarks/results/xc_fast.npz
    python benchmarks/crosscheck_table.py run --x64 --out benchmarks/results/xc_paper_x64.npz
    python benchmarks/crosscheck_table.py report benchmarks/results/xc_*.npz --json t.json

The mixed set (mixed_set): 8 (friction, mass) pairs (frictions 0.4-1.0, masses 0.3-2 kg) x 8
box sizes each (x 30-100 mm, y on the robustness grid 98-218 mm, z 170-210 mm; issue 16's
0.065 x 0.17 x 0.20 m box in the friction 0.8, 0.9 kg group), one seed per world, protocol
lift, impl jax, no force test. `run` records every world in MJX (float32, or float64 with
--x64) under one physics profile, replays the recorded controls and object forces in MuJoCo C
under the same profile (crosscheck.replay_states) and saves both sides' verdicts, failure causes, the
MJX fragility flag and the object-path difference per world. `report` prints, per saved run,
the success agreement (also with the let_go check at several thresholds), the success and
failure-cause confusion, the largest object-path difference of agreeing worlds, and what the
fragility flag (mjxgrasp.metrics.margin) catches,
then the runs of one configuration pooled over their sets, with McNemar's test of whether the
disagreements lean toward one engine.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

import numpy as np

from mjxgrasp.config import PHYSICS

PAIRS = ((0.4, 0.3), (0.4, 0.9), (0.6, 0.3), (0.6, 2.0), (0.8, 0.9), (0.8, 2.0), (1.0, 0.6),
         (1.0, 2.0))  # (sliding friction, object mass kg)
X = (0.03, 0.04, 0.05, 0.055, 0.06, 0.065, 0.07, 0.10)  # m, grasp-axis extents of every group
Y = (0.098, 0.128, 0.158, 0.188, 0.218)  # m, the robustness grid's widths
Z = (0.17, 0.19, 0.21)
ISSUE16 = ((0.065, 0.17, 0.20), 0.8, 0.9)  # size, friction, mass
LET_GO_STEPS = (1, 2, 3, 5, 10, 20)  # let_go thresholds the report scores


def mixed_set(seed: int = 0):
    """(sizes (64, 3) m, frictions (64,), masses (64,), seeds (64,)): 8 worlds per pair; `seed`
    draws the widths, heights and rollout seeds (0: the table's set; issue 16's box in each)."""
    rng = np.random.default_rng(seed)
    sizes, fr, ms = [], [], []
    for f, m in PAIRS:
        for x in X:
            sizes.append((x, rng.choice(Y), rng.choice(Z)))
            fr.append(f)
            ms.append(m)
    sizes = np.array(sizes)
    k = next(i for i in range(len(fr)) if (fr[i], ms[i]) == ISSUE16[1:] and sizes[i, 0] == 0.065)
    sizes[k] = ISSUE16[0]
    return sizes, np.array(fr), np.array(ms), np.arange(len(fr)) + 1000 * seed


def run(a) -> None:
    if a.x64:
        import jax
        jax.config.update("jax_enable_x64", True)
    import mjxgrasp as mg
    from mjxgrasp.model.c_model import c_model
    from mjxgrasp.replay.crosscheck import c_verdicts, replay_states
    from mjxgrasp.batch.evaluate import record_rollouts

    scene = mg.load_scene()
    sizes, fr, ms, seeds = mixed_set(a.set)
    n = len(seeds)
    keep = ("success", "failure", "verdict_margin", "fragile", "hold_contacts", "object_rise",
            "max_displacement", "contact_count", "ik_converged", "contact_lost_steps")
    out = {f"mjx_{k}": [None] * n for k in keep}
    c_keep = ("success", "failure", "object_rise", "max_displacement", "contact_count",
              "hold_contacts", "contact_lost_steps")
    out.update({f"c_{k}": [None] * n for k in c_keep})
    out["path_difference"] = [None] * n
    for k in ("mjx_object_z", "c_object_z", "c_hand_z", "wrist_cmd_z"):
        out[k] = [None] * n
    t0 = time.perf_counter()
    for f, m in PAIRS:
        idx = np.flatnonzero((fr == f) & (ms == m))
        cfg = mg.GraspConfig(friction=f, object_mass=m, physics=a.physics, impl=a.impl,
                             force_test=False)
        res, rec = record_rollouts(scene, sizes[idx], seeds[idx], cfg)
        r = res.to_numpy()
        models = [c_model(scene, s, m, f, a.physics) for s in sizes[idx]]
        qpos, diverged = replay_states(scene, models, rec["qpos0"], rec["ctrl"], rec["force"])
        c = c_verdicts(scene, cfg, models, qpos, r, diverged)  # with failure causes, hold_contacts
        oq = scene.object_qpos
        dev = np.linalg.norm(qpos[:, 1:, oq:oq + 3] - rec["object_pos"], axis=-1)
        dev = np.where(np.isfinite(dev), dev, np.inf).max(axis=1)
        for j, i in enumerate(idx):
            for k in keep:
                out[f"mjx_{k}"][i] = r[k][j]
            for k in c_keep:
                out[f"c_{k}"][i] = c[k][j]
            out["path_difference"][i] = dev[j]
            out["mjx_object_z"][i] = rec["object_pos"][j, :, 2]
            out["c_object_z"][i] = qpos[j, 1:, oq + 2]
            out["c_hand_z"][i] = qpos[j, 1:, scene.wrist_qpos[2]]
            out["wrist_cmd_z"][i] = rec["ctrl"][j, :, scene.wrist_act[2]]
        print(f"friction {f} mass {m}: MJX held {r['success'].sum()}/{len(idx)}, C held "
              f"{c['success'].sum()}, agree {np.mean(r['success'] == c['success']):.3f} "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)
    out = {k: np.asarray(v) for k, v in out.items()}
    import jax
    out.update(sizes=sizes, friction=fr, mass=ms, seeds=seeds, set=a.set,
               seconds=time.perf_counter() - t0,
               physics=a.physics, impl=a.impl,
               precision="float64" if a.x64 or a.impl == "c" else "float32",
               device=str(jax.devices()[0].device_kind))
    pathlib.Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    np.savez(a.out, **out)
    print(json.dumps(table(out), indent=1))


def table(z) -> dict:
    """The agreement numbers of one saved run (report's row)."""
    import mjxgrasp as mg

    from mjxgrasp.metrics.margin import fragile as fragile_flag
    from mjxgrasp.report.stats import paired_verdicts

    ms, cs = z["mjx_success"].astype(bool), z["c_success"].astype(bool)
    from mjxgrasp.metrics import thresholds

    cfg = mg.GraspConfig()  # the current constants
    fields = dict(success=ms, diverged=z["mjx_failure"] == mg.FAILURE_CAUSES.index("diverged"),
                  **{k: z[f"mjx_{k}"] for k in ("ik_converged", "contact_count", "object_rise",
                                               "max_displacement", "hold_contacts")})
    # the booleans the checks read, as the rollout computes them (a saved run lacks them)
    fields.update(plan_usable=z["mjx_failure"] != mg.FAILURE_CAUSES.index("ik"),
                  lift_passed=thresholds.lift_passed(cfg, fields["object_rise"],
                                                     fields["diverged"]),
                  perturbation_passed=thresholds.perturbation_passed(
                      cfg, fields["max_displacement"], fields["diverged"]))
    fragile = np.asarray(fragile_flag(fields, cfg))
    same = ms == cs
    k = len(mg.FAILURE_CAUSES)
    conf = np.zeros((k, k), int)
    np.add.at(conf, (z["mjx_failure"], z["c_failure"]), 1)
    causes = mg.FAILURE_CAUSES
    issue = np.flatnonzero(np.all(np.isclose(z["sizes"], ISSUE16[0]), axis=1)
                           & np.isclose(z["friction"], ISSUE16[1])
                           & np.isclose(z["mass"], ISSUE16[2]))
    path = z["path_difference"]
    return dict(
        physics=str(z["physics"]), precision=str(z["precision"]), worlds=int(len(same)),
        set=int(z["set"]) if "set" in z else 0,
        mjx_held=int(ms.sum()), c_held=int(cs.sum()),
        success_agreement=float(same.mean()),
        # a held verdict that also asks for a hand-object contact at every step of the lift
        # and the perturbation (hold_contacts >= 1: never let go and caught again)
        success_agreement_contact_kept=float(np.mean(
            (ms & (z["mjx_hold_contacts"] >= 1)) == (cs & (z["c_hold_contacts"] >= 1)))),
        # ... and that asks for fewer than N consecutive contact-free steps (the let_go check
        # at let_go_steps N; runs saved before that field have none)
        success_agreement_let_go={n: float(np.mean(
            (ms & (z["mjx_contact_lost_steps"] < n)) == (cs & (z["c_contact_lost_steps"] < n))))
            for n in LET_GO_STEPS} if "c_contact_lost_steps" in z else None,
        # the longest contact-free run of each world an engine held (sorted, steps)
        held_contact_lost_steps={e: sorted(int(v) for v in z[f"{e}_contact_lost_steps"][h])
                                 for e, h in (("mjx", ms), ("c", cs))}
        if "c_contact_lost_steps" in z else None,
        success_confusion={"both failed": int(np.sum(~ms & ~cs)),
                           "MJX failed, C held": int(np.sum(~ms & cs)),
                           "MJX held, C failed": int(np.sum(ms & ~cs)),
                           "both held": int(np.sum(ms & cs))},
        # McNemar's exact test on the disagreements: do they lean toward one engine?
        bias_p_value=paired_verdicts(ms, cs)["p_value"],
        failure_agreement=float(np.mean(z["mjx_failure"] == z["c_failure"])),
        failure_confusion={f"{causes[i]} -> {causes[j]}": int(conf[i, j])
                           for i in range(k) for j in range(k) if conf[i, j]},
        max_path_difference_agreeing_mm=float(1000 * np.max(path[same], initial=0.0)),
        max_path_difference_both_held_mm=float(1000 * np.max(path[ms & cs], initial=0.0)),
        median_path_difference_mm=float(1000 * np.median(path)),
        fragile=int(fragile.sum()),
        disagreeing=int((~same).sum()),
        disagreeing_flagged=int(np.sum(~same & fragile)),
        agreement_unflagged=float(same[~fragile].mean()) if (~fragile).any() else None,
        disagreeing_worlds=[dict(size=z["sizes"][i].round(4).tolist(),
                                 friction=float(z["friction"][i]), mass=float(z["mass"][i]),
                                 mjx=causes[int(z["mjx_failure"][i])],
                                 c=causes[int(z["c_failure"][i])],
                                 margin=round(float(z["mjx_verdict_margin"][i]), 3),
                                 hold_contacts=[int(z["mjx_hold_contacts"][i]),
                                                int(z["c_hold_contacts"][i])],
                                 contact_lost_steps=[int(z[f"{e}_contact_lost_steps"][i])
                                                     for e in ("mjx", "c")]
                                 if "c_contact_lost_steps" in z else None,
                                 fragile=bool(fragile[i]))
                            for i in np.flatnonzero(~same)],
        issue16_box={"mjx": causes[int(z["mjx_failure"][issue[0]])],
                     "c": causes[int(z["c_failure"][issue[0]])],
                     "fragile": bool(fragile[issue[0]])} if len(issue) else None,
        seconds=float(z["seconds"]), device=str(z["device"]),
    )


def pooled(zs) -> list[dict]:
    """Per (physics, precision): the saved runs' worlds together (every set): success agreement,
    with let_go at each LET_GO_STEPS threshold, the disagreements each way and McNemar's p."""
    from mjxgrasp.report.stats import paired_verdicts

    out = []
    for key in dict.fromkeys((str(z["physics"]), str(z["precision"])) for z in zs):
        runs = [z for z in zs if (str(z["physics"]), str(z["precision"])) == key]
        cat = {k: np.concatenate([np.asarray(z[k]) for z in runs])
               for k in ("mjx_success", "c_success", "mjx_contact_lost_steps",
                         "c_contact_lost_steps") if all(k in z for z in runs)}
        ms, cs = cat["mjx_success"].astype(bool), cat["c_success"].astype(bool)
        pair = paired_verdicts(ms, cs)
        let_go = ({n: float(np.mean((ms & (cat["mjx_contact_lost_steps"] < n))
                                   == (cs & (cat["c_contact_lost_steps"] < n))))
                   for n in LET_GO_STEPS} if "c_contact_lost_steps" in cat else None)
        out.append(dict(physics=key[0], precision=key[1],
                        sets=[int(z["set"]) if "set" in z else 0 for z in runs],
                        worlds=int(len(ms)), mjx_held=int(ms.sum()), c_held=int(cs.sum()),
                        success_agreement=float(np.mean(ms == cs)),
                        success_agreement_let_go=let_go,
                        mjx_only_held=pair["a_only"], c_only_held=pair["b_only"],
                        bias_p_value=pair["p_value"]))
    return out


def report(a) -> None:
    zs = [np.load(p) for p in a.runs]
    rows = [table(z) for z in zs]
    for r in rows:
        print(json.dumps(r, indent=1))
    pool = pooled(zs)
    print(json.dumps(pool, indent=1))
    if a.json:
        pathlib.Path(a.json).write_text(json.dumps({"runs": rows, "pooled": pool}, indent=1))


def pair(a) -> None:
    """Success and failure-cause agreement of the recorded engine's own verdicts ("mjx_*": MJX,
    or impl c) between runs --a and --b of the same sets (e.g. impl c against float64 MJX),
    and the object-height paths' largest difference."""
    from mjxgrasp.report.stats import paired_verdicts

    za, zb = [np.load(p) for p in a.a], [np.load(p) for p in a.b]
    cat = {k: (np.concatenate([z[k] for z in za]), np.concatenate([z[k] for z in zb]))
           for k in ("mjx_success", "mjx_failure", "sizes", "seeds", "c_success")}
    if not (np.allclose(*cat["sizes"]) and np.array_equal(*cat["seeds"])):
        raise SystemExit("pair: --a and --b must be runs of the same sets, in the same order")
    sa, sb = (x.astype(bool) for x in cat["mjx_success"])
    fa, fb = cat["mjx_failure"]
    dz = np.concatenate([np.abs(x["mjx_object_z"] - y["mjx_object_z"]).max(axis=1)
                         for x, y in zip(za, zb)])
    both = sa & sb
    p = paired_verdicts(sa, sb)
    row = dict(a=[str(x) for x in a.a], b=[str(x) for x in a.b], worlds=int(len(sa)),
               a_held=int(sa.sum()), b_held=int(sb.sum()),
               success_agreement=float(np.mean(sa == sb)),
               failure_agreement=float(np.mean(fa == fb)),
               # a's engine against MuJoCo C's open-loop replay of b's recorded controls
               success_agreement_with_b_c_replay=float(np.mean(sa == cat["c_success"][1])),
               disagreeing_with_b_c_replay=[int(i) for i in
                                            np.flatnonzero(sa != cat["c_success"][1])],
               a_only_held=p["a_only"], b_only_held=p["b_only"], bias_p_value=p["p_value"],
               disagreeing=[int(i) for i in np.flatnonzero(sa != sb)],
               max_object_z_difference_both_held_mm=float(1000 * dz[both].max()) if both.any()
               else None,
               median_object_z_difference_mm=float(1000 * np.median(dz)))
    print(json.dumps(row, indent=1))
    if a.json:
        pathlib.Path(a.json).write_text(json.dumps(row, indent=1))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="stage", required=True)
    r = sub.add_parser("run")
    r.add_argument("--physics", default="paper", choices=list(PHYSICS))
    r.add_argument("--x64", action="store_true", help="MJX in float64 (jax_enable_x64)")
    r.add_argument("--set", type=int, default=0, help="which mixed set (mixed_set's seed)")
    r.add_argument("--impl", default="jax", choices=("jax", "c"),
                   help="the recorded engine: MJX-JAX, or impl='c' (MuJoCo C closed loop)")
    r.add_argument("--out", required=True)
    c = sub.add_parser("pair", help="the recorded engines of two sets of runs, world by world")
    c.add_argument("--a", nargs="+", required=True)
    c.add_argument("--b", nargs="+", required=True)
    c.add_argument("--json")
    q = sub.add_parser("report")
    q.add_argument("runs", nargs="+")
    q.add_argument("--json")
    a = p.parse_args(argv)
    {"run": run, "report": report, "pair": pair}[a.stage](a)
    return 0


if __name__ == "__main__":
    sys.exit(main())
