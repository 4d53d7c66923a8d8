"""The MJX engines of the pose schedules (mjxgrasp/sim/engines/mjx.py) against MuJoCo C
(engines/c.py) on a scene this file writes: a two-finger slide gripper with position actuators
and a cube of one convex piece, under the field's fc protocol (floating.FcPhysics: elliptic
cones, condim 4, noslip 2 in C).

Grasps (rows of every schedule): "held" (the pads squeeze two opposite faces), "away" (the
fingers 6 cm above the cube: no direction holds; at 5 cm the push up would meet the fingers
right at the 5 cm threshold) and "penetrating" (the pads start 5 mm inside the cube, within the
pre-check's 1 cm, so such a grasp is simulated), at two scales of the cube.

Measured on the 2-core CPU (mujoco 4.0.1, mujoco-mjx 3.17.0, jax 0.10.2, warp-lang 1.19):
  * MJX-JAX (float32, no noslip): the same verdict, divergence and stopping check per
    direction as C for every row at both scales; object poses at the checks within 4.2 mm and
    2.3 degrees of C's, the approach's end within 0.9 mm (C: 1.8 mm and 0.08 mm of slip, MJX-JAX
    up to 4.3 mm: its convex collision drops to one contact per pad at a few steps, see the
    engine's docstring). One compile (12-25 s XLA after ~5-8 s tracing) serves both scales; a
    run of the 3 x 6 worlds takes ~7 s.
  * MJX-Warp (float32, noslip 2): C's poses within 1e-7 m, the same verdicts. Warp's kernels
    compile once (~85 s cold, then cached in ~/.cache/warp), the XLA program in ~3 s; a step
    costs ~2-3 ms a world on the CPU, so its test holds 100 steps (2 checks): ~20 s.
POS_TOL and ANGLE_TOL hold the measured MJX-JAX gaps with a margin. The scenes run MuJoCo 4's
multi-contact convex collision (FACES; the field's default turns it off): the pads hold the cube
through face contacts, MJX-JAX's convex collider gives several contacts per pad whatever the
flag, and MJX-Warp reads the flag as C does; the numbers above were measured so.
"""

import dataclasses

import numpy as np
import pytest
from pose_fixtures import GRIPPER, write_cube

from mjxgrasp.errors import BackendError, ConfigError, SceneError
from mjxgrasp.grasp import schedule
from mjxgrasp.grasp.poses import GraspSet
from mjxgrasp.metrics import fc
from mjxgrasp.model import floating, pieces
from mjxgrasp.sim import warp_backend
from mjxgrasp.batch.engines import engine
from mjxgrasp.batch.engines.c import CEngine
from mjxgrasp.batch.engines.mjx import WarpEngine
from mjxgrasp.engine_names import ENGINES
from mjxgrasp.sim.engines import base
from mjxgrasp.sim.engines import mjx as mjx_engine

pytestmark = pytest.mark.xdist_group("pose_mjx")

ROWS = ("held", "away", "penetrating")
SCALES = (0.04, 0.05)  # the cube's edge, m
PAD = 0.045  # a finger's joint value at which its pad reaches x = 0 (its inner face: q - PAD)
POS_TOL = 0.01  # m: object positions at the checks, MJX-JAX against C (measured <= 4.2 mm)
ANGLE_TOL = 5.0  # degrees: their rotations (measured <= 2.3)
WARP_POS_TOL = 1e-5  # m: MJX-Warp against C (measured < 1e-7)
FACES = floating.FcPhysics(multiccd=True)  # the pads' face contacts (module docstring)


def holds(ref, pose) -> bool:
    return bool(fc.holds(ref, pose))


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    root = tmp_path_factory.mktemp("pose_engines")
    (root / "gripper.xml").write_text(GRIPPER)
    return str(root / "gripper.xml"), str(write_cube(root / "cube"))


def make_scene(files, scale: float, physics: floating.FcPhysics = FACES,
               **kw) -> floating.PoseScene:
    hand, cube = files
    return floating.compile_scene(hand, pieces.load_object(cube), scale, physics=physics, **kw)


def grasps(cube: str, scale: float) -> GraspSet:
    """ROWS at a cube of edge `scale`: joints q (both fingers), the root's height dz."""
    touch = PAD - scale / 2  # q at which the pads touch the faces

    def pose(q, dz=0.0):
        return np.r_[0, 0, dz, 1, 0, 0, 0, q, q]

    away = scale / 2 + 0.03 + 0.06  # the fingers' lower ends 6 cm above the cube
    pre = [pose(0.0), pose(0.0, away), pose(touch + 0.005)]
    grasp = [pose(touch + 0.003), pose(touch + 0.003, away), pose(touch + 0.005)]
    squeeze = [pose(touch + 0.010), pose(touch + 0.010, away), pose(touch + 0.012)]
    B = len(ROWS)
    return GraspSet(obj_path=np.array([cube] * B), obj_scale=np.full(B, scale),
                    obj_pose=np.tile([0, 0, 0, 1, 0, 0, 0.0], (B, 1)), pregrasp=np.stack(pre),
                    grasp=np.stack(grasp), squeeze=np.stack(squeeze), source=np.array(["t"] * B),
                    index=np.arange(B), derived=np.zeros(B, bool))


def make_schedule(scene, files, scale: float) -> schedule.Schedule:
    return schedule.build(scene, grasps(files[1], scale), np.array([0]))


def verdict(tr, s) -> fc.Verdict:
    return fc.judge(tr.start + np.r_[s.ref_offset, 0, 0, 0, 0], tr.checks, tr.diverged)


def pose_gaps(a, b) -> tuple[np.ndarray, np.ndarray]:
    """(W, D) the largest position (m) and rotation (degrees) gap between two traces' checks."""
    d, ang = fc.delta_pose(a.checks, b.checks)
    return d.max(axis=-1), ang.max(axis=-1)


@pytest.fixture(scope="module")
def jax_runs(files):
    """{scale: (schedule, C trace, MJX-JAX trace, the program's cache size after it)}, the
    scales in order: the second scene is the same cube at another scale."""
    eng = engine("jax", batch_size=4)
    out = {}
    for scale in SCALES:
        scene = make_scene(files, scale)
        s = make_schedule(scene, files, scale)
        eng.check_poses(scene)
        tj = eng.run_poses(scene, s, holds)
        size = mjx_engine.program(mjx_engine.statics(scene, mjx_engine.JAX))._cache_size()
        out[scale] = (s, CEngine().run_poses(scene, s, holds), tj, size)
    return out


@pytest.mark.slow  # one MJX-JAX compile (~30 s) and two runs of 18 worlds (~7 s each)
@pytest.mark.parametrize("scale", SCALES)
def test_jax_agrees_with_c(jax_runs, scale):
    s, tc, tj, _ = jax_runs[scale]
    vc, vj = verdict(tc, s), verdict(tj, s)
    assert vc.passed[0].all() and not vc.passed[1].any() and vc.passed[2].all()  # the rows
    np.testing.assert_array_equal(vj.passed, vc.passed)
    np.testing.assert_array_equal(vj.diverged, vc.diverged)
    np.testing.assert_array_equal(vj.stop, vc.stop)
    gap, ang = pose_gaps(tc, tj)
    assert gap.max() < POS_TOL, gap
    assert ang.max() < ANGLE_TOL, ang
    assert np.abs(tj.approach_qpos - tc.approach_qpos).max() < POS_TOL
    assert tj.steps == s.n_worlds * (s.approach_steps + s.force.shape[1] * s.hold_steps)


@pytest.mark.slow  # shares jax_runs' compile
def test_one_jax_compile_serves_two_scales(jax_runs):
    (sa, _, ta, size_a), (sb, _, tb, size_b) = (jax_runs[k] for k in SCALES)
    assert size_a == 1 and size_b == 1  # the second scale found the first one's program
    # and ran with its own cube: the pads stop at each cube's faces (x = -edge / 2)
    left = 7  # qpos of the left finger's slide
    for scale, tr in zip(SCALES, (ta, tb)):
        assert abs(tr.approach_qpos[0, left] - (PAD - scale / 2)) < 0.002


@pytest.mark.slow  # Warp's kernels (~85 s unless cached), then ~20 s
def test_warp_agrees_with_c(files):
    if not warp_backend.warp_available():
        pytest.skip("MJX cannot use warp here")
    scene = make_scene(files, SCALES[0])
    # a short hold: 2 checks (MJX-Warp on the CPU steps slowly)
    s = dataclasses.replace(make_schedule(scene, files, SCALES[0]), hold_steps=100)
    eng = engine("warp", batch_size=32)
    eng.check_poses(scene)
    tw = eng.run_poses(scene, s, holds)
    tc = CEngine().run_poses(scene, s, holds)
    vc, vw = verdict(tc, s), verdict(tw, s)
    np.testing.assert_array_equal(vw.passed, vc.passed)
    np.testing.assert_array_equal(vw.diverged, vc.diverged)
    np.testing.assert_array_equal(vw.stop, vc.stop)
    gap, _ = pose_gaps(tc, tw)
    assert gap.max() < WARP_POS_TOL, gap
    # the per-group reference (MJX-Warp) with buffers too small for the pads' 8 contacts: an
    # overflow, reported as diverged (engine "warp" grows its buffers instead: test_warp_engine)
    one = dataclasses.replace(s, **{k: getattr(s, k)[:1] for k in (
        "qpos", "ctrl0", "mocap_pos0", "mocap_quat0", "ctrl", "hand_pos", "hand_quat")},
        force=s.force[:1, :1], hold_steps=50)
    over = WarpEngine(batch_size=1, contacts=2, per_group=True).run_poses(scene, one, holds)
    assert over.diverged.all()


def test_check_refuses_and_cut_at_stop(files, monkeypatch):
    """No compile: check()'s errors, and CEngine's stop rule applied to a full record."""
    assert [engine(n).name for n in ENGINES] == list(ENGINES)  # one class per name
    with pytest.raises(ConfigError, match="impl"):
        engine("cpp")
    with pytest.raises(ConfigError, match="batch_size"):
        engine("jax", batch_size=0)
    scene = make_scene(files, SCALES[0])
    engine("jax").check_poses(scene)
    with pytest.raises(SceneError, match="condim"):
        engine("jax").check_poses(make_scene(
            files, SCALES[0], physics=floating.FcPhysics(condim=1, multiccd=True)))
    monkeypatch.setattr(warp_backend, "warp_available", lambda: False)
    with pytest.raises(BackendError, match="warp"):
        engine("warp").check_poses(make_scene(files, SCALES[1]))
    # one world, two directions, three checks: direction 0 slips at check 1, direction 1 holds
    # but its state is untrusted after check 1 (the object flew off, say)
    ref = np.array([[0, 0, 0, 1, 0, 0, 0.0]])
    checks = np.tile(ref, (1, 2, 3, 1))
    checks[0, 0, 1:, 0] = [0.1, 0.3]
    bad = np.zeros((1, 2, 3), bool)
    bad[0, 0, 2] = True  # after the slip: not a divergence
    bad[0, 1, 2] = True
    cut, diverged = base.cut_at_stop(ref, checks, bad, holds)
    np.testing.assert_array_equal(cut[0, 0, 2], checks[0, 0, 1])  # holds the stop's pose
    np.testing.assert_array_equal(diverged, [[False, True]])
    v = fc.judge(ref, cut, diverged)
    np.testing.assert_array_equal(v.passed, [[False, False]])
    np.testing.assert_array_equal(v.stop, [[1, 2]])
    _, any_bad = base.cut_at_stop(ref, checks, bad, None)
    np.testing.assert_array_equal(any_bad, [[True, True]])
