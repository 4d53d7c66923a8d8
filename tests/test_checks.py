"""Algorithm 1 (mjxgrasp.metrics.checks.validate_grasp) on hand-made contact sets."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjxgrasp.metrics.checks import GraspValidity, validate_grasp
from mjxgrasp.config import GraspConfig

N_PAD = 8  # every set is padded to this many contacts, so the jitted function compiles once


@pytest.fixture(scope="module")
def check():
    """validate_grasp jitted once for (N_PAD,) sets, unit and force weighting."""
    unit = jax.jit(validate_grasp, static_argnames="cfg")
    force = jax.jit(lambda p, n, m, w: validate_grasp(p, n, m, weights=w))
    return unit, force


def pad(pos, nrm, fill=np.nan):
    """Pad (k, 3) contact arrays to N_PAD with `fill` garbage and return (pos, nrm, mask)."""
    k = len(pos)
    P = np.full((N_PAD, 3), fill)
    N = np.full((N_PAD, 3), fill)
    P[:k], N[:k] = pos, nrm
    return P, N, np.arange(N_PAD) < k


def opposed_pairs():
    """Two fingers on each side of a 6 cm box: normals cancel, spread about 3 cm."""
    pos = np.array([[0.03, 0.01, 0.0], [0.03, -0.01, 0.0], [-0.03, 0.01, 0.0], [-0.03, -0.01, 0.0]])
    nrm = np.array([[-1.0, 0, 0], [-1, 0, 0], [1, 0, 0], [1, 0, 0]])
    return pos, nrm


def test_opposed_pairs_valid(check):
    res = check[0](*pad(*opposed_pairs()))
    assert isinstance(res, GraspValidity)
    assert bool(res.valid)
    assert int(res.count) == 4 and res.count.dtype == jnp.int32
    np.testing.assert_allclose(res.spread, np.hypot(0.03, 0.01), rtol=1e-6)
    np.testing.assert_allclose(res.normal_sum_norm, 0.0, atol=1e-6)


def test_unnormalised_normals_are_normalised(check):
    pos, nrm = opposed_pairs()
    res = check[0](*pad(pos, nrm * np.array([[2.0], [0.5], [3.0], [1.0]])))
    assert bool(res.valid)
    np.testing.assert_allclose(res.normal_sum_norm, 0.0, atol=1e-6)


def test_alike_normals_invalid(check):
    pos, _ = opposed_pairs()
    nrm = np.tile([0.0, 0.0, 1.0], (4, 1))
    res = check[0](*pad(pos, nrm))
    assert not bool(res.valid)
    np.testing.assert_allclose(res.normal_sum_norm, 4.0, rtol=1e-6)


def test_three_contacts_invalid(check):
    pos, nrm = opposed_pairs()
    pos, nrm = pos[[0, 2, 3]], np.array([[-2.0, 0, 0], [1, 0, 0], [1, 0, 0]])
    res = check[0](*pad(pos, nrm))
    assert int(res.count) == 3
    assert not bool(res.valid)
    assert bool(check[0](*pad(pos, nrm), cfg=GraspConfig(min_contacts=3, max_normal_sum=1.5)).valid)


def test_wide_spread_invalid(check):
    pos, nrm = opposed_pairs()
    pos = pos * np.array([10.0, 1.0, 1.0])  # 30 cm apart along x
    res = check[0](*pad(pos, nrm))
    assert not bool(res.valid)
    np.testing.assert_allclose(res.spread, np.hypot(0.3, 0.01), rtol=1e-6)
    assert bool(check[0](*pad(pos, nrm), cfg=GraspConfig(max_spread=0.5)).valid)


def test_nan_padding_ignored(check):
    pos, nrm = opposed_pairs()
    clean = check[0](*pad(pos, nrm, fill=0.0))
    for fill in (np.nan, np.inf, 1e30):
        res = check[0](*pad(pos, nrm, fill=fill))
        for field in ("valid", "count", "spread", "normal_sum_norm"):
            np.testing.assert_array_equal(getattr(res, field), getattr(clean, field))
    # Unpadded call (another shape) gives the same numbers.
    direct = validate_grasp(pos, nrm, np.ones(4, bool))
    np.testing.assert_allclose(direct.spread, clean.spread, rtol=1e-6)
    np.testing.assert_allclose(direct.normal_sum_norm, clean.normal_sum_norm, atol=1e-6)


def test_no_contacts(check):
    res = check[0](*pad(np.zeros((0, 3)), np.zeros((0, 3))))
    assert int(res.count) == 0 and not bool(res.valid)
    assert float(res.spread) == 0.0 and float(res.normal_sum_norm) == 0.0


def test_broadcast_over_leading_dims_and_vmap():
    pos, nrm = opposed_pairs()
    sets = [pad(pos, nrm), pad(pos, np.tile([0.0, 0, 1], (4, 1))), pad(pos[:3], nrm[:3])]
    P, N, M = (np.stack(x) for x in zip(*sets))
    batched = validate_grasp(P, N, M)
    assert batched.valid.shape == (3,)
    np.testing.assert_array_equal(batched.valid, [True, False, False])
    np.testing.assert_array_equal(batched.count, [4, 4, 3])
    mapped = jax.jit(jax.vmap(validate_grasp))(P, N, M)
    for field in ("valid", "count"):
        np.testing.assert_array_equal(getattr(mapped, field), getattr(batched, field))
    np.testing.assert_allclose(mapped.spread, batched.spread, rtol=1e-6)
    # A (2, 3) batch with one mask shared by every set (broadcasting the mask).
    res = validate_grasp(np.stack([P, P]), np.stack([N, N]), M[0])
    assert res.valid.shape == (2, 3)
    np.testing.assert_array_equal(res.count, np.full((2, 3), 4))


def test_force_weighting_changes_verdict(check):
    """Four fingers press on one side, the thumb on the other with the four fingers' force."""
    pos = np.array([[0.03, y, 0.0] for y in (-0.03, -0.01, 0.01, 0.03)] + [[-0.03, 0.0, 0.0]])
    nrm = np.array([[-1.0, 0, 0]] * 4 + [[1.0, 0, 0]])
    P, N, M = pad(pos, nrm)
    unit = check[0](P, N, M)
    np.testing.assert_allclose(unit.normal_sum_norm, 3.0, rtol=1e-6)
    assert not bool(unit.valid)
    forces = np.zeros(N_PAD)
    forces[:5] = [1.0, 1.0, 1.0, 1.0, 4.0]
    forces[5:] = np.nan  # padding
    weighted = check[1](P, N, M, forces)
    np.testing.assert_allclose(weighted.normal_sum_norm, 0.0, atol=1e-6)
    assert bool(weighted.valid)
    # Zero total force: normal_sum_norm is 0, not NaN.
    zero = check[1](P, N, M, np.zeros(N_PAD))
    assert float(zero.normal_sum_norm) == 0.0


@pytest.mark.parametrize(
    "args, name",
    [
        ((np.zeros((4, 2)), np.zeros((4, 3)), np.ones(4, bool)), "contact_pos"),
        ((np.zeros((4, 3)), np.zeros((4,)), np.ones(4, bool)), "contact_normal"),
        ((np.zeros((4, 3)), np.zeros((5, 3)), np.ones(4, bool)), "contact"),
        ((np.zeros((4, 3)), np.zeros((4, 3)), np.ones(5, bool)), "contact_mask"),
        ((np.zeros((2, 4, 3)), np.zeros((3, 4, 3)), np.ones(4, bool)), "contact_normal"),
    ],
)
def test_bad_shapes_raise(args, name):
    with pytest.raises(ValueError, match=name):
        validate_grasp(*args)


def test_bad_weights_raise():
    pos, nrm = opposed_pairs()
    with pytest.raises(ValueError, match="weights"):
        validate_grasp(pos, nrm, np.ones(4, bool), weights=np.ones(3))
