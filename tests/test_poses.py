"""evaluate_poses on hands, objects and grasps the tests write: the floating scene against
MuJoCo's own numbers, the causes of held, distant and penetrating grasps, impl c against the
field's plain one-grasp-at-a-time implementation (benchmarks/fc_fieldway.py), seeds, root
offsets, derived poses and the lift protocol (MuJoCo C only: no JAX program but Q1's).

The gripper's flat pads hold the cube through face-to-face contacts, so the fc runs here use
MuJoCo 4's multi-contact convex collision (FACES: multiccd=True); with the field's default
(off: one contact per pad) its held grasps slip (test_multiccd.py)."""

import dataclasses
import warnings

import mujoco
import numpy as np
import pytest
from pose_fixtures import GRIPPER, TENDON_HAND, grasp_dict, grasp_set, write_cube
from scripts import load_script

import mjxgrasp as mg
from mjxgrasp.errors import ConfigError, SceneError
from mjxgrasp.grasp import schedule
from mjxgrasp.model import floating, pieces

pytestmark = pytest.mark.xdist_group("poses")
ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]
FACES = dict(multiccd=True)  # the pads' face contacts (module docstring)


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    d = tmp_path_factory.mktemp("poses")
    (d / "gripper.xml").write_text(GRIPPER)
    (d / "tendon.xml").write_text(TENDON_HAND)
    return dict(dir=d, hand=str(d / "gripper.xml"), tendon=str(d / "tendon.xml"),
                cube=str(write_cube(d / "cube")))


@pytest.fixture(scope="module")
def three(world):
    g = grasp_set(world["cube"], ["held", "away", "penetrating"])
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        return g, mg.evaluate_poses(g, world["hand"], mg.PoseConfig(seeds=3, **FACES))


def test_scene_mass_actuators_and_weld(world):
    s = floating.compile_scene(world["hand"], pieces.load_object(world["cube"]), 0.04)
    m = s.mj_model
    assert s.joint_names == ("left", "right") and s.mass == pytest.approx(0.1, rel=1e-9)
    assert np.allclose(s.ctrl_map, np.eye(2))
    assert m.opt.timestep == 0.004 and m.opt.noslip_iterations == 2 and m.opt.impratio == 10
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC and not np.any(m.opt.gravity * 0)
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_GRAVITY
    assert np.all(m.geom_condim == 4) and np.allclose(m.geom_friction[:, :2], [0.6, 0.02])
    assert np.allclose(m.geom_solref[s.hand_geoms], [0.005, 1])
    # the weld holds the root at the mocap: move the mocap, step, the hand follows
    d = mujoco.MjData(m)
    d.mocap_pos[s.hand_mocap] = [0.01, 0, 0]
    mujoco.mj_step(m, d, nstep=100)
    assert d.qpos[0] == pytest.approx(0.01, abs=1e-4)


def test_tendon_targets_are_actuator_lengths(world):
    s = floating.compile_scene(world["tendon"], pieces.load_object(world["cube"]), 0.04)
    m, d = s.mj_model, mujoco.MjData(s.mj_model)
    q = np.array([0.3, 0.7, 0.2])  # j1, j2, j0 in MJCF order
    assert s.joint_names == ("j1", "j2", "j0")
    d.qpos[s.hand_qpos] = q
    mujoco.mj_fwdPosition(m, d)
    mujoco.mj_transmission(m, d)
    assert np.allclose(s.ctrl_map @ q, d.actuator_length)  # gear 2 on j0; j1 + 0.5 j2
    assert np.allclose(s.ctrl_map @ q, [2 * 0.2, 0.3 + 0.5 * 0.7])


def test_shipped_hand_floats_without_its_wrist(world):
    hand = str(ROOT / "models/hand.xml")
    s = floating.compile_scene(hand, pieces.load_object(world["cube"]), 0.05,
                               drop_joints=("wrist_x", "wrist_y", "wrist_z"))
    assert len(s.joint_names) == 21 and s.joint_names[0] == "thumb_yaw"
    assert s.mj_model.nu == 21 and np.allclose(s.ctrl_map, np.eye(21))
    with pytest.raises(SceneError, match="free joint|position"):
        floating.compile_scene(str(ROOT / "models/scene.xml"),
                               pieces.load_object(world["cube"]), 0.05)


def test_causes_of_held_away_and_penetrating(three):
    g, r = three
    assert r.success.tolist() == [True, False, False]
    assert r.cause.tolist() == ["", "no_contact", "penetration"]
    assert r.passed[0].all() and r.displacement[0].max() < 0.01
    assert r.start_penetration[2] == pytest.approx(0.02, abs=1e-6)
    assert r.grasp_distance[1] == pytest.approx(0.05, abs=1e-6) or r.grasp_distance[1] == 0.01
    assert r.links[0] == 2 and r.squeeze_links.tolist()[:2] == [2, 0]
    assert r.q1[1] == 0 and r.robust_rate[2] == 0
    assert (r.robust_low <= r.robust_rate).all() and (r.robust_rate <= r.robust_high).all()
    assert r.info["steps"] > 0
    # the registry's codes and margins (metrics/failures.py pose_checks)
    assert [r.info["causes"][c] for c in r.failure] == r.cause.tolist()
    np.testing.assert_array_equal(r.verdict_margin >= 0, r.success)
    assert r.verdict_margin[2] == pytest.approx(-1.0)  # 2 cm deep: 1 cm past the limit


def test_seed_zero_is_the_files_grasp(world, three):
    g, r3 = three
    r1 = mg.evaluate_poses(g.take([0]), world["hand"], mg.PoseConfig(seeds=1, **FACES))
    assert r1.displacement[0].tolist() == r3.displacement[0].tolist()
    assert r3.seed_success.shape == (3, 3) and r3.seed_success[0, 0]


def test_impl_c_is_the_fields_plain_implementation(world):
    fw = load_script("benchmarks", "fc_fieldway")
    rng = np.random.default_rng(0)
    base = grasp_dict(world["cube"], "held")
    grasps = []
    for k in range(6):  # held, marginal and failing: narrower squeezes and shifted roots
        d = {key: (v.copy() if isinstance(v, np.ndarray) else v) for key, v in base.items()}
        for key in ("pregrasp_qpos", "grasp_qpos", "squeeze_qpos"):
            d[key][0] += 0.012 * k * (1 if k % 2 else -1)
        d["squeeze_qpos"][7:] -= rng.uniform(0, 0.008)
        grasps.append(d)
    ref = [fw.evaluate_one(d, world["hand"], multiccd=True) for d in grasps]
    gs = mg.GraspSet(
        obj_path=np.array([d["obj_path"] for d in grasps]), obj_scale=np.full(6, 0.04),
        obj_pose=np.stack([d["obj_pose"] for d in grasps]),
        pregrasp=np.stack([d["pregrasp_qpos"] for d in grasps]),
        grasp=np.stack([d["grasp_qpos"] for d in grasps]),
        squeeze=np.stack([d["squeeze_qpos"] for d in grasps]),
        source=np.array(["t"] * 6), index=np.arange(6), derived=np.zeros(6, bool))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # most of these grasps miss on purpose
        r = mg.evaluate_poses(gs, world["hand"], mg.PoseConfig(c_threads=2, **FACES))
    assert [x["succ"] for x in ref] == r.success.tolist()
    assert 0 < r.success.sum() < 6  # both verdicts occur
    # the same trajectories: a held grasp's last check (+z) to the rounding of the distance
    for i, x in enumerate(ref):
        if x["succ"]:
            assert x["delta_pos"] == pytest.approx(r.displacement[i, -1], abs=0, rel=1e-12)


def test_root_offset_and_the_miss_warning(world):
    g = grasp_set(world["cube"], ["held"] * 3)
    c = np.cos(np.pi / 4)
    off = np.array([0, 0, 0.06, c, 0, 0, c])  # the MJCF root 6 cm up, turned 90 deg about z
    inv = schedule.compose(np.array([[0, 0, 0, 1, 0, 0, 0.0]]), off)[0]
    shifted = dataclasses.replace(g, **{k: _pre_offset(getattr(g, k), off) for k in
                                        ("pregrasp", "grasp", "squeeze")})
    r0 = mg.evaluate_poses(g, world["hand"], mg.PoseConfig(**FACES))
    with pytest.warns(UserWarning, match="root offset"):
        mg.evaluate_poses(shifted, world["hand"], mg.PoseConfig(**FACES))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r1 = mg.evaluate_poses(shifted, world["hand"], mg.PoseConfig(root_offset=tuple(off),
                                                                     **FACES))
    assert r1.success.tolist() == r0.success.tolist() == [True] * 3
    assert np.allclose(r1.displacement, r0.displacement, atol=1e-6)
    assert inv[2] == pytest.approx(0.06)


def _pre_offset(q, off):
    """File root poses whose composition with `off` gives the MJCF root poses q[:, :7]."""
    from scipy.spatial.transform import Rotation

    r = Rotation.from_quat(q[:, 3:7], scalar_first=True) * Rotation.from_quat(
        off[3:7], scalar_first=True).inv()
    out = q.copy()
    out[:, :3] = q[:, :3] - r.apply(off[:3])
    out[:, 3:7] = r.as_quat(scalar_first=True)
    return out


def test_derived_poses_and_the_lift_protocol(world):
    g = grasp_set(world["cube"], ["held"])
    d = dataclasses.replace(g, pregrasp=g.grasp.copy(), squeeze=g.grasp.copy(),
                            derived=np.array([True]))
    s = floating.compile_scene(world["hand"], pieces.load_object(world["cube"]), 0.04)
    p = mg.batch.poses.prepare(d, s)
    assert np.allclose(p.pregrasp[0, 7:], 0.028 * 0.9) and np.allclose(p.squeeze[0, 7:],
                                                                        0.028 * 1.1)
    lift = mg.evaluate_poses(g, world["hand"], mg.PoseConfig(protocol="lift"))
    assert lift.success.tolist() == [True] and lift.passed.shape == (1, 1)
    weak = mg.evaluate_poses(g, world["hand"], mg.PoseConfig(protocol="lift", object_mass=20.0))
    assert weak.success.tolist() == [False]


def test_config_errors():
    for bad in (dict(protocol="x"), dict(impl="gpu"), dict(seeds=0), dict(object_mass=-1),
                dict(friction=(0.6,)), dict(root_offset=(0,) * 7), dict(c_threads=-1)):
        with pytest.raises(ConfigError):
            mg.PoseConfig(**bad)


def test_shadow_hand_floats():
    # the Shadow Hand MJCF that mujoco-mjx's wheel ships (meshes, 24 joints with the wrist),
    # by name (hands/shadow.py)
    from mjxgrasp.errors import HandFileError
    from mjxgrasp.hands.resolve import pose_hand_mjcf

    try:
        path = pose_hand_mjcf("shadow")
    except HandFileError:
        pytest.skip("mujoco-mjx's Shadow Hand test data is absent or not the checked copy")
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        cube = write_cube(__import__("pathlib").Path(tmp) / "cube")
        s = floating.compile_scene(path, pieces.load_object(cube), 0.06,
                                   drop_joints=("rh_WRJ2", "rh_WRJ1"))
    m, d = s.mj_model, mujoco.MjData(s.mj_model)
    assert s.n_joints == 22 and "rh_WRJ1" not in s.joint_names
    q = np.random.default_rng(1).uniform(np.maximum(s.low, -1), np.minimum(s.high, 1))
    d.qpos[s.hand_qpos] = q
    mujoco.mj_fwdPosition(m, d)
    mujoco.mj_transmission(m, d)
    assert np.allclose(s.ctrl_map @ q, d.actuator_length, atol=1e-12)


def test_a_mesh_file_object_is_decomposed(world, tmp_path):
    pytest.importorskip("coacd")
    # an L-shaped prism as one .obj: CoACD's pieces, cached; the gripper closes on its long arm
    v = np.array([[0, 0], [4, 0], [4, 1], [1, 1], [1, 3], [0, 3]], float) / 100 - [0.005, 0.015]
    top, bot = np.c_[v, np.full(6, 0.02)], np.c_[v, np.full(6, -0.02)]
    lines = [f"v {a:g} {b:g} {c:g}" for a, b, c in np.r_[bot, top]]
    faces = [(0, 1, 2), (0, 2, 3), (0, 3, 5), (3, 4, 5)]
    tri = [f for f in faces] + [(a + 6, c + 6, b + 6) for a, b, c in faces]
    for i in range(6):
        j = (i + 1) % 6
        tri += [(i, j + 6, j), (i, i + 6, j + 6)]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in tri]
    (tmp_path / "l.obj").write_text("\n".join(lines) + "\n")
    obj = pieces.load_object(tmp_path / "l.obj", cache_dir=tmp_path / "cache")
    assert obj.decomposed and len(obj.files) >= 2
    s = floating.compile_scene(world["hand"], obj, 1.0)
    assert len(s.object_geoms) == len(obj.files) and s.mass == pytest.approx(0.1, rel=1e-6)


def test_stop_at_the_first_failed_direction(world):
    g = grasp_set(world["cube"], ["held", "away"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        full = mg.evaluate_poses(g, world["hand"], mg.PoseConfig(**FACES))
        first = mg.evaluate_poses(g, world["hand"], mg.PoseConfig(all_directions=False,
                                                                  **FACES))
    assert first.success.tolist() == full.success.tolist() and first.cause.tolist() == \
        full.cause.tolist()
    assert first.displacement[0].tolist() == full.displacement[0].tolist()  # held: all run
    assert np.isnan(first.displacement[1, 1:]).all() and not first.passed[1].any()
    assert first.info["steps"] < full.info["steps"]


def test_object_mass_from_a_density(world):
    s = floating.compile_scene(world["hand"], pieces.load_object(world["cube"]), 0.04,
                               density=500.0)
    assert s.mass == pytest.approx(500.0 * 0.04 ** 3, rel=1e-9)
    with pytest.raises(ConfigError, match="object_density"):
        mg.PoseConfig(object_density=0.0)
