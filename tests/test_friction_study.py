"""experiments/friction_study.py on synthetic results (no simulation)."""

import json

import numpy as np

import mjxgrasp as mg
from plots_check import check_png
from scripts import load_script

def _module():
    return load_script("experiments", "friction_study")


def test_cell_counts_intervals_and_margins():
    fs = _module()
    res = dict(success=np.array([True, True, False, True]),
               force_margin=np.array([[5.0, 6, 7, 8, 9, 4], [3, 6, 7, 8, 9, 9], [0] * 6,
                                      [7, 7, 7, 7, 7, 7]]),
               q1=np.array([0.1, 0.2, 0.0, 0.3]),
               failure=np.array([0, 0, mg.FAILURE_CAUSES.index("lift_slip"), 0]))
    c = fs.cell(res)
    assert (c["n"], c["held"]) == (4, 3) and c["failures"] == ["lift_slip"]
    assert 0.3 < c["ci_low"] < 0.75 < c["ci_high"] <= 1.0
    assert c["min_force_margin_n"] == 4.0 and c["q1"] == 0.2  # medians over held grasps
    assert fs.cell({**res, "success": np.zeros(4, bool)})["q1"] is None


def test_table_and_figure_from_saved_results(tmp_path):
    fs = _module()
    cell = dict(n=8, held=4, ci_low=0.2, ci_high=0.8, min_force_margin_n=3.0, q1=0.01,
                failures=[])
    out = {"spin": [dict(strategy=s, friction=mu, spin=sp, **cell) for s in fs.STRATEGIES
                    for mu in fs.SLIDING for sp in fs.SPIN],
           "thickness": [dict(strategy=s, thickness=w, **{**cell, "q1": None})
                         for s in fs.STRATEGIES for w in fs.THICKNESS]}
    (tmp_path / "friction_study.json").write_text(json.dumps(out))
    assert fs.main(["--out", str(tmp_path), "--replot"]) == 0
    md = (tmp_path / "friction_study.md").read_text()
    assert md.count("| opposition |") == len(fs.SLIDING) * len(fs.SPIN) + len(fs.THICKNESS)
    assert "4/8" in md and "20-80%" in md
    check_png(tmp_path / "friction_study.png")
