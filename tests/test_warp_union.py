"""sim/warp_union.py: the union model of many (object, scale) groups. Its per-world rows,
written into a copy of the union that MuJoCo C steps (unused slots switched off there, as
geom_dataid -1 switches them off in MuJoCo Warp), give each group's own scene: the same checks
through the whole fc schedule (to round-off). And sim/engines/base.cut_first is the
per-check stop rule of engines/base.cut_at_stop, vectorised."""

import copy
import dataclasses
import pathlib

import mujoco
import numpy as np
import pytest

import mjxgrasp as mg
from pose_fixtures import EXAMPLE_CFG as CFG, example_groups
from mjxgrasp.batch import poses as bp
from mjxgrasp.errors import SceneError
from mjxgrasp.grasp import schedule
from mjxgrasp.metrics import fc
from mjxgrasp.sim import c_worlds, warp_union
from mjxgrasp.sim.engines.base import cut_at_stop, cut_first

pytestmark = pytest.mark.xdist_group("poses")


def _scenes(g):
    parts = bp.groups(g)
    return parts, [bp.scene_of("fourfinger", g.obj_path[i[0]], g.obj_scale[i[0]], CFG)
                   for i in parts]


def _c_copy(u: warp_union.Union, j: int) -> mujoco.MjModel:
    """The union with group j's rows, for MuJoCo C (unused slots: no collisions)."""
    m = copy.copy(u.mj_model)
    rows = {f: u.rows[f][j] for f in warp_union.FIELDS}
    unused = u.slots[rows["geom_dataid"][u.slots] < 0]
    for f, v in rows.items():
        if f == "geom_dataid":
            v = np.where(v < 0, m.geom_dataid, v)
        getattr(m, f)[:] = v.reshape(getattr(m, f).shape)
    m.geom_contype[unused] = 0
    m.geom_conaffinity[unused] = 0
    return m


def test_union_rows_step_as_each_groups_own_scene(tmp_path):
    g = example_groups(tmp_path)
    parts, scenes = _scenes(g)
    assert len(scenes) == 4 and len({len(s.object_geoms) for s in scenes}) > 1
    u = warp_union.build(scenes)
    assert len(u.slots) == max(len(s.object_geoms) for s in scenes)
    assert (u.rows["geom_dataid"][:, u.slots] < 0).any()  # a group with fewer pieces
    holds = lambda ref, p: bool(fc.holds(ref, p))  # noqa: E731
    for j, (idx, s) in enumerate(zip(parts, scenes)):
        grasps = bp.prepare(g.take(idx[:1]), s)
        sch = schedule.build(s, grasps, np.arange(1))
        sch = dataclasses.replace(sch, force=sch.force[:, :2])  # two directions: -x, +x
        x = c_worlds.world_inputs(sch, 0)
        out = []
        # what only MuJoCo C reads, not MuJoCo Warp: the solver's scale (meaninertia), the
        # constant mass matrix of a simple body (dof_M0) and the bodies' geom trees (mid-phase;
        # the union's object body has more geoms)
        mu, mg_ = _c_copy(u, j), copy.copy(s.mj_model)
        mu.stat.meaninertia = mg_.stat.meaninertia
        mu.dof_M0[:] = mg_.dof_M0
        for m in (mu, mg_):
            m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_MIDPHASE)
        for m, sc in ((mg_, s), (mu, u.scene)):
            gc = c_worlds.group_constants(sc, sch, True)
            d, e = mujoco.MjData(m), mujoco.MjData(m)
            out.append(c_worlds.run_world(m, d, e, x, gc, holds))
        # bit for bit on the boxes; the cylinder's 64-vertex hull collides to round-off (1e-15
        # m): a wrong row (a mass, an inertia, a frame) moves the object by 1e-4 m in one step
        for k in ("checks", "approach_qpos"):
            np.testing.assert_allclose(out[1][k], out[0][k], rtol=0, atol=1e-12,
                                       err_msg=f"{s.piece_files[0]} {k}")


def test_union_refuses_scenes_of_other_settings(tmp_path):
    g = example_groups(tmp_path)
    _, scenes = _scenes(g)
    other = bp.scene_of("fourfinger", g.obj_path[0], 1.0,
                        dataclasses.replace(CFG, noslip_iterations=0))
    with pytest.raises(SceneError, match="differ"):
        warp_union.build([scenes[0], other])


def test_cut_first_is_the_per_check_stop_rule():
    rng = np.random.default_rng(3)
    W, D, C = 9, 6, 10
    checks = rng.normal(size=(W, D, C, 7))
    bad = rng.uniform(size=(W, D, C)) < 0.05
    ok = rng.uniform(size=(W, D, C)) < 0.85
    table = {checks[w, k, c].tobytes(): ok[w, k, c]
             for w in range(W) for k in range(D) for c in range(C)}
    want = cut_at_stop(np.zeros((W, 7)), checks, bad, lambda r, p: table[p.tobytes()])
    got = cut_first(checks, bad, ok)
    assert np.array_equal(want[0], got[0]) and np.array_equal(want[1], got[1])
    assert got[1].any() and (~ok).any(axis=-1).any()
