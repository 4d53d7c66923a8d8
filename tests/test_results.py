"""Results CSV round trip, chunked crash-safe writing and resume, summary.json and table1.md.

The data are synthetic (numpy): these modules only store and summarise results.
"""

import json
import math

import numpy as np
import pytest

from mjxgrasp.report.columns import finger_array, finger_axis_array, flatten_result
from mjxgrasp.hands.dexhand import FINGERS
from mjxgrasp.report.tables import PAPER_TABLE1
from mjxgrasp.atomic import write_json
from mjxgrasp.report.results import ResultsWriter, read_results, read_trajectories
from mjxgrasp.report.tables import format_summary, summarize, write_table1

T = 12  # trajectory steps


def fake_eval(sizes, seeds, trajectory=True):
    """A deterministic stand-in for evaluate_grasp: each row depends only on its (size, seed)."""
    sizes = np.asarray(sizes, dtype=np.float64)
    out = {k: [] for k in ("success", "ik_converged", "ik_residual", "contact_count", "contact_spread",
                           "normal_sum_norm", "grasp_valid", "perturbation_passed", "max_displacement",
                           "lift_passed", "diverged", "q1", "reach_success", "fingertip_error",
                           "fingertip_error_xyz", "total_movement", "movement_efficiency", "trajectory")}
    for size, seed in zip(sizes, seeds):
        rng = np.random.default_rng([int(seed), *np.round(size * 1e6).astype(int)])
        xyz = rng.normal(0.0, 0.01, (5, 3)).astype(np.float32)
        ok = rng.random() < 0.3 + 5.0 * size[0]
        out["success"].append(ok)
        out["ik_converged"].append(rng.random() < 0.95)
        out["ik_residual"].append(np.float32(rng.exponential(1e-6)))
        out["contact_count"].append(np.int32(rng.integers(0, 10)))
        out["contact_spread"].append(np.float32(rng.uniform(0, 0.12)))
        out["normal_sum_norm"].append(np.float32(rng.uniform(0, 3)))
        out["grasp_valid"].append(rng.random() < 0.5)
        out["perturbation_passed"].append(rng.random() < 0.8)
        out["max_displacement"].append(np.float32(rng.uniform(0, 0.03)))
        out["lift_passed"].append(ok)
        div = rng.random() < 0.05
        out["diverged"].append(div)
        out["q1"].append(np.float32(np.nan if div else rng.uniform(0, 0.2)))
        out["reach_success"].append(np.linalg.norm(xyz, axis=1) < 0.1)
        out["fingertip_error"].append(np.linalg.norm(xyz, axis=1))
        out["fingertip_error_xyz"].append(xyz)
        out["total_movement"].append(rng.uniform(0.015, 0.035, 5).astype(np.float32))
        out["movement_efficiency"].append(rng.uniform(0.85, 1.0, 5).astype(np.float32))
        start = rng.normal(0, 0.05, (5, 3))
        ramp = np.linspace(0, 1, T)[:, None, None]
        out["trajectory"].append((start + ramp * rng.normal(0, 0.02, (5, 3))).astype(np.float32))
    res = {k: np.asarray(v) for k, v in out.items()}
    if not trajectory:
        del res["trajectory"]
    return res


def study(n_seeds=20):
    grid = [(0.06, 0.158, 0.21), (0.05, 0.158, 0.21)]
    sizes = np.array([s for s in grid for _ in range(n_seeds)], dtype=np.float64)
    seeds = np.array([i for _ in grid for i in range(n_seeds)], dtype=np.int64)
    return sizes, seeds


def run(out, sizes, seeds, batch, resume=False, padded=False):
    w = ResultsWriter(out, resume=resume, fingers=FINGERS)
    todo = ~w.is_done(sizes, seeds)
    sizes, seeds = sizes[todo], seeds[todo]
    for i in range(0, len(seeds), batch):
        s, sd = sizes[i:i + batch], seeds[i:i + batch]
        mask = None
        if padded and len(sd) < batch:  # pad the last batch like a fixed-shape jit batch would
            pad = batch - len(sd)
            mask = np.r_[np.ones(len(sd), bool), np.zeros(pad, bool)]
            s, sd = np.r_[s, np.repeat(s[-1:], pad, 0)], np.r_[sd, np.full(pad, 10**6)]
        w.write_chunk(fake_eval(s, sd), s, sd, mask=mask)
    return w


def test_round_trip(tmp_path):
    sizes, seeds = study(7)
    res = fake_eval(sizes, seeds)
    w = ResultsWriter(tmp_path, fingers=FINGERS)
    w.write_chunk(res, sizes, seeds)
    w.finalize()
    rows = read_results(tmp_path / "results.csv")
    cols, arrays = flatten_result(res, sizes, seeds, fingers=FINGERS)
    names = list(rows)
    assert names[:4] == ["size_x", "size_y", "size_z", "seed"]
    assert names == list(cols)
    assert "fingertip_error_thumb" in rows and "fingertip_error_xyz_pinky_z" in rows
    assert not any(n.startswith("trajectory") for n in names) and "trajectory" in arrays
    # sorted by size then seed: the 0.05 box comes first
    assert rows["size_x"][0] == 0.05 and list(rows["seed"][:7]) == list(range(7))
    order = np.lexsort((seeds, sizes[:, 2], sizes[:, 1], sizes[:, 0]))
    for name, a in cols.items():
        got = rows[name]
        assert got.dtype.kind == ("b" if a.dtype.kind == "b" else "i" if a.dtype.kind in "iu" else "f"), name
        assert np.array_equal(got.astype(a.dtype), a[order], equal_nan=True), name
    assert np.array_equal(finger_array(rows, "fingertip_error").astype(np.float32),
                          res["fingertip_error"][order])
    assert np.array_equal(finger_axis_array(rows, "fingertip_error_xyz").astype(np.float32),
                          res["fingertip_error_xyz"][order])
    traj = read_trajectories(tmp_path)
    assert traj["trajectory"].shape == (14, T, 5, 3)
    assert np.array_equal(traj["trajectory"], res["trajectory"][order])
    assert np.array_equal(traj["seed"], rows["seed"])


def test_resume_gives_identical_results(tmp_path):
    sizes, seeds = study()
    full = tmp_path / "full"
    run(full, sizes, seeds, batch=8).finalize()

    part = tmp_path / "part"
    w = ResultsWriter(part, fingers=FINGERS)
    for i in range(3):  # chunks 1..3 finish, then the run "crashes" before chunk 4
        sl = slice(8 * i, 8 * (i + 1))
        w.write_chunk(fake_eval(sizes[sl], seeds[sl]), sizes[sl], seeds[sl])
    (part / "chunks" / ".chunk_00003.csv.123.tmp").write_text("size_x,size_y\n0.0")  # half-written
    del w
    with pytest.raises(FileExistsError):
        ResultsWriter(part, fingers=FINGERS)
    w = ResultsWriter(part, resume=True, fingers=FINGERS)
    assert w.n_done == 24
    done = w.done_pairs()
    assert (0.06, 0.158, 0.21, 3) in done and (0.05, 0.158, 0.21, 3) in done
    assert (0.05, 0.158, 0.21, 4) not in done
    assert not list((part / "chunks").glob(".*.tmp"))
    # the rest, in another batch size and with a padded last batch
    w2 = run(part, sizes, seeds, batch=5, resume=True, padded=True)
    assert w2.n_done == 40
    w2.finalize()
    assert (part / "results.csv").read_bytes() == (full / "results.csv").read_bytes()
    a, b = read_trajectories(full), read_trajectories(part)
    assert all(np.array_equal(a[k], b[k]) for k in ("trajectory", "size", "seed"))
    # finalize is idempotent, and a resumed writer with nothing to do changes nothing
    ResultsWriter(part, resume=True).finalize()
    assert (part / "results.csv").read_bytes() == (full / "results.csv").read_bytes()


def test_no_duplicates(tmp_path):
    sizes, seeds = study()
    w = ResultsWriter(tmp_path, fingers=FINGERS)
    w.write_chunk(fake_eval(sizes, seeds), sizes, seeds)
    w.write_chunk(fake_eval(sizes[:10], seeds[:10]), sizes[:10], seeds[:10])  # written twice
    # the same sizes as float values a rounding error away still count as the same rollout
    w.write_chunk(fake_eval(sizes[:3], seeds[:3]), sizes[:3] + 1e-13, seeds[:3])
    w.finalize()
    rows = read_results(tmp_path)
    assert len(rows["seed"]) == 40
    keys = set(zip(rows["size_x"], rows["size_y"], rows["size_z"], rows["seed"]))
    assert len(keys) == 40
    ref = tmp_path / "ref"
    run(ref, sizes, seeds, batch=40).finalize()
    assert (tmp_path / "results.csv").read_bytes() == (ref / "results.csv").read_bytes()


def test_meta_and_bad_input(tmp_path):
    w = ResultsWriter(tmp_path, fingers=FINGERS, meta={"protocol": "lift", "friction": 1.0})
    sizes, seeds = study(2)
    w.write_chunk(fake_eval(sizes, seeds, trajectory=False), sizes, seeds)
    ResultsWriter(tmp_path, resume=True, meta={"protocol": "lift", "friction": 1.0})
    with pytest.raises(ValueError, match="friction"):
        ResultsWriter(tmp_path, resume=True, meta={"protocol": "lift", "friction": 0.5})
    with pytest.raises(ValueError):
        w.write_chunk({"success": np.zeros(3, bool)}, sizes, seeds)  # wrong batch size
    with pytest.raises(ValueError):
        w.write_chunk({"success": np.zeros(4, bool)}, sizes[:, :2], seeds)
    assert w.write_chunk({"success": np.zeros(4, bool)}, sizes, seeds, mask=np.zeros(4, bool)) is None


def test_generic_fields(tmp_path):
    """Unknown scalar, per-finger and (B, k) fields become columns too; the trajectory never does."""
    sizes, seeds = study(2)
    res = {"success": np.ones(4, bool), "failure": np.array([0, 2, 1, 2]),
           "new_per_finger": np.ones((4, 5)), "pair": np.zeros((4, 2)), "trajectory": np.zeros((4, 3, 5, 3))}
    cols, arrays = flatten_result(res, sizes, seeds, fingers=FINGERS)
    assert {"failure", "new_per_finger_ring", "pair_0", "pair_1"} <= set(cols)
    assert list(arrays) == ["trajectory"]


def test_failure_written_by_name(tmp_path):
    """With failure_names the results.csv holds cause names, counted as the codes would be."""
    sizes, seeds = study(3)
    codes = np.array([0, 2, 1, 2, 2, 0])
    names = ("success", "ik", "lift_slip")
    w = ResultsWriter(tmp_path, fingers=FINGERS, failure_names=names)
    w.write_chunk({"success": codes == 0, "failure": codes}, sizes, seeds)
    rows = read_results(w.finalize())
    order = np.lexsort((seeds, *np.round(sizes, 9).T[::-1]))
    assert rows["failure"].tolist() == [names[c] for c in codes[order]]
    s = summarize(rows, {"protocol": "lift"}, {}, "cpu", 1, 1)
    assert s["overall"]["failures"] == {"ik": 1, "lift_slip": 3}


def strict_json(path):
    def bad(c):
        raise AssertionError(f"invalid JSON constant {c}")
    return json.loads(path.read_text(), parse_constant=bad)


def test_summary_and_table(tmp_path):
    sizes, seeds = study(30)
    w = ResultsWriter(tmp_path, fingers=FINGERS)
    w.write_chunk(fake_eval(sizes, seeds), sizes, seeds)
    w.finalize()
    rows = read_results(tmp_path)
    cfg = {"protocol": "lift", "min_contacts": 4}
    versions = {"mjxgrasp": "0.1.0", "mujoco": "x", "mujoco-mjx": "y", "jax": "z"}
    s = summarize(rows, cfg, versions, "cpu", 12.5, float("nan"))
    write_json(tmp_path / "summary.json", s)
    s2 = strict_json(tmp_path / "summary.json")
    for key in ("config", "versions", "device", "wall_time_s", "rollouts_per_s", "sizes"):
        assert key in s2
    assert s2["rollouts_per_s"] is None  # NaN became null
    assert len(s2["sizes"]) == 2 and sum(e["n"] for e in s2["sizes"]) == 60
    assert [e["size"] for e in s2["sizes"]] == [[0.05, 0.158, 0.21], [0.06, 0.158, 0.21]]
    for e in s2["sizes"]:
        assert e["ci_low"] <= e["success_rate"] <= e["ci_high"]
        sel = rows["size_x"] == e["size"][0]
        assert e["success_rate"] == pytest.approx(rows["success"][sel].mean())
        assert e["means"]["fingertip_error_thumb"] == pytest.approx(rows["fingertip_error_thumb"][sel].mean())
        q1 = rows["q1"][sel]
        assert e["nonfinite"].get("q1", 0) == int(np.sum(~np.isfinite(q1)))
        assert e["means"]["q1"] == pytest.approx(np.nanmean(q1))
        f = e["failures"]
        assert f["diverged"] == rows["diverged"][sel].sum()
        assert f["too_few_contacts"] == np.sum(rows["contact_count"][sel] < 4)
        assert f["failed"] == e["n"] - e["successes"]
        assert "lift_failed" in f
    assert "lift_failed" not in summarize(rows, {"protocol": "paper"}, versions, "cpu", 1, 1)["sizes"][0]["failures"]

    # a failure-code column is counted by name
    coded = dict(rows, failure=np.arange(60) % 3)
    f = summarize(coded, cfg, versions, "cpu", 1, 1, failure_names=("none", "ik", "drop"))["overall"]["failures"]
    assert f == {"ik": 20, "drop": 20}  # code 0 is success, not a failure
    assert summarize(coded, cfg, versions, "cpu", 1, 1)["overall"]["failures"] == {"1": 20, "2": 20}
    assert "all" in format_summary(s)

    write_table1(tmp_path / "table1.md", rows, "lift")
    text = (tmp_path / "table1.md").read_text()
    for f in FINGERS:
        p = PAPER_TABLE1[f]
        row = next(line for line in text.splitlines() if line.startswith(f"| {f} |"))
        assert f"{p['distance_mm']:.1f}" in row and f"{p['movement_mm']:.1f}" in row
        assert f"{p['efficiency']:.3f}" in row and "100%" in row
        assert f"{1000 * rows[f'fingertip_error_{f}'].mean():.1f} ±" in row
        assert f"{rows[f'movement_efficiency_{f}'].mean():.3f} ±" in row
    rate = rows["success"].mean()
    assert f"{100 * rate:.1f}%" in text and "Wilson" in text
    assert math.isfinite(s["overall"]["ci_low"])


def test_resume_accepts_a_fingerprint_from_before_new_settings(tmp_path):
    """A study saved before a GraspConfig field existed resumes where the new value is that
    field's default; warp buffer sizes do not matter where neither run reads them (jax, c); a
    real change of
    a setting is still refused."""
    import dataclasses
    import json

    from mjxgrasp.config import GraspConfig
    from mjxgrasp.report.results import check_meta

    cfg = dataclasses.asdict(GraspConfig(impl="jax"))
    saved = dict(config={k: v for k, v in cfg.items() if k != "physics"}, sizes=[[0.06, 0.158, 0.21]])
    saved["config"].update(warp_contacts=0, warp_njmax=0)  # the old defaults
    path = tmp_path / "meta.json"
    path.write_text(json.dumps(saved))
    check_meta(path, dict(config=cfg, sizes=[[0.06, 0.158, 0.21]]), tmp_path)
    for change in (dict(physics="fast"), dict(friction=0.5), dict(impl="warp")):
        with pytest.raises(ValueError, match="config"):
            check_meta(path, dict(config=dict(cfg, **change), sizes=[[0.06, 0.158, 0.21]]), tmp_path)
    # impl c reads no warp buffers either; under warp (or auto) they count
    c_cfg = dict(cfg, impl="c")
    path.write_text(json.dumps(dict(saved, config=dict(saved["config"], impl="c"))))
    check_meta(path, dict(config=c_cfg, sizes=[[0.06, 0.158, 0.21]]), tmp_path)
    for impl in ("warp", "auto"):
        w = dict(cfg, impl=impl)
        path.write_text(json.dumps(dict(saved, config=dict(w, warp_contacts=0))))
        with pytest.raises(ValueError, match="warp_contacts"):
            check_meta(path, dict(config=w, sizes=[[0.06, 0.158, 0.21]]), tmp_path)
