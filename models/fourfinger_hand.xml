<!--
  mjxgrasp four-finger hand ("fourfinger"): an original model in the Allegro / LEAP layout, a
  thumb and three fingers of four joints each (16), written from public kinematic numbers
  (the Allegro hand's 0.054 / 0.0384 m finger phalanges, 0.0435 m finger spacing, joint ranges
  rounded to 0..1.6 rad of curl, -0.3 rad back at the knuckle, +-0.47 rad of spread); no files or meshes copied. Primitive
  geoms only: a box palm and one capsule per phalanx, the distal ones of the fingertip pads'
  radius (12 mm), all of class "collision": contact anywhere on the finger surface.

  Hand frame (the palm body), as models/hand.xml: fingers point +z, the palm side faces +x, the
  thumb sits on +y; positive pitch / flexor / dip curl a finger toward +x. The thumb leaves the
  palm's proximal corner toward +x, tilted 25 deg toward the fingers, and curls toward +z
  against them. The palm hangs inverted from three actuated wrist slides (world x, y, z).

  Contact and actuation follow models/hand.xml (its comments give the reasoning): friction
  "1 0.1 0.1", condim 6, solref "-10000 -200", solimp "0.99 0.999 0.001"; one position actuator
  per joint, fingers kp 6 N m/rad (+-2 N m), damping 0.5, armature 0.01 (critically damped). The
  thumb opposes three fingers: kp 18 at a 0.12 m lever matches their 3 x 6 N m/rad at 0.12 m, so
  both sides give way alike under the squeeze; damping 0.85 keeps it critically damped
  (0.85 / (2 sqrt(18 * 0.01)) = 1.0). Gravity compensation on every hand body.
-->
<mujoco model="mjxgrasp_fourfinger_hand">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="hand">
      <joint type="hinge" damping="0.5" armature="0.01" frictionloss="0"/>
      <position kp="6" forcerange="-2 2" inheritrange="1"/>
      <site type="sphere" size="0.003" rgba="1 0.2 0.2 1" group="4"/>
      <default class="collision">
        <geom type="capsule" contype="1" conaffinity="0" condim="6" friction="1 0.1 0.1"
          solref="-10000 -200" solimp="0.99 0.999 0.001" group="3" rgba="0.2 0.22 0.25 1"/>
        <default class="palm">
          <geom type="box" rgba="0.15 0.15 0.18 1"/>
        </default>
        <default class="phalanx">
          <geom size="0.0098"/>
        </default>
        <default class="pad">
          <geom size="0.012" rgba="0.9 0.9 0.88 1"/>
        </default>
      </default>
      <default class="yaw">
        <joint axis="1 0 0" range="-0.47 0.47"/>
      </default>
      <default class="pitch">
        <joint axis="0 1 0" range="-0.3 1.6"/>
      </default>
      <default class="flexor">
        <joint axis="0 1 0" range="0 1.6"/>
      </default>
      <default class="dip">
        <joint axis="0 1 0" range="0 1.6"/>
      </default>
      <default class="thumb">
        <joint damping="0.85"/>
        <position kp="18" forcerange="-3 3"/>
        <default class="thumb_yaw">
          <joint axis="0 0 1" range="-0.6 0.6"/>
        </default>
        <default class="thumb_curl">
          <joint axis="0 -1 0" range="0 1.3"/>
        </default>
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
      <joint name="wrist_z" class="wrist" axis="0 0 1" range="0 1.0"/>
      <body name="palm" quat="0 1 0 0" gravcomp="1">
        <geom name="palm" class="palm" size="0.025 0.066 0.05" pos="-0.01 0 0.045" mass="2.0"/>

        <!-- thumb: yaw at the palm's proximal corner, then 0.015 to the pitch joint, phalanges
             0.0514 and 0.0423 (the Allegro thumb's) and the 0.022 pad, along (0.906, 0, 0.423) -->
        <body name="thumb_base" pos="0.042 0.03 -0.001" gravcomp="1">
          <inertial pos="0.005 0 0" mass="0.02" diaginertia="2e-6 2e-6 2e-6"/>
          <joint name="thumb_yaw" class="thumb_yaw"/>
          <body name="thumb_proximal" pos="0.0136 0 0.0063" gravcomp="1">
            <joint name="thumb_pitch" class="thumb_curl"/>
            <geom name="thumb_proximal" class="phalanx" fromto="0 0 0 0.0466 0 0.0217" mass="0.06"/>
            <body name="thumb_middle" pos="0.0466 0 0.0217" gravcomp="1">
              <joint name="thumb_flexor" class="thumb_curl"/>
              <geom name="thumb_middle" class="phalanx" fromto="0 0 0 0.0383 0 0.0179" mass="0.045"/>
              <body name="thumb_distal" pos="0.0383 0 0.0179" gravcomp="1">
                <joint name="thumb_dip" class="thumb_curl"/>
                <geom name="thumb_distal" class="pad" fromto="0 0 0 0.0199 0 0.0093" mass="0.03"/>
                <site name="thumb_tip" pos="0.0199 0 0.0093"/>
              </body>
            </body>
          </body>
        </body>

        <body name="index_base" pos="0.018 0.0435 0.095" gravcomp="1">
          <inertial pos="0 0 0.003" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
          <joint name="index_yaw" class="yaw"/>
          <body name="index_proximal" pos="0 0 0.005" gravcomp="1">
            <joint name="index_pitch" class="pitch"/>
            <geom name="index_proximal" class="phalanx" fromto="0 0 0 0 0 0.054" mass="0.06"/>
            <body name="index_middle" pos="0 0 0.054" gravcomp="1">
              <joint name="index_flexor" class="flexor"/>
              <geom name="index_middle" class="phalanx" fromto="0 0 0 0 0 0.0384" mass="0.04"/>
              <body name="index_distal" pos="0 0 0.0384" gravcomp="1">
                <joint name="index_dip" class="dip"/>
                <geom name="index_distal" class="pad" fromto="0 0 0 0 0 0.022" mass="0.03"/>
                <site name="index_tip" pos="0 0 0.022"/>
              </body>
            </body>
          </body>
        </body>
        <body name="middle_base" pos="0.018 0.0 0.095" gravcomp="1">
          <inertial pos="0 0 0.003" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
          <joint name="middle_yaw" class="yaw"/>
          <body name="middle_proximal" pos="0 0 0.005" gravcomp="1">
            <joint name="middle_pitch" class="pitch"/>
            <geom name="middle_proximal" class="phalanx" fromto="0 0 0 0 0 0.054" mass="0.06"/>
            <body name="middle_middle" pos="0 0 0.054" gravcomp="1">
              <joint name="middle_flexor" class="flexor"/>
              <geom name="middle_middle" class="phalanx" fromto="0 0 0 0 0 0.0384" mass="0.04"/>
              <body name="middle_distal" pos="0 0 0.0384" gravcomp="1">
                <joint name="middle_dip" class="dip"/>
                <geom name="middle_distal" class="pad" fromto="0 0 0 0 0 0.022" mass="0.03"/>
                <site name="middle_tip" pos="0 0 0.022"/>
              </body>
            </body>
          </body>
        </body>
        <body name="ring_base" pos="0.018 -0.0435 0.095" gravcomp="1">
          <inertial pos="0 0 0.003" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
          <joint name="ring_yaw" class="yaw"/>
          <body name="ring_proximal" pos="0 0 0.005" gravcomp="1">
            <joint name="ring_pitch" class="pitch"/>
            <geom name="ring_proximal" class="phalanx" fromto="0 0 0 0 0 0.054" mass="0.06"/>
            <body name="ring_middle" pos="0 0 0.054" gravcomp="1">
              <joint name="ring_flexor" class="flexor"/>
              <geom name="ring_middle" class="phalanx" fromto="0 0 0 0 0 0.0384" mass="0.04"/>
              <body name="ring_distal" pos="0 0 0.0384" gravcomp="1">
                <joint name="ring_dip" class="dip"/>
                <geom name="ring_distal" class="pad" fromto="0 0 0 0 0 0.022" mass="0.03"/>
                <site name="ring_tip" pos="0 0 0.022"/>
              </body>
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
    <position name="thumb_yaw" joint="thumb_yaw" class="thumb"/>
    <position name="thumb_pitch" joint="thumb_pitch" class="thumb"/>
    <position name="thumb_flexor" joint="thumb_flexor" class="thumb"/>
    <position name="thumb_dip" joint="thumb_dip" class="thumb"/>
    <position name="index_yaw" joint="index_yaw" class="hand"/>
    <position name="index_pitch" joint="index_pitch" class="hand"/>
    <position name="index_flexor" joint="index_flexor" class="hand"/>
    <position name="index_dip" joint="index_dip" class="hand"/>
    <position name="middle_yaw" joint="middle_yaw" class="hand"/>
    <position name="middle_pitch" joint="middle_pitch" class="hand"/>
    <position name="middle_flexor" joint="middle_flexor" class="hand"/>
    <position name="middle_dip" joint="middle_dip" class="hand"/>
    <position name="ring_yaw" joint="ring_yaw" class="hand"/>
    <position name="ring_pitch" joint="ring_pitch" class="hand"/>
    <position name="ring_flexor" joint="ring_flexor" class="hand"/>
    <position name="ring_dip" joint="ring_dip" class="hand"/>
  </actuator>
</mujoco>
