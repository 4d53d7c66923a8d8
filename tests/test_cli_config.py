"""The render and crosscheck commands judge a hand as the sweep does (model/options.py:
judged_config for a hand of fewer fingers than the contact check asks for) and refuse
out-of-range physics as argparse errors naming the option. The commands' work is replaced by
recorders: what is tested is the config they build."""

import pathlib

import pytest

import mjxgrasp as mg
from mjxgrasp.hands.resolve import resolve_hand
from mjxgrasp.model.options import judged_config
from mjxgrasp.replay import crosscheck
from mjxgrasp.viz import render

THREE = pathlib.Path(__file__).resolve().parents[1] / "examples" / "threefinger_hand.xml"


@pytest.fixture
def seen(monkeypatch):
    """The cfg each command hands to its work, recorded instead of running it."""
    got = []

    class Summary:
        n, agreement, field_agreement, max_object_deviation = 0, 1.0, {}, 0.0

        def summary(self):
            return {}

    monkeypatch.setattr(crosscheck, "crosscheck",
                        lambda scene, size, seeds, cfg: got.append(cfg) or Summary())
    monkeypatch.setattr(render, "render_rollouts", lambda scene, size, seed, cfg, out, **kw:
                        got.append(cfg) or [])
    monkeypatch.setattr("mjxgrasp.model.scene.load_scene", lambda hand="dexhand": hand)
    return got


@pytest.mark.parametrize("main", [render.main, crosscheck.main], ids=["render", "crosscheck"])
def test_a_three_finger_hand_is_judged_as_the_sweep_judges_it(main, seen):
    assert main(["--hand", str(THREE), "--friction", "0.7", "--mass", "0.2"]) == 0
    cfg = seen[-1]
    hand, _ = resolve_hand(str(THREE))
    want = judged_config(mg.GraspConfig(grasp_strategy=hand.default_strategy, friction=0.7,
                                        object_mass=0.2), hand)
    assert cfg.min_contacts == hand.n_fingers == 3 and cfg.normal_weighting == "force"
    assert cfg.replace(impl=want.impl) == want
    assert main([]) == 0  # the five-finger default keeps the paper's check
    assert seen[-1].min_contacts == mg.GraspConfig().min_contacts


@pytest.mark.parametrize("main", [render.main, crosscheck.main], ids=["render", "crosscheck"])
@pytest.mark.parametrize("argv, word", [(["--friction", "-1"], "friction"),
                                        (["--mass", "0"], "object_mass")])
def test_out_of_range_physics_is_an_argparse_error(main, argv, word, seen, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2 and word in capsys.readouterr().err
    assert not seen


def test_the_sweep_and_evaluate_say_a_setting_in_the_same_words(monkeypatch):
    import argparse

    from mjxgrasp.config import PROTOCOL_ABOUT
    from mjxgrasp.model.options import HAND_ABOUT, IMPL_ABOUT
    from mjxgrasp.study import cli, poses_cli

    helps, real = {}, argparse.ArgumentParser.add_argument

    def record(self, *names, **kw):
        helps.setdefault(self.prog, {})[names[0]] = kw.get("help", "")
        return real(self, *names, **kw)

    monkeypatch.setattr(argparse.ArgumentParser, "add_argument", record)
    sweep, evaluate = (helps[p.prog] for p in (cli.build_parser(), poses_cli.build_parser()))
    assert {"--hand", "--protocol", "--impl", "--seeds", "--friction", "--torsional-friction",
            "--mass", "--c-threads", "--c-processes", "--batch-size", "--out", "--resume",
            "--no-render", "--no-progress"} <= sweep.keys() & evaluate.keys()
    for o in ("--c-threads", "--c-processes", "--no-progress"):
        assert sweep[o] == evaluate[o], o
    for o in ("--friction", "--torsional-friction", "--mass", "--batch-size", "--no-render"):
        assert sweep[o].split("(")[0] == evaluate[o].split("(")[0], o  # the defaults differ
    assert "one per seed" in sweep["--seeds"] and "one per seed" in evaluate["--seeds"]
    for o, words in (("--protocol", [PROTOCOL_ABOUT["lift"]]),
                     ("--impl", [IMPL_ABOUT[k] for k in ("c", "jax", "warp")]),
                     ("--hand", [HAND_ABOUT[k] for k in ("dexhand", "fourfinger")])):
        assert all(w in sweep[o] and w in evaluate[o] for w in words), o


def test_box_only_commands_read_the_sweeps_sizes_tokens():
    """render's and crosscheck's --sizes are the sweep's option: X,Y,Z, cracker and grid tokens
    give box sizes (duplicates dropped, the default where none given); a shape's parameters are
    refused naming the option."""
    import numpy as np

    from mjxgrasp.model.options import size_arg, sizes_of

    got = sizes_of([size_arg("0.06,0.158,0.21"), size_arg("cracker"),
                    size_arg("grid:x=0.04:0.06:2")], (1, 1, 1))
    np.testing.assert_allclose(got, [[0.06, 0.158, 0.21], [0.04, 0.158, 0.21]])
    np.testing.assert_allclose(sizes_of(None, (0.05, 0.1, 0.2)), [[0.05, 0.1, 0.2]])
    with pytest.raises(ValueError, match="--sizes"):
        sizes_of([size_arg("r=0.03,h=0.1")], (1, 1, 1))
