"""The grasp search (mjxgrasp.study.search, python -m mjxgrasp.search): on a fake evaluator with
a known optimum (tests/fakes.py: a smooth held-rate surface over the parameters), its refusals,
its checkpoint and CLI; one real search on MuJoCo C (slow)."""

import json

import numpy as np
import pytest

import mjxgrasp as mg
from fakes import SEARCH_OPTIMUM, fake_search_evaluate, held_probability
from mjxgrasp import search as cli
from mjxgrasp.errors import InputError
from mjxgrasp.grasp.params import NAMES, GraspParams
from mjxgrasp.study.search import HOLDOUT_FIRST_SEED

SIZE = mg.CRACKER_BOX_SIZE


class Recorder:
    """fake_search_evaluate that remembers every call's seeds and params."""

    def __init__(self):
        self.calls = []

    def __call__(self, scene, sizes, seeds, cfg, params):
        self.calls.append((np.asarray(seeds), np.asarray(params)))
        return fake_search_evaluate(scene, sizes, seeds, cfg, params)


def _never(*args):
    raise AssertionError("the evaluator ran although the arguments were bad")


def test_search_reaches_the_fake_optimum_within_its_budget():
    rec = Recorder()
    res = mg.search_grasp(None, SIZE, mg.GraspConfig(), budget=2048, population=8, seeds=8,
                          holdout=64, evaluate=rec)
    assert isinstance(res, mg.SearchResult)
    p_default, p_best = held_probability(np.stack([res.default.row(), res.best.row()]))
    assert p_default < 0.2 and p_best > 0.8  # the surface's top is 0.95 at SEARCH_OPTIMUM
    assert res.best.squeeze == pytest.approx(SEARCH_OPTIMUM["squeeze"], abs=0.006)
    # one batched call per generation (8 x 8 worlds), then one held-out call (2 x 64)
    assert len(rec.calls) == 2048 // 64 + 1 and len(res.history) == 32
    assert [h["evaluations"] for h in res.history] == list(range(64, 2049, 64))
    for g, (seeds, params) in enumerate(rec.calls[:-1]):
        # common random numbers: every candidate meets the same seeds; new ones each generation
        np.testing.assert_array_equal(seeds.reshape(8, 8), np.tile(g * 8 + np.arange(8), (8, 1)))
        assert len(np.unique(params, axis=0)) == 8
    np.testing.assert_array_equal(rec.calls[0][1][0], res.default.row())  # today's competes
    seeds, params = rec.calls[-1]
    assert seeds.min() >= HOLDOUT_FIRST_SEED  # the held-out seeds were never searched
    h = res.holdout
    assert h["best"]["success_rate"] - h["default"]["success_rate"] == h["difference"] > 0.5
    assert h["best"]["ci_low"] > h["default"]["ci_high"]
    assert h["paired"]["p_value"] < 1e-6 and h["paired"]["best_only"] > 30
    assert res.rollouts == 2048 + 128


@pytest.mark.parametrize("kw, word", [
    (dict(budget=10), "budget must be >= population x seeds"),
    (dict(population=2), "population must be an integer >= 4"),
    (dict(seeds=0), "seeds must be"),
    (dict(holdout=0), "holdout must be"),
    (dict(bounds={"squeeze": (0.0, 0.5)}), "squeeze must satisfy"),
    (dict(bounds={"squeeze": (0.02, 0.01)}), "squeeze must satisfy"),
    (dict(bounds={"tilt": (0.0, 0.1)}), "not a searched parameter"),
    (dict(names=("squeeze", "tilt")), "names must be"),
    (dict(sigma=0.0), "sigma"),
])
def test_bad_arguments_are_refused_before_anything_runs(kw, word):
    args = dict(budget=64, population=4, seeds=4, holdout=8, evaluate=_never) | kw
    with pytest.raises(InputError, match=word):
        mg.search_grasp(None, SIZE, mg.GraspConfig(), **args)


def test_a_narrowed_box_and_a_subset_of_parameters_are_kept():
    rec = Recorder()
    res = mg.search_grasp(None, SIZE, mg.GraspConfig(), budget=256, population=8, seeds=4,
                          holdout=4, names=("squeeze", "depth_offset"),
                          bounds={"squeeze": (0.005, 0.012)}, evaluate=rec)
    rows = np.concatenate([p for _, p in rec.calls])
    j = NAMES.index("squeeze")
    assert rows[:, j].min() >= 0.005 and rows[:, j].max() <= 0.012
    fixed = [k for k, n in enumerate(NAMES) if n not in ("squeeze", "depth_offset")]
    np.testing.assert_array_equal(rows[:, fixed], np.tile(GraspParams().row()[fixed],
                                                          (len(rows), 1)))
    assert res.names == ("squeeze", "depth_offset")


def test_a_cut_off_search_resumes_where_it_stopped(tmp_path):
    args = dict(budget=512, population=8, seeds=8, holdout=16, evaluate=fake_search_evaluate)
    whole = mg.search_grasp(None, SIZE, mg.GraspConfig(), **args)

    def stop(rec):
        if rec["generation"] == 2:
            raise KeyboardInterrupt

    ck = tmp_path / "state.pkl"
    with pytest.raises(KeyboardInterrupt):
        mg.search_grasp(None, SIZE, mg.GraspConfig(), checkpoint=ck, on_generation=stop, **args)
    seen = []
    resumed = mg.search_grasp(None, SIZE, mg.GraspConfig(), checkpoint=ck,
                              on_generation=seen.append, **args)
    assert [r["generation"] for r in seen] == list(range(3, 8))  # only what was missing
    assert resumed.history == whole.history
    # (the optimizer's state round-trips through pickle to float rounding)
    np.testing.assert_allclose(resumed.best.row(), whole.best.row(), rtol=1e-9, atol=1e-12)
    with pytest.raises(InputError, match="other arguments"):
        mg.search_grasp(None, SIZE, mg.GraspConfig(), checkpoint=ck, **(args | dict(seeds=4)))


def _argv(out, *more):
    return ["--out", str(out), "--budget", "256", "--population", "8", "--seeds", "4",
            "--holdout", "16", "--no-progress", *more]


def test_cli_writes_and_resumes_on_the_fake(tmp_path, capsys):
    out = tmp_path / "s"
    assert cli.main(_argv(out, "--max-generations", "3"), evaluate=fake_search_evaluate) == 130
    assert (out / "state.pkl").exists() and not (out / "search.json").exists()
    assert "--resume" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # the folder holds a search: --resume or another folder
        cli.main(_argv(out), evaluate=fake_search_evaluate)
    assert cli.main(_argv(out, "--resume"), evaluate=fake_search_evaluate) == 0
    data = json.loads((out / "search.json").read_text())
    assert [h["generation"] for h in data["history"]] == list(range(8))
    assert data["config"]["grasp_strategy"] == "thumb_over" and data["size"] == list(SIZE)
    assert set(data["best"]) == set(NAMES) and data["versions"]["cmaes"]
    assert data["holdout"]["default"]["n"] == 16 and "p_value" in data["holdout"]["paired"]
    assert (out / "convergence.png").read_bytes()[:4] == b"\x89PNG"
    # the same search uninterrupted gives the same history
    assert cli.main(_argv(tmp_path / "t"), evaluate=fake_search_evaluate) == 0
    assert json.loads((tmp_path / "t" / "search.json").read_text())["history"] == data["history"]


@pytest.mark.parametrize("argv, word", [
    (["--budget", "8"], "budget must be >= population x seeds"),
    (["--population", "2", "--budget", "64"], "population must be"),
    (["--budget", "0"], "--budget"),
    (["--size", "0.06,0.158"], "--size"),
])
def test_cli_refuses_bad_input_before_compiling(tmp_path, argv, word, capsys):
    with pytest.raises(SystemExit):
        cli.main(["--out", str(tmp_path / "x"), *argv], evaluate=_never)
    assert word in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_a_real_search_on_mujoco_c(tmp_path):
    """One generation of 4 candidates x 2 seeds and 2 held-out seeds, MuJoCo C, end to end
    through the CLI (the plan stage with parameters compiles once)."""
    out = tmp_path / "real"
    argv = ["--out", str(out), "--impl", "c", "--no-force-test", "--budget", "8",
            "--population", "4", "--seeds", "2", "--holdout", "2", "--no-progress", "--no-render"]
    assert cli.main(argv) == 0
    data = json.loads((out / "search.json").read_text())
    assert data["config"]["impl"] == "c" and len(data["history"]) == 1
    assert data["holdout"]["default"]["n"] == 2
