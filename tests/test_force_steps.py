"""The force test as steps of a rollout's loop (sim/force_sequential.py) against the six parallel
copies of sim/force_test.py's force_test, on test_wrench's box resting on a table (a known
answer: it slides at mu m g, lifts at m g, and the table holds any push down)."""

import dataclasses
import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from mujoco import mjx

import mjxgrasp as mg
from mjxgrasp.batch import engines
from mjxgrasp.errors import ConfigError
from mjxgrasp.metrics.wrench import phase_steps
from mjxgrasp.sim.force_test import force_test
from mjxgrasp.sim import force_sequential as fst

from test_wrench import CAP, MASS, MU, G, SLIP, STEPS, settled_box

T0 = 20  # steps of the "rollout" before the test: the box held still on the table


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Carry:
    d: mjx.Data
    n: jax.Array  # rollout steps taken
    replace = dataclasses.replace


@pytest.fixture(scope="module")
def box():
    m, d, body = settled_box()
    scene = types.SimpleNamespace(object_qpos=0, object_body=body, wrist_qpos=[0, 1, 2])
    return m, d, scene


@pytest.fixture(scope="module")
def layouts(box):
    """mu -> the sequential loop's (margin, passed, rollout steps, per-step outputs) and the
    parallel copies' (margin, passed) from the loop's state after its T0 rollout steps, at
    sliding friction mu; a required force of 0.25 m g. One compile of each (mu is traced)."""
    m0, d, scene = box
    cfg = mg.GraspConfig(protocol="paper", force_steps=STEPS, force_slip=SLIP,
                         force_required=0.25, force_cap=CAP / (MASS * G))

    def inputs(s, t):
        return s.d, s.d.ctrl, jnp.zeros(3)

    def after(s, t, d_new, ctrl, force):
        return s.replace(d=d_new, n=s.n + 1), d_new.qpos[:3]

    def model(mu):
        return m0.replace(geom_friction=m0.geom_friction.at[:, 0].set(mu))

    @jax.jit
    def loop(mu, on):
        s, fs, ys = fst.with_force_test(scene, cfg, model(mu), T0, Carry(d, jnp.int32(0)),
                                         inputs, after, lambda s: jnp.array(True), on)
        return fs.margin, fs.passed, s.n, ys, fs.start

    @jax.jit
    def parallel(mu, start):
        return force_test(model(mu), d.replace(**start), scene.object_body, lambda q: q[:3],
                          0.25 * MASS * G, CAP, STEPS, SLIP)

    def run(mu, on=True):
        margin, passed, n, ys, start = loop(jnp.float32(mu), jnp.asarray(on))
        ref = parallel(jnp.float32(mu), start)
        return (*(np.asarray(a) for a in (margin, passed)), int(n), np.asarray(ys),
                *(np.asarray(a) for a in ref))

    return run


@pytest.mark.slow  # the sequential force layout compiles a rollout of its own
def test_sequential_margins_are_the_parallel_copies(layouts):
    margin, passed, n, ys, ref_margin, ref_passed = layouts(MU)
    assert n == T0 and ys.shape == (T0, 3)  # the rollout's carry is kept from the test
    np.testing.assert_allclose(margin, ref_margin, rtol=1e-5)
    np.testing.assert_array_equal(passed, ref_passed)
    # and the known answer, within test_wrench's bound of the ramp's rate
    rise, hold, ramp = phase_steps(STEPS)
    rate = (CAP - 0.25 * MASS * G) / (ramp / 240)
    bias = (6 * MASS * SLIP) ** (1 / 3) * rate ** (2 / 3)
    assert np.all(margin[:4] > MU * MASS * G - 0.3) and np.all(margin[:4] < MU * MASS * G + bias)
    assert MASS * G - 0.3 < margin[4] < MASS * G + bias and margin[5] == pytest.approx(CAP)
    assert passed.all()


@pytest.mark.slow  # the sequential force layout compiles a rollout of its own
def test_a_required_force_above_friction_fails_in_both(layouts):
    mu = 0.25 / 1.2  # the required 0.25 m g is 1.2 x the friction limit
    margin, passed, _, _, ref_margin, ref_passed = layouts(mu)
    np.testing.assert_allclose(margin, ref_margin, rtol=1e-5)
    np.testing.assert_array_equal(passed, ref_passed)
    assert not passed[:4].any() and passed[5]
    assert np.all(margin[:4] <= 0.25 * MASS * G * (1 + 1e-5))


@pytest.mark.slow  # the sequential force layout compiles a rollout of its own
def test_force_off_runs_no_test_step(layouts):
    margin, passed, n, _, _, _ = layouts(MU, on=False)
    assert n == T0 and not margin.any() and not passed.any()


def test_force_index_walks_the_six_directions():
    t = jnp.arange(T0, T0 + 6 * STEPS)
    j, k = fst.force_index(t, T0, STEPS)
    np.testing.assert_array_equal(np.asarray(j), np.repeat(np.arange(6), STEPS))
    np.testing.assert_array_equal(np.asarray(k), np.tile(np.arange(STEPS), 6))
    nxt = fst.force_next(jnp.int32(T0 + 7), T0, STEPS, jnp.int32(0), jnp.array(True))
    assert int(nxt) == T0 + STEPS  # a slip ends the direction


def resolve_force_layout(cfg):
    return engines.resolve(cfg)[1]


def test_force_layout_resolves_and_refuses_warp():
    """Each engine resolves "auto" to the layout it runs (MJX-JAX on the CPU: sequential; warp
    and MuJoCo C: parallel); sequential on warp is refused by the config."""
    assert jax.default_backend() == "cpu"
    cfg = mg.GraspConfig(impl="jax")
    assert resolve_force_layout(cfg).force_layout == "sequential"
    assert resolve_force_layout(cfg.replace(force_layout="parallel")).force_layout == "parallel"
    assert resolve_force_layout(mg.GraspConfig(impl="warp")).force_layout == "parallel"
    assert resolve_force_layout(mg.GraspConfig(impl="c")).force_layout == "parallel"
    with pytest.raises(ConfigError, match="force_layout"):
        mg.GraspConfig(impl="warp", force_layout="sequential")
    with pytest.raises(ConfigError, match="force_layout"):
        mg.GraspConfig(force_layout="both")
