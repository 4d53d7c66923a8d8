"""The six-axis force ramp on a scene with a known answer: a box resting on a table.

With Coulomb friction mu, a 1 kg box slides once a horizontal push exceeds mu m g, lifts once an
upward pull exceeds m g, and the table holds any downward push: the ramp must find those margins
(up to the bias of a finite ramp rate, wrench.py) and the pass bits must follow the required force.
"""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from mjxgrasp.metrics.wrench import DIRECTION_VECTORS, FORCE_DIRECTIONS, force_profile, phase_steps
from mjxgrasp.sim.force_test import force_test

MU, MASS, G = 0.5, 1.0, 9.81
XML = f"""
<mujoco>
  <option timestep="{1 / 240}" integrator="implicitfast" cone="elliptic"/>
  <worldbody>
    <geom name="table" type="plane" size="1 1 0.1" friction="{MU} 0.005 0.0001" condim="3"/>
    <body name="box" pos="0 0 0.05">
      <freejoint/>
      <geom type="box" size="0.05 0.05 0.05" mass="{MASS}" friction="{MU} 0.005 0.0001" condim="3"/>
    </body>
  </worldbody>
</mujoco>
"""
STEPS, SLIP, CAP = 480, 0.002, 2.0 * MASS * G


def settled_box():
    """(MJX model, Data of the box settled on the table, the box's body id)."""
    mc = mujoco.MjModel.from_xml_string(XML)
    dc = mujoco.MjData(mc)
    for _ in range(240):  # settle onto the table
        mujoco.mj_step(mc, dc)
    return mjx.put_model(mc), mjx.put_data(mc, dc), mc.body("box").id


@pytest.fixture(scope="module")
def box():
    m, d, body = settled_box()
    fn = jax.jit(lambda req: force_test(m, d, body, lambda q: q[:3], req, CAP, STEPS, SLIP))
    return fn


def test_profile_rises_holds_and_ramps():
    rise, hold, ramp = phase_steps(STEPS)
    assert rise + hold + ramp == STEPS
    f = np.asarray(force_profile(jnp.arange(STEPS), STEPS, 3.0, 10.0))
    assert np.all(np.diff(f) >= -1e-6)
    np.testing.assert_allclose(f[rise - 1:rise + hold], 3.0, rtol=1e-6)
    assert f[-1] == pytest.approx(10.0)


@pytest.mark.slow  # the box-only force-test rollout compiles (about 20 s)
def test_margins_match_friction_weight_and_table(box):
    margin, passed = (np.asarray(a) for a in box(0.25 * MASS * G))
    assert FORCE_DIRECTIONS == ("+x", "-x", "+y", "-y", "+z", "-z")
    assert DIRECTION_VECTORS.shape == (6, 3)
    # rate of the ramp after the hold, N/s, and the slip-detection bias bound of wrench.py
    rise, hold, ramp = phase_steps(STEPS)
    rate = (CAP - 0.25 * MASS * G) / (ramp / 240)
    bias = (6 * MASS * SLIP) ** (1 / 3) * rate ** (2 / 3)
    horizontal = margin[:4]
    assert np.all(horizontal > MU * MASS * G - 0.3), horizontal
    assert np.all(horizontal < MU * MASS * G + bias), (horizontal, bias)
    assert MASS * G - 0.3 < margin[4] < MASS * G + bias, margin[4]
    assert margin[5] == pytest.approx(CAP)  # the table holds a downward push
    assert passed.all()


@pytest.mark.slow  # the box-only force-test rollout compiles (about 20 s)
def test_required_force_above_friction_fails_horizontally(box):
    margin, passed = (np.asarray(a) for a in box(1.2 * MU * MASS * G))
    assert not passed[:4].any()
    assert np.all(margin[:4] <= 1.2 * MU * MASS * G * (1 + 1e-5))
    assert passed[5]  # pushing down into the table still holds
