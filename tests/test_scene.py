"""The scene: MJCF structure, MJX against MuJoCo C, per-world object sizes, input checks.

Every jitted function is compiled once per module (one compile costs ~20 s on a 2-core CPU):
tip-site kinematics, a 240-step rollout taking (qpos0, ctrl) as arguments, and one vmapped
mjx.forward over a batch of object sizes.
"""

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx
from mujoco.mjx._src import collision_driver

from mjxgrasp.model import scene as scene_mod
from mjxgrasp.model.scene import batch_models, load_scene, resting_object_qpos, validate_sizes

# The contract's names, written out here (not imported) so a drift in constants.py is caught.
FINGER_JOINTS = (
    "thumb_yaw thumb_roll thumb_pitch thumb_flexor thumb_dip "
    "index_yaw index_pitch index_flexor index_dip "
    "middle_yaw middle_pitch middle_flexor middle_dip "
    "ring_yaw ring_pitch ring_flexor ring_dip "
    "pinky_yaw pinky_pitch pinky_flexor pinky_dip"
).split()
TIP_SITES = ("thumb_tip", "index_tip", "middle_tip", "ring_tip", "pinky_tip")
FINGERS = ("thumb", "index", "middle", "ring", "pinky")
# DexHand v2 joint limits (shared/ANCHORS.md), rad.
LIMITS = {"yaw": (-0.349, 0.349), "pitch": (0.0, 1.309), "flexor": (0.0, 1.047),
          "dip": (0.0, 1.047)}
THUMB_LIMITS = {"yaw": (-0.524, 0.524), "roll": (-0.349, 0.349), "pitch": (0.0, 1.047),
                "flexor": (0.0, 1.047), "dip": (0.0, 1.047)}

SIZES = np.array([[0.06, 0.158, 0.21], [0.04, 0.10, 0.12], [0.09, 0.2, 0.25]])
T_ROLL = 240  # 1 s at 240 Hz
FK_TOL = 1e-5  # m
STEP_TOL = 1e-4  # qpos after 50 steps
CONTACT_TOL = 1e-5  # m
FIELD_RTOL = 1e-5
LIFT = 0.3  # m: wrist raised clear of every test box, so only object-table contacts exist

GEOM, BODY, JOINT = mujoco.mjtObj.mjOBJ_GEOM, mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_JOINT


@pytest.fixture(scope="module")
def scene():
    return load_scene()


@pytest.fixture(scope="module")
def m(scene):
    return scene.mj_model


def _name(m, kind, i):
    return mujoco.mj_id2name(m, kind, i)


def c_model_at(scene, size, mass):
    """MuJoCo C model compiled from the scene file with the object resized (full extents, m)."""
    spec = mujoco.MjSpec.from_file(str(scene.path))
    g = spec.geom("object")
    g.size = np.asarray(size, np.float64) / 2
    g.mass = float(mass)
    return spec.compile()


def c_rollout(m, qpos0, ctrl, steps):
    d = mujoco.MjData(m)
    d.qpos[:] = qpos0
    d.ctrl[:] = ctrl
    mujoco.mj_forward(m, d)
    out = np.empty((steps, m.nq))
    for i in range(steps):
        mujoco.mj_step(m, d)
        out[i] = d.qpos
    return out


# --------------------------------------------------------------------------- structure


def test_loads_in_c_and_mjx(scene, m):
    assert isinstance(m, mujoco.MjModel)
    assert isinstance(scene.mjx_model, mjx.Model)
    assert scene.mjx_model.nq == m.nq and scene.mjx_model.ngeom == m.ngeom
    assert scene.path.resolve() == scene_mod.default_scene_path().resolve()
    assert scene.path.is_file()


def test_finger_joints_order_and_addresses(scene, m):
    hinge = mujoco.mjtJoint.mjJNT_HINGE
    hinges = [_name(m, JOINT, j) for j in range(m.njnt) if m.jnt_type[j] == hinge]
    assert hinges == FINGER_JOINTS
    ids = [m.joint(n).id for n in FINGER_JOINTS]
    np.testing.assert_array_equal(scene.finger_qpos, m.jnt_qposadr[ids])
    np.testing.assert_array_equal(scene.finger_dof, m.jnt_dofadr[ids])
    # wrist x, y, z slides first, then the 21 finger hinges, then the object's free joint
    np.testing.assert_array_equal(scene.finger_qpos, np.arange(3, 24))
    np.testing.assert_array_equal(scene.wrist_qpos, [0, 1, 2])
    assert scene.object_qpos == 24 and m.nq == 31 and m.nv == 30


def test_joint_limits(scene, m):
    for k, name in enumerate(FINGER_JOINTS):
        finger, kind = name.split("_")
        lo, hi = (THUMB_LIMITS if finger == "thumb" else LIMITS)[kind]
        j = m.joint(name).id
        assert m.jnt_limited[j], name
        np.testing.assert_allclose(m.jnt_range[j], [lo, hi], atol=1e-9, err_msg=name)
        np.testing.assert_allclose([scene.finger_lower[k], scene.finger_upper[k]], [lo, hi],
                                   atol=1e-9, err_msg=name)


def test_one_position_actuator_per_finger_joint(scene, m):
    for k, name in enumerate(FINGER_JOINTS + ["wrist_x", "wrist_y", "wrist_z"]):
        j = m.joint(name).id
        acts = [a for a in range(m.nu) if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
                and m.actuator_trnid[a, 0] == j]
        assert len(acts) == 1, name
        a = acts[0]
        # a position servo: force = kp * (ctrl - q) - kv * qdot
        assert m.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED, name
        assert m.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_AFFINE, name
        kp = m.actuator_gainprm[a, 0]
        assert kp > 0 and m.actuator_biasprm[a, 1] == -kp and m.actuator_biasprm[a, 0] == 0, name
        np.testing.assert_allclose(m.actuator_ctrlrange[a], m.jnt_range[j], err_msg=name)
        if k < 21:
            assert scene.finger_act[k] == a, name
        else:
            assert scene.wrist_act[k - 21] == a, name
    assert m.nu == 24
    for name in ("wrist_x", "wrist_y", "wrist_z"):
        assert m.jnt_type[m.joint(name).id] == mujoco.mjtJoint.mjJNT_SLIDE, name
    np.testing.assert_allclose(m.jnt_axis[m.joint("wrist_z").id], [0, 0, 1])


def test_tip_sites(scene, m):
    for k, (f, s) in enumerate(zip(FINGERS, TIP_SITES)):
        sid = m.site(s).id
        assert scene.tip_site[k] == sid
        assert _name(m, BODY, m.site_bodyid[sid]) == f"{f}_distal", s


def test_object_body_geom_and_free_joint(scene, m):
    b, g = m.body("object").id, m.geom("object").id
    assert scene.object_body == b and scene.object_geom == g
    assert m.geom_bodyid[g] == b and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX
    assert m.body_jntnum[b] == 1
    j = m.body_jntadr[b]
    assert m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE
    np.testing.assert_allclose(2 * m.geom_size[g], [0.060, 0.158, 0.210])
    np.testing.assert_allclose(m.body_mass[b], 0.411)


def test_home_keyframe(scene, m):
    key = m.key("home")
    np.testing.assert_array_equal(scene.home_qpos, key.qpos)
    np.testing.assert_array_equal(scene.home_ctrl, key.ctrl)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, key.id)
    mujoco.mj_forward(m, d)
    # object resting on the table: bottom face at z = 0, upright
    g = m.geom("object").id
    np.testing.assert_allclose(d.geom_xpos[g][2] - m.geom_size[g][2], 0, atol=1e-9)
    np.testing.assert_allclose(d.qpos[27:31], [1, 0, 0, 0])
    # hand open above the object: no hand contact; every hand geom is above the table
    pairs = {tuple(sorted((_name(m, GEOM, c.geom1), _name(m, GEOM, c.geom2))))
             for c in d.contact[:d.ncon]}
    assert pairs <= {("object", "table")}, pairs
    hand = scene.geom_finger >= 0
    assert np.all(d.geom_xpos[hand, 2] > 0.1)
    # fingers point down (the palm is inverted), ctrl holds the keyframe pose
    assert np.all(d.site_xpos[scene.tip_site, 2] < d.xpos[m.body("palm").id, 2])
    np.testing.assert_allclose(scene.home_ctrl[scene.finger_act], scene.home_fingers)
    np.testing.assert_allclose(scene.home_ctrl[scene.wrist_act], scene.home_qpos[scene.wrist_qpos])


def test_collision_geoms_on_every_phalanx_and_palm(scene, m):
    bodies = ["palm"] + [f"{f}_{p}" for f in FINGERS for p in ("proximal", "middle", "distal")]
    for name in bodies:
        b = m.body(name).id
        geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == b
                 and (m.geom_contype[g] or m.geom_conaffinity[g])]
        assert geoms, f"{name} has no collision geom"
        assert all(scene.geom_finger[g] >= 0 for g in geoms), name


def _hand_geoms(m):
    return {g for g in range(m.ngeom) if _name(m, GEOM, g) not in ("table", "object")}


def test_collision_pairs_mjx(m):
    """MJX's compile-time pair list: every hand geom with the object, the object with the table."""
    gid = {n: m.geom(n).id for n in ("table", "object")}
    pairs = {tuple(sorted(p[:2])) for p in collision_driver.geom_pairs(m)}
    hand = _hand_geoms(m)
    expected = {tuple(sorted((g, gid["object"]))) for g in hand} | {
        tuple(sorted((gid["table"], gid["object"])))}
    assert pairs == expected


def test_collision_filter_bits(m):
    """contype/conaffinity alone (MuJoCo's rule) allow only hand-object and object-table."""
    hand = _hand_geoms(m)
    obj, table = m.geom("object").id, m.geom("table").id

    def can(a, b):
        return bool((m.geom_contype[a] & m.geom_conaffinity[b])
                    or (m.geom_contype[b] & m.geom_conaffinity[a]))

    assert can(obj, table)
    for g in hand:
        assert can(g, obj), _name(m, GEOM, g)
        assert not can(g, table), _name(m, GEOM, g)
        for h in hand:
            assert g == h or not can(g, h), (_name(m, GEOM, g), _name(m, GEOM, h))
    assert m.npair == 0 and m.nexclude == 0


# --------------------------------------------------------------------------- MJX vs C


def test_fk_tip_sites_match_c(scene, m):
    rng = np.random.default_rng(0)
    n = 16
    qpos = np.tile(scene.home_qpos, (n, 1))
    qpos[:, scene.finger_qpos] = rng.uniform(scene.finger_lower, scene.finger_upper, (n, 21))
    wlo, whi = m.jnt_range[[m.joint(w).id for w in ("wrist_x", "wrist_y", "wrist_z")]].T
    qpos[:, scene.wrist_qpos] = rng.uniform(wlo, whi, (n, 3))
    mx, tips = scene.mjx_model, scene.tip_site

    @jax.jit
    @jax.vmap
    def fk(q):
        return mjx.kinematics(mx, mjx.make_data(mx).replace(qpos=q)).site_xpos[tips]

    got = np.asarray(fk(jnp.asarray(qpos, jnp.float32)))
    d = mujoco.MjData(m)
    want = np.empty_like(got, dtype=np.float64)
    for i in range(n):
        d.qpos[:] = qpos[i]
        mujoco.mj_kinematics(m, d)
        want[i] = d.site_xpos[tips]
    err = np.abs(got - want).max()
    print(f"FK tip-site max error MJX vs C: {err:.3g} m")
    assert err <= FK_TOL


@pytest.fixture(scope="module")
def mjx_rollout(scene):
    """jit: (qpos0 (nq,), ctrl (nu,)) -> qpos after each of T_ROLL mjx.step calls (T_ROLL, nq)."""
    mx = scene.mjx_model

    @jax.jit
    def roll(qpos0, ctrl):
        d = mjx.forward(mx, mjx.make_data(mx).replace(qpos=qpos0, ctrl=ctrl))

        def step(d, _):
            d = mjx.step(mx, d)
            return d, d.qpos

        return jax.lax.scan(step, d, None, length=T_ROLL)[1]

    return lambda q, c: np.asarray(roll(jnp.asarray(q, jnp.float32), jnp.asarray(c, jnp.float32)))


@pytest.fixture(scope="module")
def home_rollouts(scene, m, mjx_rollout):
    return (mjx_rollout(scene.home_qpos, scene.home_ctrl),
            c_rollout(m, scene.home_qpos, scene.home_ctrl, T_ROLL))


@pytest.mark.slow  # a 50-step MJX scan compiles (the crosscheck tests compare MJX with C on recorded rollouts)
def test_50_steps_match_c(home_rollouts):
    q_mjx, q_c = home_rollouts
    err = np.abs(q_mjx[49] - q_c[49]).max()
    print(f"50-step qpos max error MJX vs C: {err:.3g}")
    assert np.all(np.isfinite(q_mjx))
    assert err <= STEP_TOL


@pytest.mark.slow  # the 50-step MJX scan's compile (test_50_steps_match_c)
def test_object_at_rest_drifts_less_than_1mm(scene, home_rollouts):
    a = scene.object_qpos
    for name, q in zip(("mjx", "c"), home_rollouts):
        drift = np.linalg.norm(q[:, a:a + 3] - scene.home_qpos[a:a + 3], axis=1).max()
        assert drift < 1e-3, (name, drift)
        # and it stays upright: rotation angle under 1 mrad
        w = np.clip(np.abs(q[:, a + 3]), 0, 1)
        assert np.all(2 * np.arccos(w) < 1e-3), name
        # the hand holds its pose (position servos + gravity compensation)
        np.testing.assert_allclose(q[-1, :24], scene.home_qpos[:24], atol=1e-4, err_msg=name)


@pytest.mark.slow  # the 50-step MJX scan's compile (test_50_steps_match_c)
def test_finger_reaches_commanded_angle(scene, m, mjx_rollout):
    """index_pitch commanded from 0 to 0.8 rad is within 0.05 rad by 0.3 s (hand raised so the
    finger curls freely: at `home` it would touch the top of the box)."""
    k = FINGER_JOINTS.index("index_pitch")
    target, by = 0.8, int(round(0.3 / m.opt.timestep))  # 72 steps
    qpos0, ctrl = scene.home_qpos.copy(), scene.home_ctrl.copy()
    qpos0[scene.wrist_qpos[2]] += LIFT
    ctrl[scene.wrist_act[2]] += LIFT
    ctrl[scene.finger_act[k]] = target
    adr = scene.finger_qpos[k]
    for name, q in (("c", c_rollout(m, qpos0, ctrl, T_ROLL)), ("mjx", mjx_rollout(qpos0, ctrl))):
        err = np.abs(q[:, adr] - target)
        assert err[by - 1] < 0.05, (name, q[by - 1, adr])
        assert err[-1] < 1e-3, (name, q[-1, adr])
        # no overshoot past the target by more than a little (near-critical damping)
        assert q[:, adr].max() < target + 0.02, name
        # the other fingers stay put
        others = np.delete(scene.finger_qpos, k)
        np.testing.assert_allclose(q[-1, others], qpos0[others], atol=1e-3, err_msg=name)


# --------------------------------------------------------------------------- per-world sizes


@pytest.fixture(scope="module")
def batched(scene):
    """One vmapped mjx.forward over worlds of SIZES, twice: resting exactly on the table, then
    sunk 0.2 mm into it. The wrist is raised so only object-table contacts exist."""
    sizes = np.concatenate([SIZES, SIZES])
    sink = np.repeat([0.0, 2e-4], len(SIZES))
    model, in_axes = batch_models(scene, sizes)
    qbase = scene.home_qpos.copy()
    qbase[scene.wrist_qpos[2]] += LIFT
    a = scene.object_qpos

    def f(mw, qpos):
        d = mjx.make_data(mw).replace(qpos=qpos, ctrl=jnp.asarray(scene.home_ctrl, qpos.dtype))
        d = mjx.forward(mw, d)
        c = d._impl.contact
        return dict(dist=c.dist, pos=c.pos, geom=c.geom, normal=c.frame[:, 0],
                    geom_xpos=d.geom_xpos[scene.object_geom])

    qpos = np.tile(qbase, (len(sizes), 1))
    for i, s in enumerate(sizes):
        qpos[i, a:a + 7] = np.asarray(resting_object_qpos(jnp.asarray(s)))
        qpos[i, a + 2] -= sink[i]
    out = jax.jit(jax.vmap(f, in_axes=(in_axes, 0)))(model, jnp.asarray(qpos, jnp.float32))
    return dict(sizes=sizes, sink=sink, model=model, in_axes=in_axes, qpos=qpos,
                out=jax.tree_util.tree_map(np.asarray, out))


def _c_contacts(scene, size, qpos):
    mc = c_model_at(scene, size, scene.nominal_mass)
    d = mujoco.MjData(mc)
    d.qpos[:] = qpos
    d.ctrl[:] = scene.home_ctrl
    mujoco.mj_forward(mc, d)
    return [(tuple(sorted((c.geom1, c.geom2))), c.dist, c.pos.copy(), c.frame[:3].copy())
            for c in d.contact[:d.ncon]]


def _sorted(pos):
    pos = np.asarray(pos).reshape(-1, 3)
    return pos[np.lexsort(pos.T[::-1])]


def _mjx_active(batched, i, scene):
    out = batched["out"]
    pair = np.sort(out["geom"][i], axis=1)
    active = out["dist"][i] <= 0
    assert np.all(pair[active] == sorted((scene.table_geom, scene.object_geom))), pair[active]
    return out["dist"][i][active], out["pos"][i][active], out["normal"][i][active]


def test_batch_in_axes(batched):
    model, in_axes = batched["model"], batched["in_axes"]
    assert in_axes.geom_size == 0 and in_axes.body_mass == 0 and in_axes.geom_aabb == 0
    assert in_axes.opt is None or all(x is None for x in jax.tree_util.tree_leaves(in_axes.opt))
    assert model.geom_size.shape == (6, model.ngeom, 3)
    for f in scene_mod.BATCHED_FIELDS:
        assert getattr(in_axes, f) == 0, f
        assert getattr(model, f).shape[0] == 6, f


def test_batch_each_world_has_its_own_box(scene, batched):
    g = scene.object_geom
    half = batched["model"].geom_size[:, g]
    np.testing.assert_allclose(half, batched["sizes"] / 2, rtol=1e-6)
    # box centre at half its height (minus the sink), in every world
    np.testing.assert_allclose(batched["out"]["geom_xpos"][:, 2],
                               batched["sizes"][:, 2] / 2 - batched["sink"], atol=1e-6)


def test_batch_resting_boxes_touch_the_table(scene, batched):
    """At the resting qpos the object-table contact distance is ~0 in every world. MJX's
    plane-box collider keeps only corners with support > 0 (strictly penetrating), so at exact
    touching it may report fewer of the four corners than MuJoCo C; each one it reports is one
    of C's corners."""
    for i in range(len(SIZES)):
        dist, pos, normal = _mjx_active(batched, i, scene)
        assert 1 <= len(dist) <= 4, i
        assert np.all(np.abs(dist) < 1e-4), (i, dist)
        np.testing.assert_allclose(normal, np.tile([0, 0, 1.0], (len(dist), 1)), atol=1e-6)
        c = _c_contacts(scene, SIZES[i], batched["qpos"][i])
        assert len(c) == 4 and all(p == (scene.table_geom, scene.object_geom) for p, *_ in c)
        assert all(abs(dd) < 1e-6 for _, dd, *_ in c)  # resting z in float32
        c_pos = np.array([p for _, _, p, _ in c])
        for p in pos:
            assert np.min(np.abs(c_pos - p).max(axis=1)) <= CONTACT_TOL, (i, p, c_pos)
        # the corners of this world's box, not the nominal one
        np.testing.assert_allclose(np.abs(c_pos[:, :2]), np.tile(SIZES[i, :2] / 2, (4, 1)),
                                   atol=1e-9)


def test_batch_sunk_boxes_match_c_contacts(scene, batched):
    """0.2 mm into the table every corner penetrates: MJX and C give the same four contacts."""
    n = len(SIZES)
    for i in range(n, 2 * n):
        dist, pos, normal = _mjx_active(batched, i, scene)
        c = _c_contacts(scene, batched["sizes"][i], batched["qpos"][i])
        assert len(dist) == len(c) == 4, (i, len(dist), len(c))
        c_dist = np.array([dd for _, dd, *_ in c])
        c_pos = np.array([p for _, _, p, _ in c])
        np.testing.assert_allclose(dist, -2e-4 * np.ones(4), atol=CONTACT_TOL)
        np.testing.assert_allclose(c_dist, -2e-4 * np.ones(4), atol=CONTACT_TOL)
        np.testing.assert_allclose(_sorted(pos), _sorted(c_pos), atol=CONTACT_TOL,
                                   err_msg=f"world {i}")
        np.testing.assert_allclose(normal, np.array([f for *_, f in c]), atol=1e-6)


OBJECT_FIELDS = {  # field -> index kind
    "body_mass": "body", "body_inertia": "body", "body_invweight0": "body",
    "body_ipos": "body", "body_iquat": "body",
    "geom_size": "geom", "geom_rbound": "geom", "geom_aabb": "geom",
    "dof_invweight0": "dof",
}


@pytest.mark.parametrize("policy", ["fixed", "density"])
def test_batch_fields_match_c_compiled(scene, policy):
    model, _ = batch_models(scene, SIZES, policy=policy)
    b, g, v = scene.object_body, scene.object_geom, scene.object_dof
    idx = {"body": b, "geom": g, "dof": slice(v, v + 6)}
    for i, s in enumerate(SIZES):
        mass = float(model.body_mass[i, b])
        if policy == "fixed":
            assert mass == pytest.approx(scene.nominal_mass, rel=1e-6)
        mc = c_model_at(scene, s, mass)
        for field, kind in OBJECT_FIELDS.items():
            got = np.asarray(getattr(model, field))
            got = got[i] if field in scene_mod.BATCHED_FIELDS else got
            np.testing.assert_allclose(got[idx[kind]], getattr(mc, field)[idx[kind]],
                                       rtol=FIELD_RTOL, atol=1e-9, err_msg=f"{field} world {i}")
        np.testing.assert_allclose(model.body_subtreemass[i], mc.body_subtreemass,
                                   rtol=FIELD_RTOL, err_msg=f"body_subtreemass world {i}")


# Fields of the MJX model that depend on the object's size or mass but that MJX's physics does
# not read: model statistics (visualisation, and the C solver's scaling), the diagonal of M at
# qpos0, and camera/light tracking offsets (the scene's camera and light are fixed).
UNUSED_BY_MJX = ("stat", "dof_M0", "cam_poscom0", "light_poscom0")


def test_batch_world_equals_put_model_of_c_compiled(scene):
    """Every field of each batched world equals mjx.put_model of the C model at that size."""
    model, in_axes = batch_models(scene, SIZES, policy="density")
    axes = dict(jax.tree_util.tree_leaves_with_path(in_axes, is_leaf=lambda x: x is None))
    for i, s in enumerate(SIZES):
        ref = mjx.put_model(c_model_at(scene, s, float(model.body_mass[i, scene.object_body])))
        got = dict(jax.tree_util.tree_leaves_with_path(model))
        for path, want in jax.tree_util.tree_leaves_with_path(ref):
            key = jax.tree_util.keystr(path)
            if any(key.startswith("." + u) for u in UNUSED_BY_MJX):
                continue
            have = np.asarray(got[path])
            have = have[i] if axes.get(path) == 0 else have
            want = np.asarray(want)
            if want.dtype.kind in "fc":
                np.testing.assert_allclose(have, want, rtol=FIELD_RTOL, atol=1e-7, err_msg=key)
            else:
                np.testing.assert_array_equal(have, want, err_msg=key)


def test_density_policy_scales_mass_with_volume(scene):
    model, _ = batch_models(scene, SIZES, mass=0.5, policy="density")
    vol = np.prod(SIZES, axis=1)
    mass = np.asarray(model.body_mass[:, scene.object_body])
    np.testing.assert_allclose(mass, 0.5 * vol / np.prod(scene.nominal_size), rtol=1e-6)
    assert mass[1] < mass[0] < mass[2]
    fixed, _ = batch_models(scene, SIZES, mass=0.5)
    np.testing.assert_allclose(fixed.body_mass[:, scene.object_body], 0.5, rtol=1e-6)


# --------------------------------------------------------------------------- bad input


def test_load_scene_wrong_path(tmp_path):
    with pytest.raises(ValueError, match="path"):
        load_scene(tmp_path / "no_such_scene.xml")
    with pytest.raises(ValueError):
        load_scene(tmp_path)  # a folder, not a file


def test_load_scene_missing_names(tmp_path):
    xml = tmp_path / "bare.xml"
    xml.write_text('<mujoco><worldbody><geom name="table" type="plane" size="1 1 1"/>'
                   "</worldbody></mujoco>")
    with pytest.raises(ValueError, match="thumb_yaw"):
        load_scene(xml)


def test_load_scene_explicit_default_path(scene):
    s = load_scene(str(scene_mod.default_scene_path()))
    assert dataclasses.is_dataclass(s)
    np.testing.assert_array_equal(s.home_qpos, scene.home_qpos)
    np.testing.assert_array_equal(s.finger_qpos, scene.finger_qpos)


@pytest.mark.parametrize("bad", [
    [0.06, 0.158, 0.21],  # (3,), not (B, 3)
    [[0.06, 0.158]],  # (1, 2)
    np.zeros((0, 3)),  # B = 0
    [[[0.06, 0.158, 0.21]]],  # (1, 1, 3)
    [[np.nan, 0.1, 0.1]],
    [[np.inf, 0.1, 0.1]],
    [[0.0, 0.1, 0.1]],
    [[-0.05, 0.1, 0.1]],
    [[0.31, 0.1, 0.1]],
    [[0.1, 0.1, 0.009]],
    [["a", "b", "c"]],
])
def test_validate_sizes_rejects(bad):
    with pytest.raises(ValueError, match="object_size"):
        validate_sizes(bad)


def test_validate_sizes_accepts():
    s = validate_sizes([[0.01, 0.30, 0.21], [0.06, 0.158, 0.21]])
    assert s.dtype == np.float64 and s.shape == (2, 3)
    assert validate_sizes(np.array([[0.05, 0.05, 0.05]], np.float32)).shape == (1, 3)
