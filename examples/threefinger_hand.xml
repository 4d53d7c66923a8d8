<!--
  A three-finger hand for mjxgrasp's "Your own hand" (docs/hands.md): two fingers ("left",
  "right") opposing one thumb, capsule links, one position actuator per joint. No table, object
  or keyframe: load_scene(hand=...) adds the project's.

  What mjxgrasp needs of a hand MJCF (and checks in hand_from_mjcf):
  - three slide joints along world x, y, z above the palm (the wrist), each with a <position>
    actuator; the palm hanging below them, here inverted (quat "0 1 0 0") so the fingers point
    down at the object;
  - per finger a chain of hinge (or slide) joints from the palm to a site at the centre of its
    fingertip pad's curvature, every joint with a range and a <position> actuator;
  - in the palm's frame: fingers along +z, the palm side facing +x, the opposing finger (the
    thumb) leaving the palm toward +x and curling toward +z against the others;
  - hand geoms contype 1 / conaffinity 0 (they touch the object, not the table or each other).
  Contact parameters follow models/hand.xml. The thumb (kp 12 at a 0.11 m lever) matches the two
  fingers' 2 x 6 N m/rad; damping 0.7 keeps it critically damped (0.7 / (2 sqrt(12 * 0.01))).
-->
<mujoco model="threefinger">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="hand">
      <joint type="hinge" damping="0.5" armature="0.01"/>
      <position kp="6" forcerange="-2 2" inheritrange="1"/>
      <site type="sphere" size="0.003" rgba="1 0.2 0.2 1" group="4"/>
      <geom type="capsule" size="0.0098" contype="1" conaffinity="0" condim="6"
        friction="1 0.1 0.1" solref="-10000 -200" solimp="0.99 0.999 0.001"
        rgba="0.3 0.5 0.7 1"/>
      <default class="curl">
        <joint axis="0 1 0" range="0 1.6"/>
      </default>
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
      <body name="palm" quat="0 1 0 0" gravcomp="1">
        <geom name="palm" type="box" size="0.025 0.045 0.05" pos="-0.01 0 0.045" mass="1.5"/>

        <body name="thumb_base" pos="0.0556 0 0.0053" gravcomp="1">
          <joint name="thumb_pitch" class="thumb"/>
          <geom fromto="0 0 0 0.0466 0 0.0217" mass="0.06"/>
          <body name="thumb_middle" pos="0.0466 0 0.0217" gravcomp="1">
            <joint name="thumb_flexor" class="thumb"/>
            <geom fromto="0 0 0 0.0383 0 0.0179" mass="0.045"/>
            <body name="thumb_distal" pos="0.0383 0 0.0179" gravcomp="1">
              <joint name="thumb_dip" class="thumb"/>
              <geom size="0.012" fromto="0 0 0 0.0199 0 0.0093" mass="0.03"/>
              <site name="thumb_tip" pos="0.0199 0 0.0093"/>
            </body>
          </body>
        </body>

        <body name="left_base" pos="0.018 0.025 0.1" gravcomp="1">
          <joint name="left_pitch" class="curl"/>
          <geom fromto="0 0 0 0 0 0.054" mass="0.06"/>
          <body name="left_middle" pos="0 0 0.054" gravcomp="1">
            <joint name="left_flexor" class="curl"/>
            <geom fromto="0 0 0 0 0 0.0384" mass="0.04"/>
            <body name="left_distal" pos="0 0 0.0384" gravcomp="1">
              <joint name="left_dip" class="curl"/>
              <geom size="0.012" fromto="0 0 0 0 0 0.022" mass="0.03"/>
              <site name="left_tip" pos="0 0 0.022"/>
            </body>
          </body>
        </body>

        <body name="right_base" pos="0.018 -0.025 0.1" gravcomp="1">
          <joint name="right_pitch" class="curl"/>
          <geom fromto="0 0 0 0 0 0.054" mass="0.06"/>
          <body name="right_middle" pos="0 0 0.054" gravcomp="1">
            <joint name="right_flexor" class="curl"/>
            <geom fromto="0 0 0 0 0 0.0384" mass="0.04"/>
            <body name="right_distal" pos="0 0 0.0384" gravcomp="1">
              <joint name="right_dip" class="curl"/>
              <geom size="0.012" fromto="0 0 0 0 0 0.022" mass="0.03"/>
              <site name="right_tip" pos="0 0 0.022"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="wrist_x" joint="wrist_x" class="wrist"/>
    <position name="wrist_y" joint="wrist_y" class="wrist"/>
    <position name="wrist_z" joint="wrist_z" class="wrist"/>
    <position name="thumb_pitch" joint="thumb_pitch" class="thumb"/>
    <position name="thumb_flexor" joint="thumb_flexor" class="thumb"/>
    <position name="thumb_dip" joint="thumb_dip" class="thumb"/>
    <position name="left_pitch" joint="left_pitch" class="hand"/>
    <position name="left_flexor" joint="left_flexor" class="hand"/>
    <position name="left_dip" joint="left_dip" class="hand"/>
    <position name="right_pitch" joint="right_pitch" class="hand"/>
    <position name="right_flexor" joint="right_flexor" class="hand"/>
    <position name="right_dip" joint="right_dip" class="hand"/>
  </actuator>
</mujoco>
