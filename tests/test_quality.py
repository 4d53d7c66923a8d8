"""Ferrari-Canny Q1 (mjxgrasp.metrics.quality.ferrari_canny) against scipy's Qhull on random box grasps."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.spatial import ConvexHull

from mjxgrasp.metrics.quality import ferrari_canny

N_SETS = 160  # random box grasps
N_PAD = 10  # contacts per set, padded
REF_ZERO = 1e-9  # scipy's joggled hull reports ~1e-11 where the origin lies on the boundary


def reference_wrenches(p, n, mu, center, radius, m=8):
    """The contract's primitive wrenches in float64 numpy, (k * m, 6)."""
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    e = np.where(np.abs(n[:, :1]) >= 0.9, [0.0, 1.0, 0.0], [1.0, 0.0, 0.0])
    u = np.cross(n, e)
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    v = np.cross(n, u)
    t = 2 * np.pi * np.arange(m) / m
    f = n[:, None] + mu * (np.cos(t)[:, None] * u[:, None] + np.sin(t)[:, None] * v[:, None])
    tau = np.cross((p - center)[:, None], f) / radius
    return np.concatenate([f, tau], -1).reshape(-1, 6)


def reference_q1(w):
    """Q1 from Qhull: min over facets of -offset / |normal| when every offset < 0, else 0."""
    try:
        eq = ConvexHull(w, qhull_options="QJ").equations
    except Exception:  # flat or too few points: the origin is not strictly inside
        return 0.0
    off = eq[:, -1] / np.linalg.norm(eq[:, :-1], axis=1)
    q = float(np.min(-off)) if np.all(off < 0) else 0.0
    return q if q > REF_ZERO else 0.0


def random_box_sets(rng, n_sets):
    """Random contacts on the faces of random boxes with inward normals; padding holds NaN."""
    P = np.full((n_sets, N_PAD, 3), np.nan)
    N = np.full((n_sets, N_PAD, 3), np.nan)
    M = np.zeros((n_sets, N_PAD), bool)
    C = rng.uniform(-0.5, 0.5, (n_sets, 3))
    half = rng.uniform(0.02, 0.1, (n_sets, 3))
    for s in range(n_sets):
        for i in range(rng.integers(3, N_PAD + 1)):
            ax, sign = rng.integers(3), rng.choice([-1.0, 1.0])
            q = rng.uniform(-half[s], half[s])
            q[ax] = sign * half[s, ax]
            P[s, i], N[s, i], M[s, i] = C[s] + q, -sign * np.eye(3)[ax], True
    mu = rng.uniform(0.3, 1.0, n_sets)
    R = np.linalg.norm(half, axis=1)
    # float32-representable inputs, so the float32 and float64 runs see the same contacts.
    as32 = lambda x: x.astype(np.float32).astype(np.float64)  # noqa: E731
    return as32(P), N, M, as32(mu), as32(C), as32(R)


def special_sets():
    """Hand-made sets with known Q1: [(pos, normal, friction, center, radius, expected)]."""
    out = []
    # Six face-centre contacts on a cube of half-size a, radius a: Q1 = mu sqrt(2/3), the ball
    # touching the pure-torque facet along (1, 1, 1) (every cone has an edge whose torque
    # mu e_i x t lies along the projection of (1, 1, 1) onto the face plane).
    a, c = 0.05, np.array([0.1, -0.2, 0.3])
    axes = np.concatenate([np.eye(3), -np.eye(3)])
    for mu in (0.3, 0.5, 1.0):
        out.append((c + a * axes, -axes, mu, c, a, mu * np.sqrt(2.0 / 3.0)))
    xy = [(-0.04, -0.03), (0.04, -0.03), (0.0, 0.03), (0.02, 0.0)]
    face = np.array([[x, y, 0.05] for x, y in xy])
    out.append((face, np.tile([0.0, 0, -1], (4, 1)), 1.0, np.zeros(3), 0.1, 0.0))  # one face
    pair = np.array([[0.05, 0.0, 0.0], [-0.05, 0.0, 0.0]])
    out.append((pair, np.array([[-1.0, 0, 0], [1, 0, 0]]), 1.0, np.zeros(3), 0.1, 0.0))  # antipodal
    nrm = np.random.default_rng(7).normal(size=(6, 3))
    out.append((np.zeros((6, 3)), nrm, 1.0, np.zeros(3), 0.1, 0.0))  # at the centre: no torque
    out.append((np.zeros((0, 3)), np.zeros((0, 3)), 1.0, np.zeros(3), 0.1, 0.0))  # no contacts
    sets = []
    for p, n, mu, c, r, expected in out:
        P, N = np.full((N_PAD, 3), np.nan), np.full((N_PAD, 3), np.nan)
        P[: len(p)], N[: len(p)] = p, n
        sets.append((P, N, np.arange(N_PAD) < len(p), mu, c, r, expected))
    return sets


@pytest.fixture(scope="module")
def data():
    """Random sets, then variants of the first 20 (garbage padding, translated, permuted), then the
    special sets; one jit(vmap(ferrari_canny)) call over all of them (one compile)."""
    P, N, M, mu, C, R = random_box_sets(np.random.default_rng(0), N_SETS)
    ref = np.array([reference_q1(reference_wrenches(P[s][M[s]], N[s][M[s]], mu[s], C[s], R[s]))
                    for s in range(N_SETS)])
    k = 20
    garbage = P[:k].copy(), N[:k].copy()
    for x in garbage:
        x[~M[:k]] = np.random.default_rng(1).uniform(-1e3, 1e3, x[~M[:k]].shape)
    shift = np.array([0.3, -0.2, 0.1])
    perm = np.random.default_rng(2).permutation(N_PAD)
    sp = [np.stack(x) for x in zip(*special_sets())]
    batch = [np.concatenate(x) for x in (
        (P, garbage[0], P[:k] + shift, P[:k, perm], sp[0]),
        (N, garbage[1], N[:k], N[:k, perm], sp[1]),
        (M, M[:k], M[:k], M[:k, perm], sp[2]),
        (mu, mu[:k], mu[:k], mu[:k], sp[3]),
        (C, C[:k], C[:k] + shift, C[:k], sp[4]),
        (R, R[:k], R[:k], R[:k], sp[5]),
    )]
    fn = jax.jit(jax.vmap(lambda p, n, m, f, c, r: ferrari_canny(p, n, m, friction=f, center=c,
                                                                 radius=r)))
    q = np.asarray(fn(*batch))
    return dict(P=P, N=N, M=M, mu=mu, C=C, R=R, ref=ref, q=q, k=k, expected=sp[6])


def test_matches_qhull(data):
    q, ref = data["q"][:N_SETS], data["ref"]
    assert q.dtype == np.float32
    inside = ref > 0
    assert inside.sum() >= 0.5 * N_SETS  # enough force-closure sets to measure the error on
    np.testing.assert_array_equal(q[~inside], 0.0)  # exactly 0 where the origin is outside
    assert np.all(q[inside] > 0)
    rel = (q[inside] - ref[inside]) / ref[inside]
    assert np.median(np.abs(rel)) <= 0.05
    assert np.mean(np.abs(rel) <= 0.10) >= 0.90
    assert np.mean(np.abs(rel) <= 1e-3) >= 0.95  # in fact exact up to float32 rounding
    # Never below the exact value beyond float32 rounding (~1e-7 of the largest wrench norm,
    # which is ~1.5 here; the x64 test checks 1e-6 relative).
    assert np.all(q[inside] >= ref[inside] * (1 - 1e-5) - 1e-7)


def test_masked_garbage_translation_permutation(data):
    q, k = data["q"], data["k"]
    base = q[:k]
    np.testing.assert_array_equal(q[N_SETS:N_SETS + k], base)  # garbage in padded slots
    np.testing.assert_allclose(q[N_SETS + k:N_SETS + 2 * k], base, rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(q[N_SETS + 2 * k:N_SETS + 3 * k], base, rtol=1e-4, atol=1e-6)


def test_known_values(data):
    """The analytic cube grasp, and exactly 0 for one-face, antipodal, torque-free, empty sets."""
    expected = data["expected"]
    q = data["q"][-len(expected):]
    np.testing.assert_allclose(q[expected > 0], expected[expected > 0], rtol=1e-5)
    np.testing.assert_array_equal(q[expected == 0], 0.0)


@pytest.mark.slow  # a float64 compile of its own
def test_float64_batched_call_is_exact(data):
    """Under x64 the batched (leading dims, no vmap) call is never below Qhull by 1e-6."""
    P, N, M, mu, C, R, ref = (data[x][:40] for x in ("P", "N", "M", "mu", "C", "R", "ref"))
    shape = (2, 20)
    with jax.enable_x64(True):
        fn = jax.jit(lambda p, n, m, f, c, r: ferrari_canny(p, n, m, friction=f, center=c,
                                                            radius=r))
        q = fn(*(jnp.asarray(x.reshape(shape + x.shape[1:])) for x in (P, N, M, mu, C, R)))
        assert q.dtype == jnp.float64 and q.shape == shape
        q = np.asarray(q).reshape(-1)
    inside = ref > 0
    np.testing.assert_array_equal(q[~inside], 0.0)
    rel = (q[inside] - ref[inside]) / ref[inside]
    assert rel.min() >= -1e-6
    assert np.median(np.abs(rel)) <= 1e-6


def test_input_validation():
    p, n, m = np.zeros((4, 3)), np.tile([0.0, 0, 1], (4, 1)), np.ones(4, bool)
    kw = dict(friction=0.5, center=np.zeros(3), radius=0.1)
    with pytest.raises(ValueError, match="contact_pos"):
        ferrari_canny(np.zeros((4, 2)), n, m, **kw)
    with pytest.raises(ValueError, match="contact_mask"):
        ferrari_canny(p, n, np.ones(5, bool), **kw)
    with pytest.raises(ValueError, match="radius"):
        ferrari_canny(p, n, m, **{**kw, "radius": 0.0})
    with pytest.raises(ValueError, match="friction"):
        ferrari_canny(p, n, m, **{**kw, "friction": -1.0})
    with pytest.raises(ValueError, match="center"):
        ferrari_canny(p, n, m, **{**kw, "center": np.zeros(2)})
    with pytest.raises(ValueError, match="n_edges"):
        ferrari_canny(p, n, m, **kw, n_edges=2)
