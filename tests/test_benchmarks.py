"""The benchmarks run end to end at a tiny scale (smoke tests: no timing is asserted).

The smoke tests that compile programs of their own (a bare-step scan, the benchmark's own
timing loops, MJX-Warp kernels) are marked slow: .ci/run runs them, the README's command not."""

import importlib.util
import json

import pytest
from scripts import load_script


def _load(name):
    return load_script("benchmarks", name)


@pytest.mark.slow
def test_throughput_smoke(tmp_path):
    out, inputs = tmp_path / "t.json", tmp_path / "c_inputs.npz"
    # --force-test: the default GraspConfig, so the compile is shared with test_evaluate
    args = ["--batches", "8", "--repeats", "1", "--c-worlds", "2", "--threads", "2",
            "--force-test", "--c-inputs", str(inputs), "--out", str(out)]
    _load("throughput").main(args)
    r = json.loads(out.read_text())
    engines = [row["engine"] for row in r["rows"]]
    assert engines.count("mjx-jax") == 1 and any(e.startswith("mujoco-c") for e in engines)
    assert all(row["rollouts_per_s"] > 0 for row in r["rows"])
    mjx_row = r["rows"][engines.index("mjx-jax")]
    assert len(mjx_row["verdicts"]) == 8 and mjx_row["steps_per_rollout"] > 600
    assert r["crosscheck"]["lift_agreement"] == 1.0
    # the recorded replay inputs are saved and read back: the second run records nothing
    assert inputs.exists()
    import mjxgrasp as mg
    rec = _load("throughput").c_inputs(None, 2, mg.GraspConfig(), inputs)  # no scene: no recording
    assert rec["ctrl"].shape[0] == 2 and rec["lift_passed"].all()


@pytest.mark.slow
def test_step_profile_smoke(tmp_path):
    out = tmp_path / "p.json"
    _load("step_profile").main(["--batches", "2", "--steps", "2", "--only", "base",
                                "--out", str(out)])
    rows = json.loads(out.read_text())["rows"]
    assert len(rows) == 1 and rows[0]["finite"] and rows[0]["contacts_active"] >= 4


def test_agreement_compares_worlds_one_by_one():
    ag = _load("agreement")
    import mjxgrasp as mg
    cfg = ag.parse_config("impl=warp,warp_contacts=8,force_test=false,friction=0.5")
    assert (cfg.impl, cfg.warp_contacts, cfg.force_test, cfg.friction) == ("warp", 8, False, 0.5)
    with pytest.raises(ValueError, match="nope"):
        ag.parse_config("nope=1")
    # None-able fields take a value or 'none'; fields checked together are set at once
    cfg = ag.parse_config("grasp_strategy=opposition,torsional_friction=0.005,"
                          "rolling_friction=0.0001,physics=point")
    assert (cfg.grasp_strategy, cfg.torsional_friction, cfg.rolling_friction, cfg.physics) == (
        "opposition", 0.005, 0.0001, "point")
    assert ag.parse_config("torsional_friction=none").torsional_friction is None
    with pytest.raises(ValueError, match="checks"):
        ag.parse_config("checks=diverged")
    sizes, fr, ms, seeds = ag.mixed_batch(24)
    assert len(set(zip(fr, ms))) == 12 and sizes.min() >= 0.03 and sizes[:, 0].max() <= 0.12
    import numpy as np
    n, t = 6, 5
    path = np.zeros((n, t, 3))
    a = dict(success=np.array([1, 1, 0, 0, 1, 0], bool), failure=np.array([0, 0, 2, 7, 0, 7]),
             object_pos=path, seconds=np.asarray(1.0))
    moved = path.copy()
    moved[1, 3] = [0, 0, 0.004]  # an agreeing world whose object went 4 mm elsewhere
    moved[4, 2] = [0, 0, 0.09]  # the world that disagrees
    b = dict(success=np.array([1, 1, 0, 0, 0, 0], bool), failure=np.array([0, 0, 2, 7, 7, 7]),
             object_pos=moved, seconds=np.asarray(2.0))
    r = ag.compare(a, b)
    assert r["success_agreement"] == pytest.approx(5 / 6)
    assert r["failure_agreement"] == pytest.approx(5 / 6)
    assert r["success_confusion"] == [[3, 0], [1, 2]] and r["disagreeing"] == [4]
    lift_slip = mg.FAILURE_CAUSES.index("lift_slip")
    assert r["failure_confusion"][0][lift_slip] == 1 and r["failure_confusion"][lift_slip][lift_slip] == 2
    assert r["max_path_difference_agreeing_m"] == pytest.approx(0.004)
    assert r["max_path_difference_m"] == pytest.approx(0.09)


@pytest.mark.slow
def test_physics_screen_smoke(tmp_path):
    out = tmp_path / "s.json"
    # the recording shares evaluate's compile with the crosscheck tests (force test off)
    _load("physics_screen").main(["--worlds", "2", "--threads", "2", "--only", "no palm",
                                  "--out", str(out)])
    rows = json.loads(out.read_text())["rows"]
    assert [r["variant"].split()[0] for r in rows] == ["paper", "no"]
    assert rows[0]["agree_paper_c"] == 1.0 and rows[0]["agree_mjx"] == 1.0
    assert rows[0]["solver_iterations_mean"] >= 1 and rows[0]["rows_max"] > 0


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("warp") is None, reason="needs warp-lang")
def test_warp_profile_smoke(tmp_path):
    out = tmp_path / "w.json"
    _load("warp_profile").main(["--batches", "2", "--steps", "1", "2", "--tables", "pieces",
                                "--pieces", "state_freeze_rows", "--out", str(out)])
    rows = json.loads(out.read_text())["rows"]
    assert len(rows) == 1 and rows[0]["finite"] and rows[0]["overflowed"] == 0
    assert rows[0]["nefc_max"] >= 6 * 4  # the judged grasp: several condim-6 contacts a world


def test_crosscheck_table_set_and_report():
    """benchmarks/crosscheck_table.py: the mixed set holds issue 16's box, and the report
    counts agreement, confusion and what the fragility flag catches (constructed runs)."""
    import numpy as np

    t = _load("crosscheck_table")
    sizes, fr, ms, seeds = t.mixed_set()
    assert len(seeds) == 64 and set(fr) == {0.4, 0.6, 0.8, 1.0} and ms.min() == 0.3 and ms.max() == 2.0
    n = 4
    z = dict(sizes=np.array([t.ISSUE16[0]] + [[0.05, 0.158, 0.21]] * 3), friction=np.full(n, 0.8),
             mass=np.full(n, 0.9), physics="paper", precision="float32", seconds=1.0, device="cpu",
             mjx_success=np.array([True, True, False, True]),
             c_success=np.array([False, True, False, True]),
             mjx_failure=np.array([0, 0, 7, 0]), c_failure=np.array([7, 0, 7, 0]),
             mjx_ik_converged=np.ones(n, bool), mjx_contact_count=np.full(n, 5),
             mjx_object_rise=np.array([0.096, 0.099, 0.003, 0.0801]),
             mjx_max_displacement=np.full(n, 0.001), mjx_hold_contacts=np.array([1, 1, 0, 1]),
             mjx_verdict_margin=np.array([0.375, 0.375, -1.0, 0.005]),
             c_hold_contacts=np.array([0, 1, 0, 1]),
             path_difference=np.array([0.09, 0.0005, 0.05, 0.001]))
    r = t.table(z)
    assert r["success_agreement"] == 0.75 and r["success_confusion"]["MJX held, C failed"] == 1
    assert r["failure_confusion"]["success -> lift_slip"] == 1
    assert r["max_path_difference_both_held_mm"] == pytest.approx(1.0)
    assert r["fragile"] == 1 and r["disagreeing_flagged"] == 0  # the threshold case only
    assert r["issue16_box"] == {"mjx": "success", "c": "lift_slip", "fragile": False}
    # with let_go in both engines: world 0 (MJX kept a contact, C let go) still disagrees, and
    # a MJX hold after losing every contact would fail
    assert r["success_agreement_contact_kept"] == 0.75
    z["mjx_hold_contacts"] = np.array([0, 1, 0, 1])
    assert t.table(z)["success_agreement_contact_kept"] == 1.0
    # the let_go threshold: runs without the contact-free runs score none
    assert r["success_agreement_let_go"] is None
    z.update(mjx_contact_lost_steps=np.array([1, 0, 40, 3]), c_contact_lost_steps=np.array(
        [30, 0, 40, 0]))
    r = t.table(z)
    # N=1: world 0 agrees (MJX's 1-step gap fails it too), world 3's 3-step MJX gap disagrees;
    # N=2: world 0 disagrees again (chatter spared), world 3 still; N>=5 neither of MJX's gaps
    assert r["success_agreement_let_go"][1] == 0.75 and r["success_agreement_let_go"][2] == 0.5
    assert r["success_agreement_let_go"][5] == 0.75
    assert r["held_contact_lost_steps"] == {"mjx": [0, 1, 3], "c": [0, 0]}
    assert r["bias_p_value"] == 1.0  # one disagreement, MJX's way: no evidence of a lean
    # two sets of one configuration pooled: 8 worlds, the lean counted each way
    pool = t.pooled([z, dict(z, set=1)])
    assert len(pool) == 1 and pool[0]["worlds"] == 8 and pool[0]["sets"] == [0, 1]
    assert (pool[0]["mjx_only_held"], pool[0]["c_only_held"]) == (2, 0)
    assert pool[0]["success_agreement_let_go"][2] == 0.5
    # another set: other widths, heights and seeds, the same pairs and issue 16's box
    s1, f1, m1, seeds1 = t.mixed_set(1)
    assert not np.array_equal(s1, sizes) and set(seeds1).isdisjoint(seeds)
    np.testing.assert_array_equal(f1, fr)
    assert any(np.allclose(s, t.ISSUE16[0]) for s in s1)
