"""experiments/metric_agreement.py on a synthetic results table (no simulation)."""

import json

import numpy as np
from plots_check import check_png
from scripts import load_script

def _module():
    return load_script("experiments", "metric_agreement")


def test_agreement_table_and_figure(tmp_path):
    ma = _module()
    rng = np.random.default_rng(1)
    n = 200
    success = rng.random(n) < 0.5
    rows = {"success": success, "q1": np.where(success, rng.random(n), 0.0),  # informative
            "normal_sum_norm": rng.random(n),  # uninformative
            "contact_count": rng.integers(0, 8, n), "grasp_valid": np.zeros(n, bool)}
    for d in ("px", "nx", "py", "ny", "pz", "nz"):
        rows[f"force_margin_{d}"] = np.where(success, 5.0, 1.0) + rng.random(n)
    res = ma.write(rows, tmp_path)
    m = res["metrics"]
    assert m["q1"]["auc"] > 0.7 and m["force_margin_min"]["auc"] == 1.0
    assert 0.35 < m["-normal_sum_norm"]["auc"] < 0.65
    assert m["grasp_valid"]["auc"] == 0.5  # a constant score is chance
    assert json.loads((tmp_path / "metric_agreement.json").read_text())["n"] == n
    assert "| q1 |" in (tmp_path / "metric_agreement.md").read_text()
    check_png(tmp_path / "figures" / "metric_roc.png")


def test_physical_study_cells_on_a_fake_evaluator(tmp_path, monkeypatch):
    import mjxgrasp as mg

    ma = _module()
    seen = []

    def fake(scene, sizes, seeds, cfg):  # held iff the grip beats the weight (not physics)
        seen.append(cfg)
        n = len(seeds)
        held = np.full(n, cfg.friction * 10 > cfg.object_mass)
        return {"success": held, "q1": np.full(n, 0.1 * cfg.friction),
                "failure": np.where(held, 0, mg.FAILURE_CAUSES.index("lift_slip")),
                "normal_sum_norm": np.zeros(n), "contact_count": np.full(n, 5),
                "grasp_valid": np.ones(n, bool), "force_margin": np.ones((n, 6))}

    monkeypatch.setattr(mg, "evaluate_grasp", fake)
    rows = ma.physical_study(tmp_path, seeds=2)
    cells = len(ma.PHYSICAL_OPPOSITION) + len(ma.PHYSICAL_THUMB_OVER)
    assert len(seen) == cells and len(rows["success"]) == 2 * cells
    opp = [c for c in seen if c.grasp_strategy == "opposition"]
    assert {(c.friction, c.object_mass) for c in opp} == set(ma.PHYSICAL_OPPOSITION)
    assert all(c.torsional_friction == 0.005 and c.rolling_friction == 0.0001 for c in opp)
    thumb = [c for c in seen if c.grasp_strategy == "thumb_over"]
    assert {(c.friction, c.torsional_friction) for c in thumb} == set(ma.PHYSICAL_THUMB_OVER)
    assert all(c.rolling_friction == c.torsional_friction for c in thumb)
    np.testing.assert_array_equal(rows["success"], rows["friction"] * 10 > rows["mass"])
    saved = np.load(tmp_path / "physical_rows.npz")
    np.testing.assert_array_equal(saved["success"], rows["success"])
    res = ma.write(rows, tmp_path)
    assert res["metrics"]["q1"]["auc"] > 0.5
