"""The verdict gate: the same mixed batch under two configurations, compared world by world.

    python benchmarks/agreement.py --worlds 64 --a impl=jax --b impl=warp \
        --out benchmarks/results/agreement.json

The mixed batch spans the robustness grid (box x 30-120 mm, y 98-218 mm, z 150-210 mm), sliding
frictions 0.3 / 0.6 / 1.0 and masses 0.2 / 0.411 / 2 / 5 kg, so that every failure cause occurs;
friction and mass are per call, so the batch runs as 12 calls (one per friction x mass) over
its sizes and seeds. Each configuration is a comma list of GraspConfig fields (`impl=warp,
warp_contacts=16`); both record the object's path. Prints the confusion table of success, of the
failure cause and the largest object-path difference between the two runs of a world whose
verdicts agree (and over all worlds). A change is acceptable when success agrees on >= 98% of
worlds and the failure cause on >= 95% (issue 14's gate).
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import pathlib
import time
import typing

import jax
import numpy as np

import mjxgrasp as mg
from mjxgrasp.batch.evaluate import record_rollouts

FRICTIONS = (0.3, 0.6, 1.0)
MASSES = (0.2, 0.411, 2.0, 5.0)


def mixed_batch(n: int, seed: int = 0):
    """(sizes (n, 3) m, frictions (n,), masses (n,), seeds (n,)): n worlds spread over the grid
    of sizes and the 12 friction x mass pairs (world i gets pair i % 12)."""
    rng = np.random.default_rng(seed)
    sizes = np.stack([rng.uniform(0.03, 0.12, n), rng.uniform(0.098, 0.218, n),
                      rng.uniform(0.15, 0.21, n)], axis=1)
    pairs = list(itertools.product(FRICTIONS, MASSES))
    fm = np.array([pairs[i % len(pairs)] for i in range(n)])
    return sizes, fm[:, 0], fm[:, 1], np.arange(n)


def _field_kind(key: str):
    """(type, whether None is allowed) of GraspConfig field `key`, from its annotation
    ('float | None' -> (float, True)); tuple-valued fields are not parsed."""
    hints = typing.get_type_hints(mg.GraspConfig)
    args = typing.get_args(hints[key]) or (hints[key],)
    kinds = [a for a in args if a is not type(None)]
    if len(kinds) != 1 or kinds[0] not in (bool, int, float, str):
        raise ValueError(f"GraspConfig.{key}: a {hints[key]} is not parsed here")
    return kinds[0], len(kinds) < len(args)


def parse_config(spec: str) -> mg.GraspConfig:
    """'impl=warp,warp_contacts=16,torsional_friction=0.005' -> GraspConfig (types from the
    dataclass's annotations; 'none' for a field that may be None)."""
    base = mg.GraspConfig()
    changes = {}
    for item in filter(None, (s.strip() for s in spec.split(","))):
        key, _, value = item.partition("=")
        if key not in {f.name for f in dataclasses.fields(base)}:
            raise ValueError(f"unknown GraspConfig field {key!r} in {spec!r}")
        kind, optional = _field_kind(key)
        if optional and value.lower() == "none":
            changes[key] = None
        else:
            changes[key] = (value.lower() in ("1", "true", "yes")) if kind is bool else kind(value)
    # one replace: fields checked together (physics and grasp_strategy) are set at once
    return base.replace(**changes)


def run(scene, cfg, sizes, frictions, masses, seeds):
    """Every world of the mixed batch under cfg: dict of numpy results plus object_pos (n, T, 3)."""
    n = len(seeds)
    out: dict[str, np.ndarray] = {}
    t0 = time.perf_counter()
    for f, m in sorted(set(zip(frictions, masses))):
        idx = np.flatnonzero((frictions == f) & (masses == m))
        res, rec = record_rollouts(scene, sizes[idx], seeds[idx],
                                   cfg.replace(friction=float(f), object_mass=float(m)))
        part = dict(res.to_numpy(), object_pos=rec["object_pos"])
        for k, v in part.items():
            if k not in out:
                out[k] = np.zeros((n,) + v.shape[1:], v.dtype)
            out[k][idx] = v
    out["seconds"] = np.asarray(time.perf_counter() - t0)
    return out


def compare(a: dict, b: dict) -> dict:
    """Agreement of two runs of the same worlds."""
    causes = mg.FAILURE_CAUSES
    k = len(causes)
    conf = np.zeros((k, k), int)
    np.add.at(conf, (a["failure"], b["failure"]), 1)
    path = np.max(np.linalg.norm(a["object_pos"] - b["object_pos"], axis=-1), axis=-1)
    same = a["success"] == b["success"]
    return dict(
        worlds=int(len(same)),
        success_agreement=float(np.mean(same)),
        failure_agreement=float(np.mean(a["failure"] == b["failure"])),
        success_rate=[float(np.mean(a["success"])), float(np.mean(b["success"]))],
        success_confusion=[[int(np.sum(~a["success"] & ~b["success"])),
                            int(np.sum(~a["success"] & b["success"]))],
                           [int(np.sum(a["success"] & ~b["success"])),
                            int(np.sum(a["success"] & b["success"]))]],
        failure_confusion=conf.tolist(), causes=list(causes),
        max_path_difference_agreeing_m=float(np.max(path[same], initial=0.0)),
        median_path_difference_m=float(np.median(path)),
        max_path_difference_m=float(np.max(path)),
        disagreeing=np.flatnonzero(~same).tolist()[:64],
        overflowed=[int(np.sum(x.get("overflow", np.zeros(1, bool)))) for x in (a, b)],
        seconds=[float(a["seconds"]), float(b["seconds"])],
    )


def print_report(r: dict, a_spec: str, b_spec: str) -> None:
    print(f"A: {a_spec or 'defaults'}   B: {b_spec or 'defaults'}   {r['worlds']} worlds")
    print(f"success agreement {r['success_agreement']:.4f}, failure-cause agreement "
          f"{r['failure_agreement']:.4f}; success rate A {r['success_rate'][0]:.3f} "
          f"B {r['success_rate'][1]:.3f}")
    (ff, ft), (tf, tt) = r["success_confusion"]
    print(f"success confusion (rows A, columns B): fail/fail {ff}  fail/held {ft}  "
          f"held/fail {tf}  held/held {tt}")
    names = [c[:10] for c in r["causes"]]
    print("failure causes (rows A, columns B):")
    print(" " * 12 + " ".join(f"{c:>10s}" for c in names))
    for c, row in zip(names, r["failure_confusion"]):
        if any(row):
            print(f"{c:>12s}" + " ".join(f"{v:10d}" for v in row))
    print(f"object path difference: max over agreeing worlds "
          f"{r['max_path_difference_agreeing_m'] * 1000:.2f} mm, median "
          f"{r['median_path_difference_m'] * 1000:.2f} mm, max {r['max_path_difference_m'] * 1000:.1f} mm")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--worlds", type=int, default=64)
    p.add_argument("--seed", type=int, default=0, help="draw of the mixed batch's sizes")
    p.add_argument("--a", default="impl=jax", help="reference configuration (GraspConfig fields)")
    p.add_argument("--b", default="impl=warp",
                   help="configuration under test ('skip': only run A, e.g. to save it)")
    p.add_argument("--a-npz", type=pathlib.Path,
                   help="A's run: read from this .npz if it exists, else run and written there "
                        "(to compare two processes, e.g. under other XLA_FLAGS)")
    p.add_argument("--force-test", action=argparse.BooleanOptionalAction, default=False)
    p.add_argument("--out", type=pathlib.Path,
                   default=pathlib.Path(f"benchmarks/results/agreement_{jax.default_backend()}.json"))
    a = p.parse_args(argv)
    scene = mg.load_scene()
    batch = mixed_batch(a.worlds, a.seed)
    if a.a_npz is not None and a.a_npz.exists():
        ra = dict(np.load(a.a_npz))
        if not np.array_equal(ra["seeds_of_batch"], batch[3]) or len(ra["success"]) != a.worlds:
            raise SystemExit(f"--a-npz {a.a_npz}: another batch (--worlds / --seed)")
    else:
        ra = run(scene, parse_config(a.a).replace(force_test=a.force_test), *batch)
        if a.a_npz is not None:
            a.a_npz.parent.mkdir(parents=True, exist_ok=True)
            np.savez(a.a_npz, seeds_of_batch=batch[3], **ra)
    if a.b == "skip":
        print(f"A: {a.a}: {int(np.sum(ra['success']))}/{a.worlds} held in {float(ra['seconds']):.0f} s")
        return
    rb = run(scene, parse_config(a.b).replace(force_test=a.force_test), *batch)
    r = compare(ra, rb)
    dev = jax.devices()[0]
    r.update(a=a.a, b=a.b, device=f"{dev.platform} {dev.device_kind}",
             date=time.strftime("%Y-%m-%d"))
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(r, indent=1))
    print_report(r, a.a, a.b)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
