"""sim/warp_load.py: the dry run of a step records the modules of the kernels it would launch
(not those launched on no threads), takes capture_if / capture_while bodies once, launches
nothing, and puts Warp's functions back, also when the step raises."""

import types

import pytest

from mjxgrasp.sim import warp_load


class _Kernel:
    def __init__(self, module):
        self.module = module


def _fake_warp(calls):
    def launch(kernel, dim, **_):
        calls.append(("launch", kernel.module, dim))

    def capture_while(condition, while_body, stream=None, **kw):
        raise AssertionError("a real capture_while in a dry run")

    return types.SimpleNamespace(launch=launch, launch_tiled=launch, capture_while=capture_while,
                                 capture_if=capture_while)


def _step(wp, k):
    """A step like mujoco_warp's: launches of 0 and more threads, a tiled launch by keyword,
    a solver loop and a branch."""
    def body():
        wp.launch(k["solve"], dim=(8, 3))

    wp.launch(k["kin"], 8)
    wp.launch(k["limits"], dim=0)  # e.g. no joint limits: Warp loads nothing
    wp.launch_tiled(kernel=k["tile"], dim=(8,), block_dim=32)
    wp.capture_while(None, while_body=body)
    wp.capture_if(None, on_true=lambda: wp.launch(k["yes"], 8),
                  on_false=lambda: wp.launch(k["no"], 8))


def test_dry_run_records_modules_and_launches_nothing():
    calls = []
    wp = _fake_warp(calls)
    originals = dict(vars(wp))
    k = {n: _Kernel(f"mod_{n}") for n in ("kin", "limits", "tile", "solve", "yes", "no")}
    k["no"] = _Kernel(k["kin"].module)  # two kernels of one module: one module
    mjw = types.SimpleNamespace(step=lambda m, d: _step(wp, k))
    mods = warp_load.step_modules(wp, mjw, None, None)
    assert sorted(mods) == ["mod_kin", "mod_solve", "mod_tile", "mod_yes"]
    assert calls == []
    assert vars(wp) == originals


def test_warp_functions_restored_when_the_step_raises():
    wp = _fake_warp([])
    originals = dict(vars(wp))

    def step(m, d):
        wp.launch(_Kernel("a"), 1)
        raise RuntimeError("boom")

    with pytest.raises(RuntimeError, match="boom"):
        warp_load.step_modules(wp, types.SimpleNamespace(step=step), None, None)
    assert vars(wp) == originals


def test_load_step_compiles_the_recorded_modules_then_steps():
    log = []
    wp = _fake_warp(log)
    wp.force_load = lambda device, modules, max_workers: log.append(
        ("force_load", sorted(modules), max_workers))
    wp.capture_while = lambda condition, while_body, stream=None: while_body()
    wp.capture_if = lambda condition, on_true, on_false, stream=None: on_true()
    wp.get_device = lambda: "cuda:0"
    wp.synchronize = lambda: None
    k = {n: _Kernel(f"mod_{n}") for n in ("kin", "limits", "tile", "solve", "yes", "no")}
    mjw = types.SimpleNamespace(step=lambda m, d: _step(wp, k))
    info = warp_load.load_step(wp, mjw, None, None, workers=3)
    assert log[0] == ("force_load", ["mod_kin", "mod_no", "mod_solve", "mod_tile", "mod_yes"], 3)
    assert log[1][0] == "launch" and info["modules"] == 5
    log.clear()
    assert warp_load.load_step(wp, mjw, None, None, workers=0)["modules"] is None
    assert not any(c[0] == "force_load" for c in log)
