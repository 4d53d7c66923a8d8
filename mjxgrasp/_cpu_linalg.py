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

With jaxlib < 0.11, apply() lowers cholesky, triangular_solve and lu on the CPU the way JAX
lowers them for other backends: XLA's own Cholesky and TriangularSolve ops (expanded by XLA into
loops) and JAX's blocked LU in jnp. Results differ from LAPACK's only by rounding. It replaces
JAX's CPU lowering rules of those three primitives for the whole process (JAX has no per-program
switch for them); programs for other backends, and every other primitive, are untouched.

`import mjxgrasp` calls apply() once. MJXGRASP_CPU_LAPACK=1 (set before the import) skips it and
keeps the LAPACK kernels. The private JAX functions it replaces are reached through
mjxgrasp/mjx_compat.py. What the import changes is described in docs/import_effects.md and
checked by tests/test_import_effects.py.
"""

from __future__ import annotations

import logging
import os

OPT_OUT = "MJXGRASP_CPU_LAPACK"
FIXED_IN = (0, 11)  # the first jaxlib whose CPU LAPACK kernels do not fan out into the pool
PRIMITIVES = ("cholesky", "triangular_solve", "lu")  # whose CPU lowerings apply() replaces

_log = logging.getLogger("mjxgrasp")
_applied = False  # the lowerings are registered at most once per process


def _jaxlib_version() -> tuple[int, ...]:
    import jaxlib  # noqa: PLC0415

    return tuple(int(p) for p in jaxlib.__version__.split(".")[:2] if p.isdigit())


def needed(version: tuple[int, ...] | None = None) -> bool:
    """True where jaxlib's CPU LAPACK kernels can deadlock (jaxlib `version`, default the one
    installed, older than 0.11) and the user did not keep them (MJXGRASP_CPU_LAPACK=1)."""
    version = _jaxlib_version() if version is None else tuple(version)
    return version < FIXED_IN and os.environ.get(OPT_OUT, "") != "1"


def apply(version: tuple[int, ...] | None = None) -> bool:
    """Register the non-LAPACK CPU lowerings if needed(version), once per process; returns
    whether they are in place. Logs one debug line on the "mjxgrasp" logger when it registers
    them."""
    global _applied
    if _applied:
        return True
    if not needed(version):
        return False
    from mjxgrasp import mjx_compat  # noqa: PLC0415 (imports jax)

    mjx_compat.register_lapack_free_cpu_lowerings()
    _applied = True
    _log.debug("mjxgrasp: replaced JAX's CPU lowerings of %s with LAPACK-free ones for this "
               "process (jaxlib %s < %s: its LAPACK kernels can deadlock XLA:CPU's thread pool; "
               "%s=1 keeps them)", ", ".join(PRIMITIVES), ".".join(map(str, version or
               _jaxlib_version())), ".".join(map(str, FIXED_IN)), OPT_OUT)
    return True


def applied() -> bool:
    """Whether apply() registered the lowerings in this process."""
    return _applied
