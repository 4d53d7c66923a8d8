"""mjxgrasp.errors: each kind of bad input raises its own ValueError subclass, naming the
argument, before anything is compiled."""

import shutil

import numpy as np
import pytest

import mjxgrasp as mg
from mjxgrasp import errors
from mjxgrasp.grasp import planner
from mjxgrasp.report import results
from mjxgrasp.study import finish
from mjxgrasp.study import run as study
from mjxgrasp.sim import warp_backend
from mjxgrasp.model.scene import default_scene_path
from mjxgrasp.model.sizespec import parse_sizes


def test_every_error_is_a_value_error():
    for kind in (errors.ConfigError, errors.InputError, errors.SceneError, errors.ResumeError,
                 errors.BackendError, errors.HandFileError):
        assert issubclass(kind, errors.MjxgraspError) and issubclass(kind, ValueError)
    assert mg.errors is errors


@pytest.mark.parametrize("change", [dict(friction=-1.0), dict(protocol="table"),
                                    dict(ik_iterations=0), dict(force_cap=0.5)])
def test_config_errors(change):
    with pytest.raises(errors.ConfigError, match=next(iter(change))):
        mg.GraspConfig(**change)


def test_input_errors(tmp_path):
    scene = mg.load_scene()
    box = np.array([mg.CRACKER_BOX_SIZE])
    with pytest.raises(errors.InputError, match="object_size"):
        mg.evaluate_grasp(scene, [[0.5, 0.1, 0.1]], [0])
    with pytest.raises(errors.InputError, match="seeds"):
        mg.evaluate_grasp(scene, box, [-1])
    with pytest.raises(errors.ConfigError, match="cfg"):
        mg.evaluate_grasp(scene, box, [0], cfg={"friction": 1.0})
    with pytest.raises(errors.InputError, match="targets"):
        mg.solve_ik(scene, np.zeros((2, 4, 3)))
    with pytest.raises(errors.InputError, match="contact_normal"):
        mg.validate_grasp(np.zeros((4, 3)), np.zeros((3, 3)), np.ones(4, bool), mg.GraspConfig())
    with pytest.raises(errors.InputError, match="grid"):
        parse_sizes("grid:w=0.1")
    with pytest.raises(errors.InputError, match="seeds"):
        study.run_study(box, np.array([0, 0]), mg.GraspConfig(), tmp_path, batch_size=8)


def test_scene_errors(tmp_path):
    with pytest.raises(errors.SceneError, match="path"):
        mg.load_scene(tmp_path / "none.xml")
    models = tmp_path / "models"
    shutil.copytree(default_scene_path().parent, models)
    obj = models / "object.xml"
    text = obj.read_text()
    obj.write_text(text.replace('type="box" size="0.030 0.079 0.105"', 'type="sphere" size="0.03"'))
    sphere = mg.load_scene(models / "scene.xml")  # a scene's own object shape
    assert sphere.object_shape == "sphere"
    np.testing.assert_allclose(sphere.nominal_size, 0.06)
    obj.write_text(text.replace('type="box" size="0.030 0.079 0.105"',
                                'type="ellipsoid" size="0.03 0.04 0.05"'))
    with pytest.raises(errors.SceneError, match="'box', 'cylinder', 'sphere', 'capsule'.*ellipsoid"):
        mg.load_scene(models / "scene.xml")
    with pytest.raises(errors.InputError, match="object must be one of"):
        mg.load_scene(object="torus")
    with pytest.raises(errors.ConfigError, match="strategy"):
        planner.strategy_scene(mg.load_scene(), "pinch")


def test_resume_errors(tmp_path):
    meta = tmp_path / "meta.json"
    meta.write_text('{"friction": 1.0}')
    with pytest.raises(errors.ResumeError, match="friction"):
        results.check_meta(meta, {"friction": 0.5}, tmp_path)
    with pytest.raises(errors.ResumeError, match="no saved study"):
        finish.merge_study(tmp_path)


def test_backend_error(monkeypatch):
    monkeypatch.setattr(warp_backend, "warp_available", lambda: False)
    with pytest.raises(errors.BackendError, match="impl"):
        warp_backend.require_warp("impl")
