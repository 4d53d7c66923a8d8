"""Object shapes (objects.py): MJX's per-world object against MuJoCo C's compile of the same
shape, parameters, size checks, and the planner's contact targets on round surfaces."""

import jax.numpy as jnp
import numpy as np
import pytest

import mjxgrasp as mg
from mjxgrasp.model.c_model import c_model
from mjxgrasp.replay.crosscheck import crosscheck
from mjxgrasp.errors import InputError
from mjxgrasp.model.objects import NOMINAL, SHAPES
from mjxgrasp.grasp.planner import surface_x
from mjxgrasp.model.scene import batch_models, object_mass, validate_sizes

SIZES = {"box": [[0.05, 0.12, 0.18], [0.08, 0.2, 0.1]],
         "cylinder": [[0.05, 0.05, 0.18], [0.08, 0.08, 0.1]],
         "sphere": [[0.05, 0.05, 0.05], [0.09, 0.09, 0.09]],
         "capsule": [[0.05, 0.05, 0.18], [0.08, 0.08, 0.1]]}
FIELDS = ("geom_size", "geom_rbound", "geom_aabb", "body_mass", "body_subtreemass",
          "body_inertia", "body_invweight0", "dof_invweight0")


@pytest.fixture(scope="module", params=list(SHAPES))
def shaped(request):
    return mg.load_scene(object=request.param)


def test_scene_of_each_shape(shaped):
    kind = shaped.object_shape
    assert shaped.mj_model.geom_type[shaped.object_geom] == SHAPES[kind].geom_type
    np.testing.assert_allclose(shaped.nominal_size, NOMINAL[kind], rtol=1e-12)
    assert mg.load_scene(object=kind) is shaped  # cached per file and shape
    # MJX-JAX has no cylinder-box collision (the palm): its physics needs impl="warp"
    assert shaped.jax_contacts == (kind != "cylinder")
    if kind == "cylinder":
        with pytest.raises(mg.errors.BackendError, match="impl='warp'"):
            mg.evaluate_grasp(shaped, [NOMINAL[kind]], [0], mg.GraspConfig(impl="jax"))


@pytest.mark.parametrize("policy", ["fixed", "density"])
def test_per_world_object_matches_mujoco_c(shaped, policy):
    """Mass, inertia and every derived field of each world's object, as batch_models writes
    them into the MJX model, against MuJoCo C compiling that shape at that size (1e-6)."""
    size = np.array(SIZES[shaped.object_shape])
    m, _ = batch_models(shaped, jnp.asarray(size, jnp.float32), 0.5, policy)
    for i, s in enumerate(size):
        vol = SHAPES[shaped.object_shape].volume
        mass = 0.5 if policy == "fixed" else 0.5 * vol(s) / vol(shaped.nominal_size)
        c = c_model(shaped, s, mass, 1.0)  # MuJoCo C (mjx.put_model refuses a cylinder)
        for f in FIELDS:
            np.testing.assert_allclose(np.asarray(getattr(m, f))[i], np.asarray(getattr(c, f)),
                                       rtol=1e-6, atol=1e-9, err_msg=f"{shaped.object_shape} {f}")
        got = float(object_mass(jnp.asarray(s, jnp.float32), 0.5, policy, shaped.nominal_size,
                                shaped.shape))
        assert got == pytest.approx(mass, rel=1e-6)


def test_parameters_and_extents_round_trip():
    cyl, sph, cap = SHAPES["cylinder"], SHAPES["sphere"], SHAPES["capsule"]
    np.testing.assert_allclose(cyl.extents(radius=[0.03, 0.04], height=0.1),
                               [[0.06, 0.06, 0.1], [0.08, 0.08, 0.1]])
    np.testing.assert_allclose(sph.extents(radius=0.035), [0.07] * 3)
    v = cap.values(cap.extents(radius=0.02, height=0.15))
    assert v["radius"] == pytest.approx(0.02) and v["height"] == pytest.approx(0.15)
    with pytest.raises(InputError, match="radius"):
        cyl.extents(radius=0.03)


@pytest.mark.parametrize("kind, size, match", [
    ("cylinder", [0.06, 0.07, 0.1], "x and y extents"),
    ("sphere", [0.06, 0.06, 0.07], "three extents"),
    ("capsule", [0.06, 0.06, 0.05], "at least"),
])
def test_a_size_the_shape_cannot_have_is_refused(kind, size, match):
    with pytest.raises(InputError, match=match):
        validate_sizes([size], shape=SHAPES[kind])
    validate_sizes([[0.06, 0.07, 0.1]])  # any box


def test_contact_targets_sit_a_pad_radius_off_the_surface(shaped):
    """planner.surface_x: a pad centre at (+-x, y, z) touches the surface (distance to it =
    pad radius, computed here from the shape's definition), for every shape."""
    kind = shaped.object_shape
    e = np.array(SIZES[kind][0])
    r, h, pad = e[0] / 2, e[2], 0.01
    y = np.array([-0.02, 0.0, 0.015])
    z = np.array([0.02, h / 2, h - 0.01])
    x = np.asarray(surface_x(shaped, jnp.asarray(e), jnp.asarray(y), jnp.asarray(z), pad, 1.0))
    x_minus = surface_x(shaped, jnp.asarray(e), jnp.asarray(y), jnp.asarray(z), pad, -1.0)
    np.testing.assert_array_equal(np.asarray(x_minus), -x)  # symmetric shapes
    if kind == "box":
        dist = x - e[0] / 2
    elif kind == "cylinder":
        dist = np.hypot(x, y) - r
    elif kind == "sphere":
        dist = np.linalg.norm(np.stack([x, y, z - h / 2]), axis=0) - r
    else:  # the segment between the caps' centres
        zc = np.clip(z, r, h - r)
        dist = np.linalg.norm(np.stack([x, y, z - zc]), axis=0) - r
    np.testing.assert_allclose(dist, pad, atol=1e-6)


def _crosschecked(kind, sizes, impl):
    """The opposition grasp on shape or mesh `kind` at sizes (B, 3), seeds 0..B-1, in MJX and
    replayed in MuJoCo C (crosscheck: the recording is the evaluation's own compiled program)."""
    scene = mg.load_scene(object=kind)
    cfg = mg.GraspConfig(grasp_strategy="opposition", force_test=False, impl=impl)
    return crosscheck(scene, np.asarray(sizes), np.arange(len(sizes)), cfg)


@pytest.mark.slow  # a compile of its own (the shape is part of the scene): 2-3 min on 2 cores
@pytest.mark.parametrize("kind", ["sphere", "capsule"])
def test_round_objects_are_held_and_too_wide_ones_fail_as_ik(kind):
    """Per-world sizes of one shape in one call: the sizes the hand spans are lifted and held,
    in MJX and in MuJoCo C replaying them, along the same path; one far wider than the thumb
    can reach fails as "ik", as a box does."""
    s = SHAPES[kind]
    if kind == "sphere":
        sizes = s.extents(radius=np.array([0.03, 0.04, 0.14]))
    else:
        sizes = s.extents(radius=np.array([0.025, 0.033, 0.14]), height=np.array([0.12, 0.16, 0.29]))
    r = _crosschecked(kind, sizes, "jax")
    ok, cause = r.mjx["success"], np.array(mg.FAILURE_CAUSES)[r.mjx["failure"]]
    assert ok[:2].all() and r.mjx["contact_count"][:2].min() >= 4, cause
    assert not ok[2] and cause[2] == "ik"
    assert r.agreement == 1.0, r.summary()
    assert r.deviation[:2].max() < 0.005, r.deviation


@pytest.mark.slow  # MuJoCo Warp's rollout compile on the CPU: minutes
def test_a_cylinder_runs_under_warp():
    pytest.importorskip("warp")
    from mjxgrasp.sim import warp_backend as wb

    if not wb.warp_available():
        pytest.skip("MJX cannot use warp here")
    r = _crosschecked("cylinder", SHAPES["cylinder"].extents(radius=np.array([0.025, 0.033]),
                                                             height=0.12), "warp")
    assert r.mjx["success"].all(), r.mjx["failure"]
    assert r.agreement == 1.0, r.summary()


# ----------------------------------------------------------------------------- convex meshes
from mjxgrasp.model.objects import MESHES  # noqa: E402


@pytest.fixture(scope="module", params=list(MESHES))
def meshed(request):
    return mg.load_scene(object=request.param)


def test_mesh_scene_matches_mujoco_c_and_has_one_size(meshed):
    """A shipped hull: its bounding box centred on the body, every derived field at another
    mass as MuJoCo C compiles it (1e-6), and one size per scene."""
    mesh = meshed.object_mesh
    assert meshed.object_shape == "mesh" and meshed.jax_contacts
    v = mesh.vertices
    np.testing.assert_allclose(v.max(axis=0) + v.min(axis=0), 0, atol=1e-9)
    np.testing.assert_allclose(meshed.nominal_size, v.max(axis=0) - v.min(axis=0))
    size = np.tile(meshed.nominal_size, (2, 1))
    m, _ = batch_models(meshed, jnp.asarray(size, jnp.float32), 0.7, "density")
    c = c_model(meshed, meshed.nominal_size, 0.7, 1.0)
    for f in FIELDS:
        np.testing.assert_allclose(np.asarray(getattr(m, f))[1], np.asarray(getattr(c, f)),
                                   rtol=1e-6, atol=1e-9, err_msg=f"{mesh.name} {f}")
    with pytest.raises(InputError, match="one size per scene"):
        validate_sizes(size * [1.1, 1, 1], shape=meshed.shape)


def test_a_mesh_file_loads_scaled(tmp_path):
    """A user's .obj (written here from the drill handle's hull) through MuJoCo's own mesh
    loading, at scale 1.5: 1.5 times the shipped hull's extents, inertia at the same mass
    1.5^2 times."""
    from scipy.spatial import ConvexHull

    v = MESHES["drill_handle"]()
    faces = ConvexHull(v).simplices
    path = tmp_path / "handle.obj"
    path.write_text("".join(f"v {a} {b} {c}\n" for a, b, c in v)
                    + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in faces))
    user = mg.load_scene(object=str(path), scale=1.5)
    shipped = mg.load_scene(object="drill_handle")
    assert user.object_mesh.name == "handle"
    np.testing.assert_allclose(user.nominal_size, 1.5 * shipped.nominal_size, rtol=1e-6)
    b = user.object_body
    np.testing.assert_allclose(user.mj_model.body_inertia[b],
                               1.5**2 * shipped.mj_model.body_inertia[b], rtol=1e-5)
    with pytest.raises(InputError, match="mesh file"):
        mg.load_scene(object=str(tmp_path / "none.obj"))
    with pytest.raises(InputError, match="scale"):
        mg.load_scene(object="mug", scale=0.0)


def test_mesh_contact_targets_sit_a_pad_radius_off_the_hull(meshed):
    e = meshed.nominal_size
    planes = meshed.object_mesh.planes
    y, z, pad = np.array([-0.01, 0.0, 0.012]), np.array([0.03, e[2] / 2, e[2] - 0.03]), 0.009
    for side in (1.0, -1.0):
        x = np.asarray(surface_x(meshed, jnp.asarray(e), jnp.asarray(y), jnp.asarray(z), pad, side))
        assert np.all(np.sign(x) == side)
        p = np.stack([x, y, z - e[2] / 2], axis=1)  # the body frame: centre at half height
        np.testing.assert_allclose((p @ planes[:, :3].T + planes[:, 3]).max(axis=1), pad,
                                   atol=1e-6)


@pytest.mark.slow  # a compile of its own per mesh: 2-3 min each on 2 cores
@pytest.mark.parametrize("kind", ["drill_handle", "mug"])
def test_shipped_meshes_are_held_in_both_engines(kind):
    """A shipped hull, four seeds at its one size: lifted and held in MJX and in MuJoCo C
    replaying the rollouts, the object's paths within 2 cm of each other (float32 MJX rounds
    otherwise on other CPUs: the drill handle's paths part by 15.4 mm on an AVX-512 EPYC, the
    same with the code before 2026-12-24, and by less than 10 mm on one without AVX-512; the
    verdicts agree on both). (The bottle, grasped at its neck, is not here: MJX drops it and C
    holds it, docs/results.md's object shapes.)"""
    scene = mg.load_scene(object=kind)
    r = _crosschecked(kind, np.tile(scene.nominal_size, (4, 1)), "jax")
    assert r.mjx["success"].all(), r.mjx["failure"]
    assert r.agreement == 1.0, r.summary()
    assert r.deviation.max() < 0.02, r.deviation
