"""Fingertip IK: per-finger kinematics and Jacobians against mj_kinematics / mj_jacSite, success
on reachable targets, honest residuals (recomputed with MuJoCo C kinematics), unreachable
targets, batching, input checks.

solve_ik is compiled twice per module (one batch of N_REACH + extra problems, and B = 1).
"""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from mjxgrasp.config import GraspConfig
from mjxgrasp.hands.dexhand import DEXHAND, FINGER_JOINTS, FINGERS, TIP_SITES
from mjxgrasp.grasp.finger_kinematics import read_chains, tip_kinematics
from mjxgrasp.grasp import ik
from mjxgrasp.grasp.ik import IKResult, fingertip_fn, solve_ik
from mjxgrasp.model.scene import load_scene

N_REACH = 200  # random reachable problems
SUCCESS_TOL = 1e-4  # m
JAC_TOL = 1e-6  # m/rad
FK_TOL = 2e-6  # m and m/rad, float32 per-finger kinematics vs MuJoCo C float64
RESIDUAL_ATOL = 2e-7  # m, MJX float32 kinematics vs MuJoCo C float64
N_SPECIAL = 4  # home targets, 0.5 m away, inside the palm, scattered far
N_AT_LIMITS = 16  # reachable, with about half of the joints at a limit
N_EXTRA = N_SPECIAL + N_AT_LIMITS


@pytest.fixture(scope="module")
def scene():
    return load_scene()


def c_tips(scene, q):
    """MuJoCo C tip positions (..., 5, 3) at finger angles q (..., 21), other joints at home."""
    m = scene.mj_model
    d = mujoco.MjData(m)
    q = np.asarray(q, np.float64)
    out = np.empty(q.shape[:-1] + (5, 3))
    for idx in np.ndindex(q.shape[:-1]):
        d.qpos[:] = scene.home_qpos
        d.qpos[scene.finger_qpos] = q[idx]
        mujoco.mj_kinematics(m, d)
        out[idx] = d.site_xpos[scene.tip_site]
    return out


def random_q(scene, rng, n):
    return rng.uniform(scene.finger_lower, scene.finger_upper, (n, 21))


@pytest.fixture(scope="module")
def problems(scene):
    rng = np.random.default_rng(12345)
    q_true = random_q(scene, rng, N_REACH)
    targets = c_tips(scene, q_true)
    home = c_tips(scene, scene.home_fingers)
    m = scene.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = scene.home_qpos
    mujoco.mj_kinematics(m, d)
    palm = d.geom_xpos[m.geom("palm").id]
    extra = np.stack([
        home,  # solved at the start: 0 iterations
        home + np.array([0.5, 0.0, 0.0]),  # 0.5 m away
        np.tile(palm, (5, 1)),  # every tip inside the palm box
        home + rng.normal(0, 0.2, (5, 3)),  # scattered, mostly far
    ])
    assert len(extra) == N_SPECIAL
    q_lim = random_q(scene, rng, N_AT_LIMITS)
    snap = rng.random(q_lim.shape) < 0.5
    q_lim = np.where(snap, np.where(rng.random(q_lim.shape) < 0.5, scene.finger_lower,
                                    scene.finger_upper), q_lim)
    all_targets = np.concatenate([targets, extra, c_tips(scene, q_lim)])
    res = jax.tree_util.tree_map(np.asarray, solve_ik(scene, all_targets))
    return dict(q_true=q_true, targets=all_targets, res=res)


def _at_limits(res):
    return jax.tree_util.tree_map(lambda x: x[N_REACH + N_SPECIAL:], res)


def _reach(res):
    return jax.tree_util.tree_map(lambda x: x[:N_REACH], res)


def test_result_type_and_shapes(problems):
    res = problems["res"]
    assert isinstance(res, IKResult)
    b = N_REACH + N_EXTRA
    assert res.q.shape == (b, 21) and res.residual.shape == (b,)
    assert res.iterations.shape == (b,) and res.converged.shape == (b,)
    assert res.tip_error.shape == (b, 5)
    assert res.converged.dtype == bool and np.issubdtype(res.iterations.dtype, np.integer)


@pytest.mark.slow  # a compile of its own (the Jacobian against mj_jacSite)
def test_jacobian_matches_mj_jacsite(scene):
    m, mx = scene.mj_model, scene.mjx_model
    rng = np.random.default_rng(7)
    qs = random_q(scene, rng, 8)
    f = fingertip_fn(scene, mx, jnp.asarray(scene.home_qpos, jnp.float32))
    jac = jax.jit(jax.vmap(jax.jacfwd(f)))(jnp.asarray(qs, jnp.float32))
    jac = np.asarray(jac)  # (8, 5, 3, 21)
    d = mujoco.MjData(m)
    jacp = np.zeros((3, m.nv))
    worst = 0.0
    for i, q in enumerate(qs):
        d.qpos[:] = scene.home_qpos
        d.qpos[scene.finger_qpos] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        for k, s in enumerate(scene.tip_site):
            mujoco.mj_jacSite(m, d, jacp, None, s)
            want = jacp[:, scene.finger_dof]
            worst = max(worst, np.abs(jac[i, k] - want).max())
            np.testing.assert_allclose(jac[i, k], want, atol=JAC_TOL, err_msg=f"tip {k} q {i}")
            # each tip depends only on its own finger's joints
            other = np.ones(21, bool)
            other[DEXHAND.slices[k]] = False
            assert np.all(jac[i, k][:, other] == 0)
    print(f"Jacobian max error vs mj_jacSite: {worst:.3g}")


def test_finger_kinematics_match_mujoco_c(scene):
    """Tip positions vs mj_kinematics and per-finger Jacobians vs mj_jacSite, at random angles
    within the limits (and some on them) with the wrist away from home."""
    m = scene.mj_model
    rng = np.random.default_rng(11)
    qs = random_q(scene, rng, 32)
    qs[:4] = np.where(rng.random((4, 21)) < 0.5, scene.finger_lower, scene.finger_upper)
    base = scene.home_qpos.copy()
    base[scene.wrist_qpos] = [0.07, -0.04, 0.35]
    fn = jax.jit(jax.vmap(lambda q: tip_kinematics(scene, jnp.asarray(base, jnp.float32), q)))
    p, jac = map(np.asarray, fn(jnp.asarray(qs, jnp.float32)))  # (32, 5, 3), (32, 5, 3, 21)
    d = mujoco.MjData(m)
    jacp = np.zeros((3, m.nv))
    worst_p = worst_j = 0.0
    for i, q in enumerate(qs):
        d.qpos[:] = base
        d.qpos[scene.finger_qpos] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        np.testing.assert_allclose(p[i], d.site_xpos[scene.tip_site], atol=FK_TOL, rtol=0)
        worst_p = max(worst_p, np.abs(p[i] - d.site_xpos[scene.tip_site]).max())
        for k, s in enumerate(scene.tip_site):
            mujoco.mj_jacSite(m, d, jacp, None, s)
            sl = DEXHAND.slices[k]
            want = jacp[:, scene.finger_dof[sl]]
            np.testing.assert_allclose(jac[i, k][:, sl], want, atol=FK_TOL, rtol=0,
                                       err_msg=f"tip {k} q {i}")
            worst_j = max(worst_j, np.abs(jac[i, k][:, sl] - want).max())
            other = np.ones(21, bool)
            other[sl] = False
            assert np.all(jac[i, k][:, other] == 0)
    print(f"per-finger kinematics max error vs MuJoCo C: position {worst_p:.3g} m, "
          f"Jacobian {worst_j:.3g} m/rad")


def _hand_xml(thumb_yaw_type: str) -> str:
    """A bare five-finger hand on a slide: the scene's joint and site names, 1 cm links."""
    def chain(f, joints):
        xml = ""
        for j in joints:
            kind = thumb_yaw_type if j == "thumb_yaw" else "hinge"
            xml += f'<body pos="0 0 0.01"><joint name="{j}" type="{kind}"/><geom size="0.005"/>'
        return xml + f'<site name="{f}_tip"/>' + "</body>" * len(joints)

    fingers = "".join(chain(f, [j for j in FINGER_JOINTS if j.startswith(f)]) for f in FINGERS)
    return (f'<mujoco><worldbody><body name="palm"><joint name="wrist_z" type="slide"/>'
            f'<geom size="0.01"/>{fingers}</body></worldbody></mujoco>')


def test_finger_kinematics_reject_other_joint_types():
    def ids(m, kind, names):
        return [mujoco.mj_name2id(m, kind, n) for n in names]

    for kind, ok in (("hinge", True), ("ball", False)):
        m = mujoco.MjModel.from_xml_string(_hand_xml(kind))
        tips = ids(m, mujoco.mjtObj.mjOBJ_SITE, TIP_SITES)
        qadr = m.jnt_qposadr[ids(m, mujoco.mjtObj.mjOBJ_JOINT, FINGER_JOINTS)]
        if ok:
            assert read_chains(m, tips, qadr, DEXHAND.slices).fingers.hinge.sum() == 21
        else:
            with pytest.raises(ValueError, match="'thumb_yaw' is a ball joint"):
                read_chains(m, tips, qadr, DEXHAND.slices)


def test_reachable_targets_solved(scene, problems):
    res = _reach(problems["res"])
    cfg = GraspConfig()
    ok = (res.residual <= SUCCESS_TOL) & (res.iterations <= cfg.ik_iterations)
    rate = ok.mean()
    print(f"IK success (<= {SUCCESS_TOL} m): {100 * rate:.1f}%, converged at "
          f"{cfg.ik_tolerance} m: {100 * res.converged.mean():.1f}%, iterations p50/max "
          f"{np.median(res.iterations):.0f}/{res.iterations.max()}")
    assert rate >= 0.99, np.flatnonzero(~ok)
    # the contract's own tolerance (1e-5 m) too
    assert res.converged.mean() >= 0.99
    assert np.all(res.converged == (res.residual <= cfg.ik_tolerance))
    assert np.all(res.iterations[res.converged] <= cfg.ik_iterations)
    assert np.all(res.iterations[~res.converged] == cfg.ik_iterations)


def test_q_within_limits(scene, problems):
    q = problems["res"].q.astype(np.float64)
    assert np.all(np.isfinite(q))
    assert np.all(q >= scene.finger_lower) and np.all(q <= scene.finger_upper)


def test_targets_needing_joints_at_limits(scene, problems):
    """Solutions that sit on limits: solved, and (float32) q still inside the float64 range."""
    res = _at_limits(problems["res"])
    assert res.converged.all(), res.residual
    q = res.q.astype(np.float64)
    on_limit = np.isclose(q, scene.finger_lower, atol=1e-6) | np.isclose(q, scene.finger_upper,
                                                                          atol=1e-6)
    assert on_limit.mean() > 0.2  # the solver really works against the limits here
    assert np.all(q >= scene.finger_lower) and np.all(q <= scene.finger_upper)


def test_residual_is_honest(scene, problems):
    """Residual and per-tip errors recomputed with MuJoCo C FK at the returned q."""
    res = problems["res"]
    err = np.linalg.norm(c_tips(scene, res.q) - problems["targets"], axis=-1)  # (B, 5)
    np.testing.assert_allclose(res.tip_error, err, rtol=1e-6, atol=RESIDUAL_ATOL)
    np.testing.assert_allclose(res.residual, err.max(axis=1), rtol=1e-6, atol=RESIDUAL_ATOL)


def test_already_solved_takes_zero_iterations(problems):
    res = problems["res"]
    i = N_REACH  # home targets from the home start
    assert res.converged[i] and res.iterations[i] == 0 and res.residual[i] < 1e-6


def test_unreachable_targets(scene, problems):
    res, targets = problems["res"], problems["targets"]
    cfg = GraspConfig()
    start_err = np.linalg.norm(c_tips(scene, scene.home_fingers) - targets, axis=-1).max(axis=1)
    for i in range(N_REACH + 1, N_REACH + N_SPECIAL):
        assert not res.converged[i], i
        assert res.iterations[i] == cfg.ik_iterations, i
        assert np.all(np.isfinite(res.q[i]))
        # steps are only accepted when they improve, so never worse than the start
        assert res.residual[i] <= start_err[i] + RESIDUAL_ATOL, i
    assert res.residual[N_REACH + 1] > 0.3  # 0.5 m away from home, the fingers reach < 0.2 m
    assert res.residual[N_REACH + 2] > 0.02  # inside the palm


def test_q0_is_used(scene, problems):
    """Starting at the true joint angles solves every reachable problem at iteration 0."""
    q0 = np.concatenate([problems["q_true"], np.tile(scene.home_fingers, (N_EXTRA, 1))])
    assert q0.shape == (len(problems["targets"]), 21)
    res = jax.tree_util.tree_map(np.asarray, solve_ik(scene, problems["targets"], q0=q0))
    assert np.all(res.converged[:N_REACH]) and np.all(res.iterations[:N_REACH] == 0)
    np.testing.assert_allclose(res.q[:N_REACH], problems["q_true"], atol=1e-6)


@pytest.mark.slow  # a compile of its own (the unbatched solve)
def test_batched_equals_unbatched(scene, problems):
    """B = 1 calls (JAX arrays in) give the batched answers."""
    res = problems["res"]
    for i in [0, 1, 2, N_REACH, N_REACH + 1, N_REACH + 2, N_REACH + N_SPECIAL]:
        one = solve_ik(scene, jnp.asarray(problems["targets"][i:i + 1]))
        one = jax.tree_util.tree_map(np.asarray, one)
        assert one.q.shape == (1, 21)
        assert one.converged[0] == res.converged[i], i
        np.testing.assert_allclose(one.residual[0], res.residual[i], rtol=1e-4, atol=1e-6,
                                   err_msg=str(i))
        if res.converged[i]:
            # float32 reductions differ between batch sizes; on non-convex unreachable problems
            # that can send the iterate along a slightly different path, so q is compared only
            # where the problem is solved
            np.testing.assert_allclose(one.q[0], res.q[i], atol=1e-4, err_msg=str(i))
            np.testing.assert_allclose(c_tips(scene, one.q[0]), c_tips(scene, res.q[i]),
                                       atol=2 * GraspConfig().ik_tolerance, err_msg=str(i))
            assert abs(int(one.iterations[0]) - int(res.iterations[i])) <= 1, i


def test_spd_solve_backward_stable():
    """The closed-form 3 x 3 Cholesky solve leaves a float32 backward error, well-conditioned
    or not: |A x - b| <= c eps |A| |x| (A = J J^T + lam I, lam 1e-9 to 1e-2 m^2)."""
    rng = np.random.default_rng(7)
    J = rng.normal(0, 0.05, (64, 3, 5))
    J[16:32] = J[16:32, :, :1] * rng.normal(1, 1e-3, (16, 1, 5))  # nearly rank one
    lam = 10.0 ** rng.uniform(-9, -2, 64)
    A = J @ np.swapaxes(J, 1, 2) + lam[:, None, None] * np.eye(3)
    b = rng.normal(0, 0.01, (64, 3))
    A32, b32 = A.astype(np.float32), b.astype(np.float32)
    x = np.asarray(ik._spd_solve3(jnp.asarray(A32), jnp.asarray(b32))).astype(np.float64)
    res = np.linalg.norm(np.einsum("bij,bj->bi", A32.astype(np.float64), x) - b32, axis=1)
    bound = np.linalg.norm(A32, 2, axis=(1, 2)) * np.linalg.norm(x, axis=1)
    assert np.all(res <= 50 * np.finfo(np.float32).eps * bound), np.max(res / bound)
    well = np.linalg.cond(A) < 1e3  # and there, the answer itself
    np.testing.assert_allclose(x[well], np.linalg.solve(A[well], b[well][..., None])[..., 0],
                               rtol=1e-4, atol=1e-4 * np.abs(x[well]).max())


def test_damped_step_matches_numpy():
    """dq = J^T (J J^T + lam I)^-1 e from the Jacobian's columns, against numpy (float64)."""
    rng = np.random.default_rng(8)
    c = rng.normal(0, 0.05, (32, 5, 3))  # (batch, L steps, 3): Jacobian columns, m/rad
    c[:8, 4] = 0.0  # a step without a joint
    e = rng.normal(0, 0.01, (32, 3))
    lam = 10.0 ** rng.uniform(-6, -2, 32)
    got = np.asarray(ik._damped_step(jnp.asarray(c, jnp.float32), jnp.asarray(e, jnp.float32),
                                     jnp.asarray(lam, jnp.float32)))
    JT = c  # (batch, L, 3) = J^T
    A = np.swapaxes(JT, 1, 2) @ JT + lam[:, None, None] * np.eye(3)
    want = np.einsum("blk,bk->bl", JT, np.linalg.solve(A, e[..., None])[..., 0])
    np.testing.assert_allclose(got, want, atol=1e-4 * np.abs(want).max())
    assert np.all(got[:8, 4] == 0.0)


@pytest.mark.parametrize("targets, q0, match", [
    (np.zeros((5, 3)), None, "targets"),
    (np.zeros((1, 4, 3)), None, "targets"),
    (np.zeros((1, 5, 2)), None, "targets"),
    (np.zeros((0, 5, 3)), None, "targets"),
    (np.full((1, 5, 3), np.nan), None, "targets"),
    (np.full((2, 5, 3), np.inf), None, "targets"),
    ([["a"] * 3] * 5, None, "targets"),
    (np.zeros((2, 5, 3)), np.zeros((3, 21)), "q0"),
    (np.zeros((2, 5, 3)), np.zeros((2, 20)), "q0"),
    (np.zeros((2, 5, 3)), np.zeros(21), "q0"),
    (np.zeros((2, 5, 3)), np.full((2, 21), np.nan), "q0"),
])
def test_bad_input_raises(scene, targets, q0, match):
    with pytest.raises(ValueError, match=match):
        solve_ik(scene, targets, q0=q0)
