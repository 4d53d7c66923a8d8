"""Linear algebra on XLA:CPU without jaxlib's LAPACK kernels (jaxlib < 0.11 only).

jaxlib 0.10's CPU LAPACK kernels (potrf, trsm, getrf: MJX's cho_factor / cho_solve in the mass
matrix, the Newton solver and the implicit integrator; jnp.linalg.solve / inv here) split a batch
over XLA's intra-op thread pool while already running on it, then block until the pieces are
done (jax::ParallelBatchMap). When XLA runs as many of them at once as the pool has threads (its
size is the machine's core count: 2 here; concurrent thunks, or several CPU devices), every
thread waits for work that no thread is free to run, and the program hangs for good. A native
stack of such a hang here (4 CPU devices, tests/test_sharding.py) had every pool thread in
BlockingCounter::Wait under jax::ParallelBatchMap <- CholeskyFactorization <- lapack_spotrf_ffi;
others found the same (PyAutoLabs/PyAutoHeart's native witness, a gtsv variant in gpuwrf).
jaxlib 0.11 builds that parallel path out of its open-source wheels.

With jaxlib < 0.11 this module lowers cholesky, triangular_solve and lu on the CPU the way JAX
lowers them for other backends: XLA's own Cholesky and TriangularSolve ops (expanded by XLA into
loops) and JAX's blocked LU in jnp. Results differ from LAPACK's only by rounding. Importing
mjxgrasp applies it; MJXGRASP_CPU_LAPACK=1 keeps the LAPACK kernels.
"""

from __future__ import annotations

import os

import jax


def _jaxlib_version() -> tuple[int, ...]:
    import jaxlib  # noqa: PLC0415

    return tuple(int(p) for p in jaxlib.__version__.split(".")[:2] if p.isdigit())


def needed() -> bool:
    """True where jaxlib's CPU LAPACK kernels can deadlock (jaxlib < 0.11) and they are not
    asked for explicitly."""
    return _jaxlib_version() < (0, 11) and os.environ.get("MJXGRASP_CPU_LAPACK", "") != "1"


def apply() -> bool:
    """Register the non-LAPACK CPU lowerings if needed(); returns whether it did."""
    if not needed():
        return False
    from jax._src.interpreters import mlir  # noqa: PLC0415
    from jax._src.lax import linalg  # noqa: PLC0415

    mlir.register_lowering(linalg.cholesky_p, linalg._cholesky_lowering, platform="cpu")
    mlir.register_lowering(linalg.triangular_solve_p, linalg._triangular_solve_lowering,
                           platform="cpu")
    mlir.register_lowering(linalg.lu_p, mlir.lower_fun(linalg._lu_python, multiple_results=True),
                           platform="cpu")
    return True


APPLIED = apply()
del jax
