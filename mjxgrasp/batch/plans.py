"""The plans of a batch's worlds, each distinct grasp planned once.

A world's plan (the planner and its IK: batch/stages.compiled_plan) depends on its object size,
its grasp parameters and the config's PLAN_FIELDS, not on its seed: a study of sizes x seeds
plans each size once. `WorldPlans` finds the distinct (size, params) rows of a batch (bit for
bit), plans them in the plan stage's compiled calls (padded with repeats of real rows, as every
call is) as the worlds ask for them, and hands each world its distinct row's plan. A plan is
computed per row of a vmapped program, so it is the same whichever rows share its call: the
results are those of planning every world.

Every engine takes its plans here, through the batch (worlds.Batch.plans): MJX-JAX and warp
per simulation call (engines/mjx.py), impl c per chunk of worlds while MuJoCo C steps the
chunks before (engines/c.py).
"""

from __future__ import annotations

import jax
import numpy as np

from mjxgrasp.batch.sharding import mesh_size, place
from mjxgrasp.batch.stages import compiled_plan, plan_config
from mjxgrasp.batching import bucket_size, pad_index, plan_chunk
from mjxgrasp.config import GraspConfig
from mjxgrasp.model.scene import Scene


def plan_rows(n: int, mesh) -> int:
    """Rows of one call of the planning stage for n rows (a bucket size): per device at most
    batching.plan_chunk, so that one compiled shape serves every larger batch."""
    per, c = n // mesh_size(mesh), plan_chunk(jax.default_backend())
    return per if per <= c or per % c else c


def plan_calls(scene: Scene, size: np.ndarray, cfg: GraspConfig, mesh,
               params: np.ndarray | None = None):
    """Yield (rows (k,) int, plan_and_solve of those rows) for each call of the planning stage
    on every row of size (n, 3) (n a bucket size), plan_rows(n) rows per device a call. Each
    call takes the next rows of every device's block, so the result keeps the block layout. A
    call is made when its item is asked for."""
    fn = compiled_plan(scene, plan_config(cfg), mesh, params is not None)

    def call(ix):
        rows = (size,) if params is None else (size, params.astype(size.dtype))
        return fn(*(place(r if ix is None else r[ix], mesh, True) for r in rows))

    n_dev = mesh_size(mesh)
    per = size.shape[0] // n_dev
    c = plan_rows(size.shape[0], mesh)
    if c == per:
        yield np.arange(size.shape[0]), call(None)
        return
    blocks = np.arange(size.shape[0]).reshape(n_dev, per)
    for i in range(0, per, c):
        ix = blocks[:, i:i + c].ravel()
        yield ix, call(ix)


def _plan(scene: Scene, size: np.ndarray, cfg: GraspConfig, mesh, as_numpy: bool = False,
          params: np.ndarray | None = None):
    """plan_and_solve of every row of size (n, 3) (n a bucket size), no row shared: the calls
    of plan_calls put together in row order (as_numpy: on the host). The reference that
    WorldPlans is checked against."""
    parts = list(plan_calls(scene, size, cfg, mesh, params))
    if len(parts) == 1:
        out = parts[0][1]
        return jax.tree_util.tree_map(np.asarray, out) if as_numpy else out
    order = np.argsort(np.concatenate([ix for ix, _ in parts]))
    cat = np.concatenate if as_numpy else jax.numpy.concatenate
    return jax.tree_util.tree_map(lambda *xs: cat(xs)[order], *[out for _, out in parts])


def distinct_rows(size: np.ndarray, params: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(first (u,) int, grasp (B,) int): the first world of each distinct (size, params) row, in
    order of appearance, and each world's index into them. Rows are compared bit for bit."""
    rows = size if params is None else np.concatenate([size, params.astype(size.dtype)], axis=1)
    rows = np.ascontiguousarray(rows)
    keys = rows.view(np.dtype((np.void, rows.dtype.itemsize * rows.shape[1]))).ravel()
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return first[order], rank[inverse.ravel()]


class WorldPlans:
    """The plans (plan, path, IK summary) of every world of size (B, 3), each distinct (size,
    params) row planned once, lazily: `of(rows)` plans what those worlds need and not yet
    planned (with one device, in call order; with several, all at the first ask).

    size: (B, 3) in the plan's dtype; params: (B, P) or None; mesh: the local devices (None:
    the default device)."""

    def __init__(self, scene: Scene, size: np.ndarray, cfg: GraspConfig, mesh,
                 params: np.ndarray | None = None):
        self.first, self.grasp = distinct_rows(size, params)
        u = self.first.size
        n = bucket_size(u, mesh_size(mesh))
        src = self.first[pad_index(u, n)]  # the distinct rows, then repeats: n rows to plan
        self.call_rows = plan_rows(n, mesh)  # rows of one plan call (its compiled shape)
        self._calls = plan_calls(scene, size[src], cfg, mesh,
                                 None if params is None else params[src])
        self._lazy = mesh_size(mesh) == 1
        self._n = n
        self._done = np.zeros(n, bool)
        self._tree = None  # numpy plans of the n planned rows, filled call by call
        self.calls = 0  # plan-stage calls made so far

    @property
    def distinct(self) -> int:
        """How many distinct grasps the batch holds (plans it computes)."""
        return int(self.first.size)

    def _pull(self) -> None:
        ix, out = next(self._calls)
        self.calls += 1
        out = jax.tree_util.tree_map(np.asarray, out)
        if self._tree is None:
            self._tree = jax.tree_util.tree_map(
                lambda a: np.zeros((self._n,) + a.shape[1:], a.dtype), out)
        for full, part in zip(jax.tree_util.tree_leaves(self._tree),
                              jax.tree_util.tree_leaves(out)):
            full[ix] = part
        self._done[ix] = True

    def of(self, rows: np.ndarray):
        """The plans of worlds `rows` (k,) as numpy arrays (k, ...), planning what is missing."""
        need = self.grasp[np.asarray(rows)]
        while not (self._done[need] if self._lazy else self._done).all():
            self._pull()
        return jax.tree_util.tree_map(lambda a: a[need], self._tree)
