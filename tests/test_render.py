"""Headless pictures: frames are real images of the scene at the requested size, a replay for
rendering reproduces evaluate_grasp's verdict, and a phase strip has one panel per phase.

The simulating tests replay the shared recorded batches of tests/batches.py (`mixed`: held
boxes and boxes the hand cannot span; `heavy`: a box that slips out in the lift) in MuJoCo C and
compare with MJX's verdicts (tests/test_evaluate.py checks the same recordings against
evaluate_grasp); the frame tests render the `home` keyframe and simulate nothing.
"""

import mujoco
import numpy as np
import pytest
from PIL import Image

import mjxgrasp as mg
from mjxgrasp.batch.figure_states import phase_at, phase_steps
from mjxgrasp.model.c_model import c_model
from mjxgrasp.viz.offscreen import Offscreen, gl_backend
from mjxgrasp.viz.render import (
    replay_recorded, replay_rollouts, size_tag, study_picks, write_pictures,
)
from mjxgrasp.viz.strip import GAP



@pytest.fixture(scope="module")
def scene():
    return mg.load_scene()


def home(m):
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    mujoco.mj_forward(m, d)
    return d


def project(m, d, points, width, height, camera="grasp"):
    """Pixel (column, row) of world points (N, 3) in the pinhole camera `camera`."""
    c = m.camera(camera).id
    pc = (np.asarray(points) - d.cam_xpos[c]) @ d.cam_xmat[c].reshape(3, 3)  # camera frame
    f = 0.5 * height / np.tan(np.radians(m.cam_fovy[c]) / 2)
    depth = -pc[:, 2]  # a MuJoCo camera looks along its -z
    return np.stack([width / 2 + f * pc[:, 0] / depth, height / 2 - f * pc[:, 1] / depth], 1)


def box_corners(d, geom, half):
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    return d.geom_xpos[geom] + (signs * half) @ d.geom_xmat[geom].reshape(3, 3).T


# ------------------------------------------------------------------------ frames (no simulation)


@pytest.mark.parametrize("width, height", [(200, 150), (321, 123)])
def test_frame_is_a_real_image_at_the_requested_size(scene, width, height):
    m = scene.mj_model
    d = home(m)
    with Offscreen(m, width, height) as cam:
        rgb = cam.rgb(m, d)
        seg = cam.segmentation(m, d)
    assert gl_backend() in ("egl", "osmesa", "glfw")
    assert rgb.shape == (height, width, 3) and rgb.dtype == np.uint8
    assert seg.shape == (height, width)
    assert rgb.std() > 20, "blank frame"
    assert len(np.unique(rgb.reshape(-1, 3), axis=0)) > 50
    obj = seg == scene.object_geom
    assert obj.sum() > 0.02 * width * height
    assert np.any(seg == scene.table_geom)
    assert np.any(np.isin(seg, np.flatnonzero(scene.geom_finger >= 0))), "the hand is not drawn"
    r, g, _ = rgb[obj].astype(int).mean(axis=0)  # the object is red (models/object.xml)
    assert r > g + 60
    col, row = np.round(project(m, d, d.geom_xpos[[scene.object_geom]], width, height)[0])
    assert obj[int(row), int(col)], "the object's centre is not where the camera model puts it"


def test_silhouette_follows_the_model(scene):
    """A box of another size moved into free space: its pixels fill its corners' projection."""
    w, h = 240, 180
    half = np.array([0.05, 0.04, 0.03])
    m = c_model(scene, 2 * half, 0.2, 1.0)
    d = home(m)
    d.qpos[scene.object_qpos:scene.object_qpos + 3] = [0.1, 0.1, half[2]]
    mujoco.mj_forward(m, d)
    with Offscreen(m, w, h) as cam:
        obj = cam.segmentation(m, d) == scene.object_geom
    uv = project(m, d, box_corners(d, scene.object_geom, half), w, h)
    lo, hi = uv.min(axis=0), uv.max(axis=0)  # (column, row)
    assert np.all(lo > 0) and hi[0] < w and hi[1] < h  # the whole box is in view
    rows, cols = np.nonzero(obj)
    assert obj.sum() > 200
    assert cols.min() >= lo[0] - 2 and cols.max() <= hi[0] + 2
    assert rows.min() >= lo[1] - 2 and rows.max() <= hi[1] + 2
    assert cols.max() - cols.min() >= 0.9 * (hi[0] - lo[0]) - 2
    assert rows.max() - rows.min() >= 0.9 * (hi[1] - lo[1]) - 2


def test_bad_frame_requests(scene):
    m = scene.mj_model
    with pytest.raises(ValueError, match="width"):
        Offscreen(m, m.vis.global_.offwidth + 1, 100)
    with pytest.raises(ValueError, match="camera"):
        Offscreen(m, 100, 100, camera="nope")


def test_phase_steps():
    lift = phase_steps(mg.GraspConfig())
    assert list(lift) == ["pre-grasp", "contact", "grasp held", "lifted", "after perturbation"]
    assert list(lift.values()) == sorted(lift.values())
    paper = phase_steps(mg.GraspConfig(protocol="paper"))
    assert "lifted" not in paper and len(paper) == 4
    cfg = mg.GraspConfig()
    assert [phase_at(cfg, t) for t in (0, lift["pre-grasp"], lift["grasp held"],
                                       lift["lifted"], lift["after perturbation"])] == [
        "approach", "close", "settle", "hold", "done"]
    assert phase_at(mg.GraspConfig(protocol="paper"), paper["grasp held"] + 1) == "perturbation"


def test_study_picks():
    rows = dict(size_x=np.array([0.06, 0.06, 0.06, 0.05, 0.05]), size_y=np.full(5, 0.158),
                size_z=np.full(5, 0.21), seed=np.array([3, 1, 2, 0, 1]),
                success=np.array([True, False, True, True, True]))
    picks = study_picks(rows)
    assert [(size_tag(s), k, o) for s, k, o in picks] == [
        ("0.060x0.158x0.210", 2, "success"), ("0.060x0.158x0.210", 1, "failure"),
        ("0.050x0.158x0.210", 0, "success")]


# ------------------------------------------------------------------------ replay (one recording)


def _replay(scene, b):
    return replay_recorded(scene, b["cfg"], b["sizes"], b["seeds"], b["res"], b["rec"])


@pytest.fixture(scope="module")
def replayed(scene, batches):
    return _replay(scene, batches("mixed"))


@pytest.mark.parametrize("case", ["mixed", "heavy"])
def test_replay_reproduces_the_verdict_of_evaluate_grasp(scene, batches, case):
    """Successes, IK failures and (too heavy a box) boxes slipping out in the lift alike: MuJoCo C
    replaying the recorded controls reaches MJX's verdicts."""
    b = batches(case)
    rp, res = _replay(scene, b), b["res"]
    causes = {mg.FAILURE_CAUSES[k] for k in res["failure"]}
    assert causes == ({"lift_slip"} if case == "heavy" else {"success", "ik"}), causes
    np.testing.assert_array_equal(rp.c["success"], res["success"])
    np.testing.assert_array_equal(rp.c["lift_passed"], res["lift_passed"])
    np.testing.assert_array_equal(rp.mjx["success"], res["success"])
    np.testing.assert_array_equal(rp.mjx["failure"], res["failure"])
    last = phase_steps(b["cfg"])["after perturbation"]
    assert rp.qpos.shape[:2] == (len(b["seeds"]), last + 1)


@pytest.mark.slow  # a rollout of its own batch size: a compile (11 s) of its own
def test_replay_rollouts_records_and_replays(scene, replayed):
    """replay_rollouts (record, then replay_recorded) of one world gives the C path that the
    shared batch's replay has for that (size, seed)."""
    import batches as b

    size, seed = b.MIXED[0]
    rp = replay_rollouts(scene, size[None], [seed])
    np.testing.assert_array_equal(rp.qpos[0], replayed.qpos[0])
    assert rp.mjx["success"][0] == replayed.mjx["success"][0] == rp.c["success"][0]


def test_phase_strip_and_gif(scene, replayed, tmp_path):
    w, h = 160, 120
    ok = int(np.flatnonzero(replayed.mjx["success"])[0])
    bad = int(np.flatnonzero(~replayed.mjx["success"])[0])
    rows = write_pictures(scene, replayed, tmp_path, which=[ok, bad], names=["ok", "bad"],
                          width=w, height=h, contacts=True)
    assert [r["success"] for r in rows] == [True, False]
    assert rows[1]["failure"] != "success"
    n = len(phase_steps(replayed.cfg))
    for r in rows:
        img = np.asarray(Image.open(r["png"]).convert("RGB"))
        assert img.shape[1] == n * w + (n - 1) * GAP and img.shape[0] > h
        mid = img.shape[0] // 2  # a row through the frames, below the title, above the labels
        for k in range(n):  # panels separated by blank gaps, each a real picture
            x = k * (w + GAP)
            assert img[:, x:x + w].std() > 20
            if k < n - 1:
                assert np.all(img[mid - 20:mid + 20, x + w:x + w + GAP] == 255)
    gif = write_pictures(scene, replayed, tmp_path, which=[ok], names=["ok"], width=w, height=h,
                         gif=True)[0]["gif"]
    with Image.open(gif) as im:
        assert im.n_frames > 20 and im.size == (w, h)


def test_titles_name_the_object():
    """A box by its sides, a primitive by its parameters, a mesh by its name and scale."""
    from types import SimpleNamespace

    from mjxgrasp.model.objects import SHAPES
    from mjxgrasp.viz.render import object_text

    assert object_text(SimpleNamespace(shape=SHAPES["box"]), [0.06, 0.158, 0.21]) == \
        "0.060 x 0.158 x 0.210 m box"
    assert object_text(SimpleNamespace(shape=SHAPES["cylinder"]), [0.06, 0.06, 0.12]) == \
        "cylinder, radius 30 mm, height 120 mm"
    mesh = SimpleNamespace(name="mug", scale=1.2, params=("scale",))
    text = object_text(SimpleNamespace(shape=mesh), [0.096, 0.096, 0.12])
    assert text == "mug x1.2, 96 x 96 x 120 mm" and "box" not in text
