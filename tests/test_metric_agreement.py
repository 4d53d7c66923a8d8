"""experiments/metric_agreement.py on a synthetic results table (no simulation)."""

import json

import numpy as np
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
    assert (tmp_path / "figures" / "metric_roc.png").stat().st_size > 1000
