"""The benchmarks run end to end at a tiny scale (smoke tests: no timing is asserted)."""

import importlib.util
import json
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _load(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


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


def test_step_profile_smoke(tmp_path):
    out = tmp_path / "p.json"
    _load("step_profile").main(["--batches", "2", "--steps", "2", "--only", "base",
                                "--out", str(out)])
    rows = json.loads(out.read_text())["rows"]
    assert len(rows) == 1 and rows[0]["finite"] and rows[0]["contacts_active"] >= 4
