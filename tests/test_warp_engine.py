"""sim/engines/warp.py: MuJoCo Warp on a union model of every group of a call. On the example
set in four (object, scale) groups of one and two pieces, with held, dropped and penetrating
grasps, 2 seeds: one union run gives every verdict of the per-group runs and of MuJoCo C, and
buffers too small for the work are grown and the chunk run again (never cut), with the same
verdicts. Slow: MuJoCo Warp compiles its kernels on the CPU (minutes, cached after)."""

import dataclasses

import numpy as np
import pytest

import mjxgrasp as mg
from mjxgrasp.batch import poses as bp
from mjxgrasp.batch import engines
from mjxgrasp.batch.engines.mjx import WarpEngine
from mjxgrasp.sim import warp_backend
from pose_fixtures import EXAMPLE_CFG, example_groups

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("poses"),
              pytest.mark.skipif(not warp_backend.warp_available(), reason="warp-lang missing")]
CFG = dataclasses.replace(EXAMPLE_CFG, seeds=2)


@pytest.fixture(scope="module")
def grasps(tmp_path_factory):
    return example_groups(tmp_path_factory.mktemp("objects"))


@pytest.fixture(scope="module")
def c_result(grasps):
    return mg.evaluate_poses(grasps, "fourfinger", CFG)


def _with_engine(monkeypatch, eng):
    monkeypatch.setattr(engines, "of", lambda cfg: eng)


def test_one_union_run_gives_the_per_group_and_c_verdicts(grasps, c_result, monkeypatch):
    eng = WarpEngine(batch_size=64)
    _with_engine(monkeypatch, eng)
    cfg = dataclasses.replace(CFG, impl="warp")
    union = mg.evaluate_poses(grasps, "fourfinger", cfg)
    assert eng.usage["groups"] == 4 and eng.usage["overflowed"] == 0
    assert set(union.cause) >= {"", "penetration"} and any(c.startswith("slip")
                                                           for c in union.cause)
    per_group = [mg.evaluate_poses(grasps.take(idx), "fourfinger", cfg)
                 for idx in bp.groups(grasps)]
    order = np.concatenate(bp.groups(grasps))
    for k in ("seed_success", "cause", "passed"):
        want = np.concatenate([getattr(r, k) for r in per_group])
        assert np.array_equal(getattr(union, k)[order], want), k
        assert np.array_equal(getattr(union, k), getattr(c_result, k)), k
    held = union.passed & c_result.passed
    np.testing.assert_allclose(union.displacement[held], c_result.displacement[held],
                               atol=2e-3)


def test_small_buffers_grow_and_keep_the_verdicts(grasps, c_result, monkeypatch):
    eng = WarpEngine(batch_size=64, contacts=1, njmax=4)
    _with_engine(monkeypatch, eng)
    res = mg.evaluate_poses(grasps, "fourfinger", dataclasses.replace(CFG, impl="warp"))
    assert eng.usage["reruns"] > 0 and eng.usage["overflowed"] == 0
    assert eng.usage["approach_buffers"][0] > 1
    assert np.array_equal(res.seed_success, c_result.seed_success)
    assert np.array_equal(res.cause, c_result.cause)
