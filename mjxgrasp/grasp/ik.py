"""Batched fingertip inverse kinematics in JAX (damped least squares, Levenberg-Marquardt).

Each finger is its own kinematic chain (the wrist is held fixed), so the five 3-D problems are
solved side by side: per finger, a damped step dq = J^T (J J^T + lambda I)^-1 e with lambda
halved after an improving step and quadrupled after a rejected one. Joint limits are hard
bounds: joints at a limit whose step points outward are dropped from the step (an active set),
then the step is projected onto the box. Several starts run in parallel (the given q0 and the
middle of the joint ranges); a finger whose steps keep being rejected before it meets the
tolerance (a local minimum, typically against two limits) restarts from a random configuration
inside the limits. Each finger keeps the first start that meets the tolerance, else the best
point of the descents from q0 and mid-range. Tip positions and Jacobians come from each
finger's own chain (finger_kinematics.py, analytic; tests compare them with mj_kinematics and
mj_jacSite); fingertip_fn, MJX kinematics of the whole model, is kept as the reference.

The loop works on the chains' steps (F fingers x L steps), all fingers at once, and is written
elementwise (3 x 3 products as multiply-adds, a closed-form Cholesky solve, `where`s over the
starts): on a GPU there is no TF32 dot and nothing that splits the fusions, so an iteration is
a few kernels (docs/performance.md, "IK on the chains' steps").
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from mjxgrasp.config import GraspConfig
from mjxgrasp import xla
from mjxgrasp.errors import InputError
from mjxgrasp.grasp.finger_kinematics import (base_pose, chain_tips, matvec3, scene_chains,
                                              step_values)
from mjxgrasp.model.scene import Scene

_LAMBDA0 = 1e-4  # m^2, initial damping (J J^T is ~1e-2 m^2 for a 0.1 m finger)
_LAMBDA_MIN, _LAMBDA_MAX = 1e-9, 1e2
_STALL = 5  # consecutive rejected steps after which an unsolved finger restarts
_RESTART_SEED = 0


class IKResult(NamedTuple):
    """Fingertip IK solution; leading dims (...) are the batch."""

    q: jax.Array  # (..., J) finger joint angles within the limits, rad (J: the hand's joints)
    residual: jax.Array  # (...) largest fingertip position error at q, m
    iterations: jax.Array  # (...) int32, iterations until every fingertip met the tolerance
    converged: jax.Array  # (...) bool, residual <= tolerance
    tip_error: jax.Array  # (..., F) per-fingertip position error at q, m (F: the hand's fingers)


def fingertip_fn(scene: Scene, m: mjx.Model, qpos_base: jax.Array):
    """f(q (J,)) -> (F, 3) world positions of the tip sites, other joints at qpos_base (nq,)."""
    d0 = mjx.make_data(m)
    fq, tips = scene.finger_qpos, scene.tip_site

    def f(q):
        d = d0.replace(qpos=qpos_base.at[fq].set(q))
        return mjx.kinematics(m, d).site_xpos[tips]

    return f


def _sum_last(x):
    """Sum over the last (short) axis as explicit adds: a loop fusion on a GPU, not a reduction."""
    return functools.reduce(jnp.add, [x[..., i] for i in range(x.shape[-1])])


def _spd_solve3(a, b):
    """x = a^-1 b for symmetric positive definite a (..., 3, 3) (lower triangle read), b (..., 3)
    -> (..., 3), by a closed-form Cholesky factorization: elementwise, no solver kernel (a GPU
    fuses it, in full float32)."""
    return _spd_solve3_rows([[a[..., i, j] for j in range(i + 1)] for i in range(3)], b, None)


def _spd_solve3_rows(a, b, floor):
    """_spd_solve3 on a's lower triangle as rows of arrays, a[i][j] (...) for j <= i. Pivots
    are floored at `floor` (...) unless it is None: for a = J J^T + floor I the Schur
    complements are >= floor in exact arithmetic, so the floor only absorbs rounding."""
    def piv(x):
        return x if floor is None else jnp.maximum(x, floor)

    l00 = jnp.sqrt(piv(a[0][0]))
    l10, l20 = a[1][0] / l00, a[2][0] / l00
    l11 = jnp.sqrt(piv(a[1][1] - l10 * l10))
    l21 = (a[2][1] - l20 * l10) / l11
    l22 = jnp.sqrt(piv(a[2][2] - l20 * l20 - l21 * l21))
    z0 = b[..., 0] / l00
    z1 = (b[..., 1] - l10 * z0) / l11
    z2 = (b[..., 2] - l20 * z0 - l21 * z1) / l22
    y2 = z2 / l22
    y1 = (z1 - l21 * y2) / l11
    y0 = (z0 - l10 * y1 - l20 * y2) / l00
    return jnp.stack([y0, y1, y2], -1)


def _damped_step(c, e, lam):
    """dq = J^T (J J^T + lam I)^-1 e per finger, with J's columns c (..., L, 3), e (..., 3) and
    lam (...) -> dq (..., L); the 3 x 3 system by _spd_solve3_rows, pivots floored at lam."""
    a = [[_sum_last(c[..., i] * c[..., j]) + (lam if i == j else 0.0) for j in range(i + 1)]
         for i in range(3)]  # the lower triangle of J J^T + lam I
    y = _spd_solve3_rows(a, e, lam)
    return matvec3(c, y)


def _bounded_step(c, e, lam, q, lo, hi):
    """One bounded damped step: joints at a limit whose step points outward are dropped (c's
    columns zeroed) and the step solved again, then clipped to the box. All (..., L)."""
    dq = _damped_step(c, e, lam)
    blocked = ((q <= lo + 1e-9) & (dq < 0)) | ((q >= hi - 1e-9) & (dq > 0))
    dq = _damped_step(jnp.where(blocked[..., None], 0.0, c), e, lam)
    return jnp.clip(q + dq, lo, hi) - q


def _limits(scene: Scene, dtype) -> tuple[jax.Array, jax.Array]:
    """Joint limits (J,) in `dtype`, rounded inward: float32(1.309) > 1.309, and a q clipped to
    it would sit just outside the model's (float64) range."""
    dtype = np.dtype(dtype)
    lo, hi = np.asarray(scene.finger_lower), np.asarray(scene.finger_upper)
    lo_d, hi_d = lo.astype(dtype), hi.astype(dtype)
    lo_d = np.where(lo_d < lo, np.nextafter(lo_d, dtype.type(np.inf)), lo_d)
    hi_d = np.where(hi_d > hi, np.nextafter(hi_d, dtype.type(-np.inf)), hi_d)
    return jnp.asarray(lo_d), jnp.asarray(hi_d)


def _slots(scene: Scene):
    """The chains' step layout (F, L): joint mask, each step's column of q (0 where none), and
    each column's flat step index (J,) into F * L."""
    col = scene_chains(scene).fingers.finger_col
    flat = np.full(int(col.max()) + 1, -1)
    flat[col[col >= 0]] = np.flatnonzero(col >= 0)
    return col >= 0, np.maximum(col, 0), flat


def _norms(e):
    return jnp.sqrt(_sum_last(e * e))  # (..., F)


# Over the few starts S, selections and reductions are written out: elementwise code, which
# fuses on a GPU, where a reduction or gather would be a kernel of its own.
def _solved(err, tolerance):
    """(S, F) -> (F,): the finger is solved by some start."""
    return functools.reduce(jnp.logical_or, [x <= tolerance for x in err])


def _pick(x, which):
    """x (S, F, ...), which (S, F) one-hot -> (F, ...) at the chosen start."""
    out = x[0]
    for s in range(1, len(x)):
        out = jnp.where(which[s].reshape(which.shape[1:] + (1,) * (x.ndim - 2)), x[s], out)
    return out


def _first_of(mask):
    """(S, F) -> (S, F) one-hot of the first start where mask holds."""
    seen = jnp.zeros_like(mask[0])
    out = []
    for m_s in mask:
        out.append(m_s & ~seen)
        seen = seen | m_s
    return jnp.stack(out)


def _record(err, q, err_rec, q_rec):
    """Each finger's best point of the first descents so far: err (S, F) is inf where a start
    was restarted; the first start among equals. Returns (err_rec (F,), q_rec (F, L))."""
    best = _first_of(err <= functools.reduce(jnp.minimum, list(err)))
    cand_err, cand_q = _pick(err, best), _pick(q, best)
    take = cand_err < err_rec
    return jnp.minimum(cand_err, err_rec), jnp.where(take[:, None], cand_q, q_rec)


class _Problem(NamedTuple):
    """One IK problem on the chains' steps (F, L), constant over the iterations."""

    scene: Scene
    is_joint: jax.Array  # (F, L) bool: the step is a finger joint
    fixed: jax.Array  # (F, L) the other steps' values (qpos_base)
    root: tuple  # base_pose of qpos_base
    targets: jax.Array  # (F, 3) m
    lo: jax.Array  # (F, L) joint limits on the steps (0 off the joints)
    hi: jax.Array
    draws: jax.Array  # (iterations, S, F, L) restart draws in [0, 1)
    iterations: int
    tolerance: float

    def evaluate(self, qs):
        """(S, F, L) -> tip errors (S, F, 3), Jacobian columns (S, F, L, 3)."""
        def one(qs):
            tip, c = chain_tips(self.scene, self.root, jnp.where(self.is_joint, qs, self.fixed))
            return self.targets - tip, jnp.where(self.is_joint[..., None], c, 0.0)

        return jax.vmap(one)(qs)


class _Carry(NamedTuple):
    """The damped least-squares descent's loop carry (S starts, F fingers, L steps)."""

    it: jax.Array  # () iterations done
    q: jax.Array  # (S, F, L) the current points
    e: jax.Array  # (S, F, 3) their tip errors, m
    c: jax.Array  # (S, F, L, 3) their Jacobian columns
    lam: jax.Array  # (S, F) damping
    rejected: jax.Array  # (S, F) int32 consecutive rejected steps
    fresh: jax.Array  # (S, F) bool: still on the first descent from its start
    rec: tuple  # (err (F,), q (F, L)): the best point of the first descents
    first: jax.Array  # () int32 iterations until solved (the cap if never)


def _running(p: _Problem, s: _Carry):
    return (s.it < p.iterations) & ~jnp.all(_solved(_norms(s.e), p.tolerance))


def _iterate(p: _Problem, s: _Carry) -> _Carry:
    """One damped step of every (start, finger); a finger stuck in a local minimum (often
    against two limits) restarts from a random configuration."""
    err = _norms(s.e)
    dq = _bounded_step(s.c, s.e, s.lam, s.q, p.lo, p.hi)
    restart = (s.rejected >= _STALL) & ~_solved(err, p.tolerance)[None, :]  # (S, F)
    q_try = jnp.where(restart[..., None], p.lo + p.draws[s.it] * (p.hi - p.lo), s.q + dq)
    q_try = jnp.clip(q_try, p.lo, p.hi)  # again: q + (clip(q + dq) - q) can round past a limit
    e_try, c_try = p.evaluate(q_try)
    better = _norms(e_try) < err  # (S, F)
    accept = better | restart
    q = jnp.where(accept[..., None], q_try, s.q)
    e = jnp.where(accept[..., None], e_try, s.e)
    c = jnp.where(accept[..., None, None], c_try, s.c)
    lam = jnp.where(restart, _LAMBDA0, jnp.where(better, s.lam * 0.5, s.lam * 4.0))
    lam = jnp.clip(lam, _LAMBDA_MIN, _LAMBDA_MAX)
    rejected = jnp.where(accept, 0, s.rejected + 1)
    fresh = s.fresh & ~restart
    err = _norms(e)
    rec = _record(jnp.where(fresh, err, jnp.inf), q, *s.rec)
    first = jnp.where(jnp.all(_solved(err, p.tolerance)) & (s.first == p.iterations),
                      s.it + 1, s.first)
    return _Carry(s.it + 1, q, e, c, lam, rejected, fresh, rec, first)


def solve_fingertips(scene: Scene, qpos_base: jax.Array, targets: jax.Array, q0: jax.Array,
                     iterations: int, tolerance: float) -> IKResult:
    """Solve one problem: targets (F, 3) world tip positions from q0 (J,), every other joint
    at qpos_base (nq,); pure JAX.

    The solver works on the chains' steps (F, L): finger k's joints are the joint steps of row
    k, so the F fingers are solved as one batch of 3-D problems (from S = 2 starts: q0 and
    mid-range); steps without a finger joint hold their qpos_base value and have zero Jacobian
    columns.
    """
    dtype = targets.dtype
    is_joint, col, flat = _slots(scene)
    lo_j, hi_j = _limits(scene, dtype)
    lo, hi = (jnp.where(is_joint, x[col], 0.0) for x in (lo_j, hi_j))  # (F, L)
    q0 = jnp.clip(q0.astype(dtype), lo_j, hi_j)
    starts = jnp.stack([jnp.where(is_joint, q0[..., col], 0.0), (lo + hi) / 2])  # (S, F, L)
    S, F, L = starts.shape
    # restart draws, one table for every problem (a result does not depend on the batch) and
    # drawn outside the loop: the random bits generator is a loop of its own, a kernel launch
    # and a host sync per round on a GPU
    draws = jax.random.uniform(jax.random.PRNGKey(_RESTART_SEED), (max(iterations, 1), S, F, L),
                               dtype)
    p = _Problem(scene=scene, is_joint=is_joint, root=base_pose(scene, qpos_base),
                 fixed=step_values(scene, qpos_base, jnp.zeros(len(flat), dtype)),
                 targets=targets, lo=lo, hi=hi, draws=draws, iterations=iterations,
                 tolerance=tolerance)
    e0, c0 = p.evaluate(starts)
    err0 = _norms(e0)
    rec0 = _record(err0, starts, jnp.full(F, jnp.inf, dtype), starts[0])
    # iterations until solved: 0 when a start already meets the tolerance, the cap if never
    first0 = jnp.where(jnp.all(_solved(err0, tolerance)), 0, iterations).astype(jnp.int32)
    s0 = _Carry(0, starts, e0, c0, jnp.full((S, F), _LAMBDA0, dtype), jnp.zeros((S, F), jnp.int32),
                jnp.ones((S, F), bool), rec0, first0)
    s = jax.lax.while_loop(functools.partial(_running, p), functools.partial(_iterate, p), s0)
    err = _norms(s.e)  # (S, F)
    # a solved finger takes the first start (q0 before mid-range) that meets the tolerance: the
    # answer stays near q0 and does not hinge on float noise between two solved starts. An
    # unsolved one (unreachable target) takes the best point of the descents from q0 and
    # mid-range, not of the random restarts, so nearby targets get nearby answers
    first_ok = _first_of(err <= tolerance)  # (S, F)
    ok_f = _solved(err, tolerance)
    err_rec, q_rec = s.rec
    q_best = jnp.where(ok_f[:, None], _pick(s.q, first_ok), q_rec).reshape(F * L)[flat]
    tip_err = jnp.where(ok_f, _pick(err, first_ok), err_rec)
    residual = jnp.max(tip_err)
    return IKResult(q=q_best, residual=residual, iterations=s.first,
                    converged=residual <= tolerance, tip_error=tip_err)


def _check_array(x, name: str, shape_tail: tuple[int, ...]) -> np.ndarray:
    shape = f"(B, {', '.join(map(str, shape_tail))})"
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise InputError(f"{name} must be a float array of shape {shape}") from e
    if a.ndim != 1 + len(shape_tail) or a.shape[1:] != shape_tail or a.shape[0] < 1:
        raise InputError(f"{name} must have shape {shape} with B >= 1, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} must be finite (no NaN or inf)")
    return a


@functools.lru_cache(maxsize=16)
def _compiled_solve_ik(scene: Scene, iterations: int, tolerance: float):
    qbase = jnp.asarray(scene.home_qpos)

    def one(targets, q0):
        return solve_fingertips(scene, qbase.astype(targets.dtype), targets, q0, iterations,
                                tolerance)

    return xla.jit(jax.vmap(one), stage=False)


def solve_ik(scene: Scene, targets, q0=None, cfg: GraspConfig | None = None) -> IKResult:
    """Batched fingertip IK with every non-finger joint at the `home` keyframe.

    Args:
      scene: from load_scene().
      targets: (B, F, 3) world positions for the tip sites (scene.hand.fingers order), m: F = 5
        on the DexHand.
      q0: (B, J) start (scene.hand.joint_names order), rad; default the home finger pose (J = 21
        on the DexHand).
      cfg: uses cfg.ik_iterations (cap) and cfg.ik_tolerance (m).
    Returns:
      IKResult with q (B, J), residual (B,), iterations (B,), converged (B,), tip_error (B, F).
    """
    cfg = GraspConfig() if cfg is None else cfg
    hand = scene.hand
    t = _check_array(targets, "targets", (hand.n_fingers, 3))
    if q0 is None:
        q = np.broadcast_to(scene.home_fingers, (t.shape[0], hand.n_joints))
    else:
        q = _check_array(q0, "q0", (hand.n_joints,))
        if q.shape[0] != t.shape[0]:
            raise InputError(
                f"q0 must have the batch size of targets ({t.shape[0]}), got {q.shape[0]}")
    fn = _compiled_solve_ik(scene, cfg.ik_iterations, cfg.ik_tolerance)
    dtype = jnp.zeros(()).dtype
    return fn(jnp.asarray(t, dtype), jnp.asarray(q, dtype))
