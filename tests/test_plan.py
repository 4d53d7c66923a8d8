"""grasp/plan.py: the rounds that choose among several candidate depths give the plan of solving
every depth's whole line (the straightforward algorithm, written out here as the reference)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import mjxgrasp as mg
from mjxgrasp.batch.stages import compiled_plan, plan_config
from mjxgrasp.grasp import plan as gp
from mjxgrasp.grasp import planner
from mjxgrasp.model.scene import resting_object_qpos
from mjxgrasp.xla import jit


def _every_depth_whole_line(scene, cfg, size):
    """The plan at the first depth whose pre-grasp and contact IK converge (else the smallest
    larger residual), every depth's pre-grasp and all its line's points solved: (plan, path
    without the squeeze (N_WAYPOINTS + 1, J))."""
    scene = planner.strategy_scene(scene, cfg.grasp_strategy)
    dt = size.dtype
    qbase = jnp.asarray(scene.home_qpos, dt)
    qbase = qbase.at[scene.wrist_qpos].set(planner.plan_grasp(scene, size, cfg)["wrist"])
    qbase = qbase.at[scene.object_qpos:scene.object_qpos + 7].set(resting_object_qpos(size))

    def attempt(depth):
        plan = planner.plan_grasp(scene, size, cfg, depth)
        pre = gp._ik(scene, cfg, qbase, plan["pregrasp"], plan["q_open"])
        line = jax.vmap(lambda t: gp._ik(scene, cfg, qbase, t, pre.q))(gp._line(plan, dt))
        return plan, pre, line

    depths = jnp.asarray(planner.plan_depths(scene, cfg), dt)
    plans, pres, lines = jax.vmap(attempt)(depths)
    ok = pres.converged & lines.converged[:, -1]
    err = jnp.maximum(pres.residual, lines.residual[:, -1])
    k = jnp.where(jnp.any(ok), jnp.argmax(ok), jnp.argmin(err))
    path = jnp.concatenate([pres.q[k][None], lines.q[k]])
    return jax.tree_util.tree_map(lambda x: x[k], plans), path


@pytest.mark.slow
def test_depth_rounds_give_the_whole_line_plan():
    scene = mg.load_scene()
    cfg = plan_config(mg.GraspConfig(grasp_strategy="thumb_over"))
    assert len(planner.plan_depths(scene, cfg)) > 1  # the rounds are what is tested
    rng = np.random.default_rng(3)
    size = np.stack([rng.uniform(0.03, 0.12, 8), rng.uniform(0.098, 0.218, 8),
                     rng.uniform(0.15, 0.21, 8)], axis=1).astype(np.float32)
    size[0] = mg.CRACKER_BOX_SIZE
    # these 8 worlds: 4 take the first depth, 1 the second, 3 solve none (the smallest error)
    plan, path, _ = compiled_plan(scene, cfg)(size)
    ref_plan, ref_path = jit(jax.vmap(lambda s: _every_depth_whole_line(scene, cfg, s)))(size)
    # the same depth chosen in every world, and the same IK answers along its line
    np.testing.assert_allclose(np.asarray(plan["contact"]), np.asarray(ref_plan["contact"]),
                               atol=1e-6)
    np.testing.assert_allclose(np.asarray(path)[:, :-1], np.asarray(ref_path), atol=1e-5)
