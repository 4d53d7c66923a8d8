"""Ferrari-Canny epsilon (Q1) grasp quality on padded contact sets, exact and batched in JAX.

Q1 is the distance from the origin to the boundary of the convex hull P of the primitive contact
wrenches w_k (their construction is fixed below, so every implementation gives one number), 0
unless the origin is strictly inside. Equivalently Q1 = min over facets of P of the facet's
offset, i.e. 1 / max |y| over the vertices y of the polar polytope
P* = {y : w_k . y <= 1 for all k} (a facet a . w = d of P is the vertex y = a / d of P*).

Method (no sampling of the support function): from fixed start directions u (the 12 signed axes,
quasi-random ones, minus the mean wrench), shoot the ray y = t u to the boundary of P*, move
("crash") along faces to a vertex, then run a simplex-like vertex walk on P* that steps to the
adjacent vertex of largest |y| until none is larger: a local maximum of |y|, i.e. a locally
closest facet of P. The right-hand sides are perturbed by up to 1e-4 so that degenerate vertices
(the edges of one friction cone are coplanar) do not stall the walk; each walk's final basis is
then solved with the exact right-hand side, and its direction u scores h(u) = max_k u . w_k,
which is never below Q1 (up to rounding). The smallest score over the starts is returned. An
unbounded ray or edge of P*, or a start with h(u) <= 0, proves that the origin is not strictly
inside: Q1 = 0. On random box grasps 8 starts already give the exact value for ~99% of sets, and
the best start needs few pivots; the defaults (32 starts, at most 24 pivots each) matched
scipy's Qhull to float32 rounding on every set tried (3-32 contacts).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.errors import InputError

_TOL = 1e-6  # relative to the largest wrench norm; Q1 below about this is reported as 0
_JOGGLE = 1e-4  # relative right-hand-side perturbation that breaks degenerate vertices


def _dot(a, b):
    """a @ b for a small contraction dimension (6), as an unrolled sum of broadcast products.

    XLA fuses this into one elementwise loop, many times faster on CPU than a batched dot under
    vmap, and it is exact float32 arithmetic on GPUs too (no TF32)."""
    if b.ndim == 1:
        return sum(a[..., j] * b[j] for j in range(a.shape[-1]))
    return sum(a[..., j, None] * b[j] for j in range(a.shape[-1]))


def _unit(x, axis=-1):
    n = jnp.linalg.norm(x, axis=axis, keepdims=True)
    return x / jnp.where(n > 0, n, 1.0)


def primitive_wrenches(contact_pos, contact_normal, contact_mask, *, friction, center, radius,
                       n_edges: int = 8):
    """Friction-cone edge wrenches of padded contact sets (the contract's convention).

    Args: contact_pos (..., N, 3) m; contact_normal (..., N, 3) pointing into the object (any
    length); contact_mask (..., N) bool; friction (...) dimensionless; center (..., 3) m;
    radius (...) m, the torque scale 1 / radius. Shapes must already broadcast to one leading
    shape (...).

    Returns: (wrenches (..., N * n_edges, 6), mask (..., N * n_edges)); force part first (N per
    unit normal force), then torque / radius. Padded contacts give zero wrenches.
    """
    mask = jnp.asarray(contact_mask).astype(bool)
    pos = jnp.where(mask[..., None], contact_pos, 0.0)
    nrm = _unit(jnp.where(mask[..., None], contact_normal, jnp.array([0.0, 0.0, 1.0])))
    dt = pos.dtype
    e = jnp.where(jnp.abs(nrm[..., :1]) >= 0.9, jnp.array([0.0, 1.0, 0.0], dt),
                  jnp.array([1.0, 0.0, 0.0], dt))
    u = _unit(jnp.cross(nrm, e))
    v = jnp.cross(nrm, u)
    t = 2.0 * np.pi * np.arange(n_edges) / n_edges
    cos, sin = jnp.asarray(np.cos(t), dt)[:, None], jnp.asarray(np.sin(t), dt)[:, None]
    mu = jnp.asarray(friction, dt)[..., None, None, None]
    f = nrm[..., None, :] + mu * (cos * u[..., None, :] + sin * v[..., None, :])  # (..., N, m, 3)
    r = (pos - jnp.asarray(center, dt)[..., None, :])[..., None, :]
    tau = jnp.cross(r, f) / jnp.asarray(radius, dt)[..., None, None, None]
    w = jnp.where(mask[..., None, None], jnp.concatenate([f, tau], axis=-1), 0.0)
    lead = w.shape[:-3]
    wmask = jnp.broadcast_to(mask[..., None], mask.shape + (n_edges,))
    return w.reshape(lead + (-1, 6)), wmask.reshape(lead + (-1,))


def _start_directions(n_starts: int) -> np.ndarray:
    """Fixed, deterministic start directions: the 12 signed axes, then quasi-random ones."""
    axes = np.concatenate([np.eye(6), -np.eye(6)])
    rand = np.random.default_rng(20240531).normal(size=(max(n_starts - 12, 0), 6))
    dirs = np.concatenate([axes, rand])[:n_starts]
    return dirs / np.linalg.norm(dirs, axis=1, keepdims=True)


def _rows(x, WT):
    """x @ WT: (..., 6) by (6, M) -> (..., M); constraint values of point(s) x."""
    return sum(x[..., j, None] * WT[j] for j in range(WT.shape[0]))


def _argmin(x):
    """(min, first index of the min) along the last axis; two plain reductions, which XLA CPU
    runs several times faster than one argmin."""
    m = jnp.min(x, axis=-1, keepdims=True)
    idx = jnp.arange(x.shape[-1], dtype=jnp.int32)
    i = jnp.min(jnp.where(x == m, idx, x.shape[-1] - 1), axis=-1)
    return m[..., 0], i


def _crash(WT, b, u):
    """Ray from the origin along u to the boundary of {y : WT.T y <= b}, then 5 moves along faces
    (each away from the origin, so |y| grows) to a vertex. Returns (basis (6,) int, outside)."""
    neg_ratio, k = _argmin(-_rows(u, WT) / b)
    outside = -neg_ratio <= _TOL
    y = u / jnp.where(outside, 1.0, -neg_ratio)
    basis = jnp.zeros(6, jnp.int32).at[0].set(k)
    Q = jnp.zeros((6, 6), WT.dtype).at[0].set(_unit(WT[:, k]))  # orthonormal active rows
    for step in range(1, 6):
        P = jnp.eye(6, dtype=WT.dtype) - _dot(Q.T, Q)  # projector onto the active null space
        d = _dot(P, y)
        fallback = P[:, jnp.argmax(jnp.diag(P))]
        d = jnp.where(jnp.linalg.norm(d) < 1e-3 * jnp.linalg.norm(y), fallback, d)
        d = _unit(_dot(P, d))
        rate = _rows(d, WT)
        slack = jnp.maximum(b - _rows(y, WT), 0.0)
        ok = rate > _TOL
        t, k = _argmin(jnp.where(ok, slack / jnp.where(ok, rate, 1.0), jnp.inf))
        outside = outside | ~jnp.isfinite(t)
        y = y + jnp.where(jnp.isfinite(t), t, 0.0) * d
        basis = basis.at[step].set(k)
        Q = Q.at[step].set(_unit(_dot(P, WT[:, k])))
    return basis, outside


def _refine_inverse(A, X):
    """One Newton-Schulz step X <- X (2I - A X): squares the error of an approximate inverse."""
    return 2.0 * X - _dot(X, _dot(A, X))


def _walk(WT, b, basis, max_pivots):
    """Vertex walk on {y : WT.T y <= b} to a local maximum of |y|: each step moves along the
    basis edge whose next vertex is farthest from the origin. Returns (basis, Binv, unbounded)."""
    M = WT.shape[1]
    rows = jnp.arange(M)
    eye = jnp.eye(6, dtype=WT.dtype)

    def body(state):
        basis, Binv, it, _, unbounded = state
        y = _dot(Binv, b[basis])
        slack = jnp.maximum(b - _rows(y, WT), 0.0)
        edges = -Binv.T  # edge i leaves constraint basis[i]
        rate = _rows(edges, WT)  # (6, M): growth of each constraint along each edge
        in_basis = sum(rows == basis[i] for i in range(6)) > 0
        ok = (rate > _TOL * jnp.linalg.norm(edges, axis=-1, keepdims=True)) & ~in_basis
        t, enter = _argmin(jnp.where(ok, slack / jnp.where(ok, rate, 1.0), jnp.inf))
        # An edge no constraint blocks: P* is unbounded, the origin is not inside (a singular,
        # non-finite basis inverse only ends this walk, it proves nothing).
        unbounded = unbounded | (jnp.all(jnp.isfinite(Binv)) & ~jnp.all(jnp.isfinite(t)))
        Y = y + jnp.where(jnp.isfinite(t), t, 0.0)[:, None] * edges
        val = jnp.sum(Y * Y, axis=-1)
        i = jnp.argmax(val).astype(jnp.int32)
        better = (val[i] > jnp.dot(y, y) * (1.0 + 1e-6)) & ~unbounded
        # Sherman-Morrison update of the basis inverse for row i -> constraint enter[i].
        k = enter[i]
        r = _dot(WT[:, k], Binv)
        new_inv = Binv - jnp.outer(Binv[:, i], r - eye[i]) / r[i]
        new_basis = basis.at[i].set(k)
        new_inv = _refine_inverse(WT[:, new_basis].T, new_inv)
        basis = jnp.where(better, new_basis, basis)
        Binv = jnp.where(better, new_inv, Binv)
        return basis, Binv, it + 1, ~better, unbounded

    def cond(state):
        return ~state[3] & (state[2] < max_pivots)

    Binv = jnp.linalg.inv(WT[:, basis].T)
    state = (basis, Binv, jnp.int32(0), jnp.bool_(False), jnp.bool_(False))
    basis, Binv, _, _, unbounded = jax.lax.while_loop(cond, body, state)
    return basis, Binv, unbounded


def _q1_one(W, wmask, n_starts, max_pivots):
    """Q1 of one padded wrench set W (M, 6), wmask (M,). Padded rows must be zero."""
    norms = jnp.linalg.norm(W, axis=-1)
    scale = jnp.max(jnp.where(wmask, norms, 0.0))
    scale = jnp.where(scale > 0, scale, 1.0)
    WT = (W / scale).T
    M = W.shape[0]
    # Deterministic joggle of the right-hand sides in [1, 1 + _JOGGLE).
    b = jnp.asarray(1.0 + _JOGGLE * ((np.arange(M) * 0.6180339887498949) % 1.0), W.dtype)
    mean = jnp.sum(WT, axis=1) / jnp.maximum(jnp.sum(wmask), 1)
    away = jnp.where(jnp.linalg.norm(mean) > 1e-3, -_unit(mean), jnp.eye(6, dtype=W.dtype)[0])
    starts = jnp.concatenate([jnp.asarray(_start_directions(n_starts), W.dtype), away[None]])
    ones = jnp.ones(6, W.dtype)

    def from_start(u):
        basis, outside = _crash(WT, b, u)
        basis, Binv, unbounded = _walk(WT, b, basis, max_pivots)
        A = WT[:, basis].T
        y = _dot(Binv, ones)  # the exact (unjoggled) facet of this basis, one refinement step
        y = y + _dot(Binv, ones - _dot(A, y))
        n = jnp.linalg.norm(y)
        score = jnp.max(_rows(y, WT)) / n  # h(y / |y|) >= Q1
        score = jnp.where(jnp.isfinite(score) & (n > 0), score, jnp.inf)  # failed start
        return score, outside | unbounded

    scores, zero = jax.vmap(from_start)(starts)
    q = jnp.min(scores)
    inside = ~jnp.any(zero) & jnp.isfinite(q) & (q > _TOL)
    return jnp.where(inside, q * scale, 0.0)


def _check_inputs(contact_pos, contact_normal, contact_mask, friction, center, radius, ints):
    for name, value, lo in zip(("n_edges", "n_starts", "max_pivots"), ints, (3, 1, 0)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < lo:
            raise InputError(f"{name} must be an integer >= {lo}, got {value!r}")
    shapes = {name: np.shape(x) for name, x in (("contact_pos", contact_pos),
              ("contact_normal", contact_normal), ("contact_mask", contact_mask),
              ("friction", friction), ("center", center), ("radius", radius))}
    for name in ("contact_pos", "contact_normal"):
        if len(shapes[name]) < 2 or shapes[name][-1] != 3:
            raise InputError(f"{name} must have shape (..., N, 3), got {shapes[name]}")
    if len(shapes["center"]) < 1 or shapes["center"][-1] != 3:
        raise InputError(f"center must have shape (..., 3), got {shapes['center']}")
    n = shapes["contact_pos"][-2]
    if shapes["contact_normal"][-2] != n or len(shapes["contact_mask"]) < 1 or \
            shapes["contact_mask"][-1] != n:
        raise InputError(f"contact_normal {shapes['contact_normal']} and contact_mask "
                         f"{shapes['contact_mask']} must match contact_pos {shapes['contact_pos']}")
    try:
        np.broadcast_shapes(shapes["contact_pos"][:-1], shapes["contact_normal"][:-1],
                            shapes["contact_mask"], shapes["friction"] + (1,),
                            shapes["center"][:-1] + (1,), shapes["radius"] + (1,))
    except ValueError:
        raise InputError(f"leading dimensions do not broadcast: {shapes}") from None
    for name, x, lo in (("friction", friction, "finite and >= 0"),
                        ("radius", radius, "finite and > 0")):
        if isinstance(x, jax.core.Tracer):
            continue
        x = np.asarray(x, dtype=float)
        if not np.all(np.isfinite(x)) or np.any(x < 0) or (name == "radius" and np.any(x <= 0)):
            raise InputError(f"{name} must be {lo}, got {x}")


def ferrari_canny(contact_pos, contact_normal, contact_mask, *, friction, center, radius,
                  n_edges: int = 8, n_starts: int = 32, max_pivots: int = 24):
    """Ferrari-Canny epsilon (Q1) of padded contact sets; jit- and vmap-compatible.

    Args:
      contact_pos: (..., N, 3) float, contact points, m.
      contact_normal: (..., N, 3) float, contact normals pointing INTO the object (normalised here).
      contact_mask: (..., N) bool, True for real contacts; padded entries are ignored entirely.
      friction: float or (...), Coulomb friction coefficient (>= 0).
      center: (..., 3) float, torque reference point (e.g. object centre), m.
      radius: float or (...), characteristic object radius, m; torques are divided by it.
      n_edges: int, friction-cone edges per contact (static).
      n_starts: int, start directions of the vertex walk (static); more is slower, rarely better.
      max_pivots: int, cap on vertex-walk steps per start (static).

    Returns:
      (...) float, Q1 in units of the primitive wrenches (unit normal force): the distance from
      the origin to the boundary of conv{w_ij}, 0 when the origin is not strictly inside
      (or Q1 < ~1e-6 x the largest wrench norm).

    Raises:
      ValueError naming the argument for inconsistent shapes, non-finite or negative friction,
      non-positive radius (checked when the inputs are concrete).
    """
    _check_inputs(contact_pos, contact_normal, contact_mask, friction, center, radius,
                  (n_edges, n_starts, max_pivots))
    pos = jnp.asarray(contact_pos)
    pos = pos.astype(jnp.result_type(pos.dtype, jnp.float32))
    nrm = jnp.asarray(contact_normal).astype(pos.dtype)
    mask = jnp.asarray(contact_mask).astype(bool)
    friction = jnp.asarray(friction, pos.dtype)
    center = jnp.asarray(center, pos.dtype)
    radius = jnp.asarray(radius, pos.dtype)
    lead = jnp.broadcast_shapes(pos.shape[:-2], nrm.shape[:-2], mask.shape[:-1], friction.shape,
                                center.shape[:-1], radius.shape)
    n = pos.shape[-2]
    bc = lambda x, tail: jnp.broadcast_to(x, lead + tail).reshape((-1,) + tail)  # noqa: E731
    W, wmask = primitive_wrenches(bc(pos, (n, 3)), bc(nrm, (n, 3)), bc(mask, (n,)),
                                  friction=bc(friction, ()), center=bc(center, (3,)),
                                  radius=bc(radius, ()), n_edges=int(n_edges))
    q = jax.vmap(lambda w, m: _q1_one(w, m, int(n_starts), int(max_pivots)))(W, wmask)
    return q.reshape(lead)
