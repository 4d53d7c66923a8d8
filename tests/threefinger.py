"""A three-finger hand the package does not ship, written by the tests (tests/test_own_hand.py):
two fingers ("left", "right") opposing one thumb, capsule links, position actuators on every
joint. `hand_xml` writes variants of it that a hand reader must refuse."""

import pathlib

_FINGER = """
        <body name="{f}_base" pos="0.018 {y} 0.1">
          <joint name="{f}_pitch" class="curl"/>
          <geom fromto="0 0 0 0 0 0.054" mass="0.06"/>
          <body name="{f}_middle" pos="0 0 0.054">
            <joint name="{f}_flexor" class="curl"/>
            <geom fromto="0 0 0 0 0 0.0384" mass="0.04"/>
            <body name="{f}_distal" pos="0 0 0.0384">
              <joint name="{f}_dip" class="curl"/>
              <geom size="0.012" fromto="0 0 0 0 0 0.022" mass="0.03"/>
              <site name="{f}_tip" pos="0 0 0.022"/>
            </body>
          </body>
        </body>"""

_HAND = """<mujoco model="three">
  <compiler angle="radian" autolimits="true"/>
  <default>
    <default class="hand">
      <joint type="hinge" damping="0.5" armature="0.01"/>
      <position kp="6" forcerange="-2 2" inheritrange="1"/>
      <geom type="capsule" size="0.0098" contype="1" conaffinity="0" condim="6"
        friction="1 0.1 0.1" solref="-10000 -200" solimp="0.99 0.999 0.001"/>
      <default class="curl"><joint axis="0 1 0" range="0 1.6"/></default>
      <default class="thumb">
        <joint axis="0 -1 0" range="0 1.3" damping="0.7"/>
        <position kp="12" forcerange="-3 3"/>
      </default>
      <default class="wrist">
        <joint type="slide" damping="500" armature="0"/>
        <position kp="20000" forcerange="-1000 1000" inheritrange="1"/>
      </default>
    </default>
  </default>
  <worldbody>
    <body name="wrist" childclass="hand" gravcomp="1">
      <inertial pos="0 0 0" mass="0.3" diaginertia="4e-4 4e-4 4e-4"/>
      <joint name="wrist_x" class="wrist" axis="1 0 0" range="-0.5 0.5"/>
      <joint name="wrist_y" class="wrist" axis="0 1 0" range="-0.5 0.5"/>
      <joint name="wrist_z" class="wrist" axis="0 0 1" range="0 1"/>
      <body name="palm" quat="0 1 0 0">
        <geom name="palm" type="box" size="0.025 0.045 0.05" pos="-0.01 0 0.045" mass="1.5"/>
        <body name="thumb_base" pos="0.0556 0 0.0053">
          <joint name="thumb_pitch" class="thumb"/>
          <geom fromto="0 0 0 0.0466 0 0.0217" mass="0.06"/>
          <body name="thumb_middle" pos="0.0466 0 0.0217">
            <joint name="thumb_flexor" class="thumb"/>
            <geom fromto="0 0 0 0.0383 0 0.0179" mass="0.045"/>
            <body name="thumb_distal" pos="0.0383 0 0.0179">
              <joint name="thumb_dip" class="thumb"/>
              <geom size="0.012" fromto="0 0 0 0.0199 0 0.0093" mass="0.03"/>
              <site name="thumb_tip" pos="0.0199 0 0.0093"/>
            </body>
          </body>
        </body>{left}{right_in_palm}
      </body>{right_off_palm}
    </body>
  </worldbody>
  <actuator>
{actuators}
  </actuator>
</mujoco>
"""

TIPS = ["left_tip", "right_tip", "thumb_tip"]


def hand_xml(path: pathlib.Path, *, drop_site: str | None = None,
             unactuated: str | None = None, right_off_palm: bool = False) -> pathlib.Path:
    """Write the hand to `path` and return it. drop_site: a tip site left out; unactuated: a
    finger whose joints get no actuators; right_off_palm: the right finger hangs from the
    wrist, not the palm."""
    right = _FINGER.format(f="right", y=-0.025)
    acts = [f'    <position name="{j}" joint="{j}" class="wrist"/>'
            for j in ("wrist_x", "wrist_y", "wrist_z")]
    for f in ("thumb", "left", "right"):
        if f != unactuated:
            acts += [f'    <position name="{f}_{j}" joint="{f}_{j}" '
                     f'class="{"thumb" if f == "thumb" else "hand"}"/>'
                     for j in ("pitch", "flexor", "dip")]
    text = _HAND.format(left=_FINGER.format(f="left", y=0.025),
                        right_in_palm="" if right_off_palm else right,
                        right_off_palm=right if right_off_palm else "",
                        actuators="\n".join(acts))
    if drop_site is not None:
        text = "\n".join(s for s in text.splitlines() if f'site name="{drop_site}"' not in s)
    path.write_text(text)
    return path
