"""mjxgrasp/_cpu_linalg.py: on jaxlib < 0.11 CPU linear algebra compiles without LAPACK kernels
(they can deadlock XLA:CPU's thread pool) and still solves correctly."""

import jax
import jax.numpy as jnp
import jax.scipy.linalg as jsl
import numpy as np
import pytest

import mjxgrasp  # noqa: F401  (applies the lowering)
from mjxgrasp import _cpu_linalg


def _spd(rng, b, n):
    a = rng.normal(size=(b, n, n))
    return (a @ a.transpose(0, 2, 1) + n * np.eye(n)).astype(np.float32)


@pytest.mark.skipif(not _cpu_linalg.needed(), reason="jaxlib >= 0.11: LAPACK kernels are kept")
def test_no_lapack_call_in_cpu_programs():
    a = jnp.zeros((16, 31, 31))
    v = jnp.zeros((16, 31))
    for f, args in ((jax.vmap(jnp.linalg.cholesky), (a,)),
                    (jax.vmap(lambda m, x: jsl.cho_solve(jsl.cho_factor(m), x)), (a, v)),
                    (jax.vmap(jnp.linalg.solve), (a, v)),
                    (jax.vmap(jnp.linalg.inv), (a,))):
        text = jax.jit(f).lower(*args).as_text()
        assert "lapack" not in text and "custom_call" not in text, text[:2000]


def test_batched_solves_match_numpy():
    rng = np.random.default_rng(0)
    a, v = _spd(rng, 48, 31), rng.normal(size=(48, 31)).astype(np.float32)
    ref = np.linalg.solve(a.astype(np.float64), v.astype(np.float64)[..., None])[..., 0]
    scale = np.abs(ref).max()
    cho = jax.jit(jax.vmap(lambda m, x: jsl.cho_solve(jsl.cho_factor(m), x)))(a, v)
    np.testing.assert_allclose(np.asarray(cho), ref, atol=1e-5 * scale)
    np.testing.assert_allclose(np.asarray(jax.jit(jax.vmap(jnp.linalg.solve))(a, v)), ref,
                               atol=1e-5 * scale)
    L = np.asarray(jax.jit(jax.vmap(jnp.linalg.cholesky))(a))
    np.testing.assert_allclose(L @ L.transpose(0, 2, 1), a, rtol=1e-4, atol=1e-3)
    assert np.all(np.triu(L, 1) == 0)
    # a matrix that is not positive definite gives NaN (in the lower triangle), as LAPACK's
    # lowering does: MJX's divergence checks rely on it
    bad = np.asarray(jax.jit(jnp.linalg.cholesky)(-np.eye(3, dtype=np.float32)))
    assert np.isnan(bad[np.tril_indices(3)]).all()
