<!--
  mjxgrasp five-finger hand: an original model following the kinematic layout of DexHand v2
  (joint origins, axes and limits rounded from the public URDF; no files or meshes copied).
  Primitive geoms only: a box palm and one capsule per phalanx, all of class "collision", so
  contact can happen anywhere on the finger surface.

  Hand frame (the palm body): fingers point +z, the palm side faces +x, the thumb sits on +y.
  Positive pitch/flexor/DIP curl a finger toward +x; positive thumb pitch/flexor/DIP curl the
  thumb (which projects toward +x) toward +z, against the fingers.

  The palm hangs inverted from a wrist carried by three actuated slides (world x, y, z), like the
  paper's base orientation euler [pi, 0, 0]: fingers point down (-z world), palm side still +x.

  Contact physics (the paper's PyBullet values, mapped deliberately):
  - friction "1 0.1 0.1": lateral 1.0, spinning 0.1, rolling 0.1. MuJoCo's torsional and rolling
    coefficients have units of length, as Bullet's do, so they carry over literally; condim 6 with
    elliptic cones (scene.xml) makes all three act.
  - solref "-10000 -200": the direct (negative) form, stiffness 10000 taken literally. The paper's
    contact damping 1.0 is read as a damping ratio: b = 2 * 1.0 * sqrt(10000) = 200. Read literally
    as MuJoCo damping b = 1 the contact has a damping ratio of 0.005 and the box bounces out of the
    grasp (shared/ANCHORS.md). This equals solref "0.01 1" (time constant 10 ms, critical damping).
  - solimp "0.99 0.999 0.001": impedance 0.99 to 0.999 over 1 mm of penetration. MuJoCo's
    regulariser R = (1 - d) / d * (inverse weight) softens a contact in proportion to the inverse
    mass of the bodies, which is large for the light phalanges: at the default 0.9 to 0.95 a
    fingertip sank 3 to 5 mm into the box under a 6 N squeeze; here it sinks about 0.3 mm.

  Actuation: one position actuator per finger joint. Joint damping 0.5 N m s/rad (the paper's)
  plus armature 0.01 kg m^2 with kp 6 N m/rad gives a critically damped joint
  (zeta = 0.5 / (2 sqrt(6 * 0.01)) = 1.02, natural frequency 24.5 rad/s) that reaches a commanded
  angle within about 0.25 s. The armature also keeps the light phalanges stable at 1/240 s.
  forcerange +-2 N m: about 20 N at the fingertip (0.1 m lever); the grasp squeezes with a few N.
  The thumb is stiffer (kp 30, damping 1.1, +-3 N m), opposing four fingers.
  Gravity compensation (gravcomp 1) on every hand body stands for the servos holding the hand up.
-->
<mujoco model="mjxgrasp_hand">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="hand">
      <joint type="hinge" damping="0.5" armature="0.01" frictionloss="0"/>
      <position kp="6" forcerange="-2 2" inheritrange="1"/>
      <site type="sphere" size="0.003" rgba="1 0.2 0.2 1" group="4"/>
      <default class="collision">
        <geom type="capsule" contype="1" conaffinity="0" condim="6" friction="1 0.1 0.1"
          solref="-10000 -200" solimp="0.99 0.999 0.001" group="3" rgba="0.75 0.75 0.78 1"/>
        <default class="palm">
          <geom type="box" rgba="0.25 0.25 0.3 1"/>
        </default>
        <default class="phalanx">
          <geom size="0.009"/>
        </default>
        <default class="thumb_phalanx">
          <geom size="0.0095"/>
        </default>
      </default>
      <default class="yaw">
        <joint axis="1 0 0" range="-0.349 0.349"/>
      </default>
      <default class="curl">
        <joint axis="0 1 0"/>
        <default class="pitch">
          <joint range="0 1.309"/>
        </default>
        <default class="flexor">
          <joint range="0 1.047"/>
        </default>
      </default>
      <default class="thumb">
        <!-- the thumb opposes four fingers: kp 30 at a 0.1 m lever (3 N/mm at the tip) matches
             the four fingers' 4 x 6 N m/rad at 0.085 m (3.3 N/mm), so both sides give way alike
             under the squeeze and the box is not shoved across the table; damping 1.1 keeps it
             critically damped (zeta = 1.1 / (2 sqrt(30 * 0.01)) = 1.0) -->
        <joint damping="1.1"/>
        <position kp="30" forcerange="-3 3"/>
        <default class="thumb_yaw">
          <joint axis="0 0 1" range="-0.524 0.524"/>
        </default>
        <default class="thumb_roll">
          <joint axis="0.906 0 0.423" range="-0.349 0.349"/>
        </default>
        <default class="thumb_curl">
          <joint axis="0 -1 0" range="0 1.047"/>
        </default>
      </default>
      <default class="wrist">
        <!-- hand + wrist 3.8 kg: kp 20000 N/m, damping 500 N s/m (zeta 0.9, natural frequency
             73 rad/s): the wrist settles within ~0.1 s and sags 0.2 mm under the 4 N box -->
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
        <geom name="palm" class="palm" size="0.03 0.05 0.05" pos="-0.015 -0.003 0.04" mass="2.57"/>

        <!-- thumb: 5 DOF from the palm's proximal corner; at zero pose it projects toward +x, tilted
             25 deg toward the fingers (direction (0.906, 0, 0.423)) so that, inverted, it reaches
             down the far face of the object; segments 0.011, 0.015, 0.053, 0.040, 0.022 -->
        <body name="thumb_base" pos="0.042 0.018 -0.001" gravcomp="1">
          <inertial pos="0.005 0 0" mass="0.02" diaginertia="2e-6 2e-6 2e-6"/>
          <joint name="thumb_yaw" class="thumb_yaw"/>
          <body name="thumb_roll_link" pos="0.0100 0 0.0046" gravcomp="1">
            <inertial pos="0.0063 0 0.0030" mass="0.02" diaginertia="2e-6 2e-6 2e-6"/>
            <joint name="thumb_roll" class="thumb_roll"/>
            <body name="thumb_proximal" pos="0.0136 0 0.0063" gravcomp="1">
              <joint name="thumb_pitch" class="thumb_curl"/>
              <geom name="thumb_proximal" class="thumb_phalanx" fromto="0 0 0 0.0480 0 0.0224" mass="0.06"/>
              <body name="thumb_middle" pos="0.0480 0 0.0224" gravcomp="1">
                <joint name="thumb_flexor" class="thumb_curl"/>
                <geom name="thumb_middle" class="thumb_phalanx" fromto="0 0 0 0.0363 0 0.0169" mass="0.045"/>
                <body name="thumb_distal" pos="0.0363 0 0.0169" gravcomp="1">
                  <joint name="thumb_dip" class="thumb_curl"/>
                  <geom name="thumb_distal" class="thumb_phalanx" fromto="0 0 0 0.0113 0 0.0053" mass="0.025"/>
                  <!-- centre of the fingertip pad's curvature: a contact with a flat face lies one
                       pad radius (0.0095) from it along the face normal -->
                  <site name="thumb_tip" pos="0.0113 0 0.0053"/>
                </body>
              </body>
            </body>
          </body>
        </body>

        <!-- index, middle, ring, pinky: 4 DOF each; yaw at the palm, then 0.010 to the pitch joint,
             phalanges 0.045, 0.030 and 0.020 (capsule 0.011 + pad radius 0.009) -->
        <body name="index_base" pos="0.018 0.029 0.085" gravcomp="1">
          <inertial pos="0 0 0.005" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
          <joint name="index_yaw" class="yaw"/>
          <body name="index_proximal" pos="0 0 0.010" gravcomp="1">
            <joint name="index_pitch" class="pitch"/>
            <geom name="index_proximal" class="phalanx" fromto="0 0 0 0 0 0.045" mass="0.05"/>
            <body name="index_middle" pos="0 0 0.045" gravcomp="1">
              <joint name="index_flexor" class="flexor"/>
              <geom name="index_middle" class="phalanx" fromto="0 0 0 0 0 0.030" mass="0.035"/>
              <body name="index_distal" pos="0 0 0.030" gravcomp="1">
                <joint name="index_dip" class="flexor"/>
                <geom name="index_distal" class="phalanx" fromto="0 0 0 0 0 0.011" mass="0.025"/>
                <site name="index_tip" pos="0 0 0.011"/>
              </body>
            </body>
          </body>
        </body>

        <body name="middle_base" pos="0.017 0.007 0.091" gravcomp="1">
          <inertial pos="0 0 0.005" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
          <joint name="middle_yaw" class="yaw"/>
          <body name="middle_proximal" pos="0 0 0.010" gravcomp="1">
            <joint name="middle_pitch" class="pitch"/>
            <geom name="middle_proximal" class="phalanx" fromto="0 0 0 0 0 0.045" mass="0.05"/>
            <body name="middle_middle" pos="0 0 0.045" gravcomp="1">
              <joint name="middle_flexor" class="flexor"/>
              <geom name="middle_middle" class="phalanx" fromto="0 0 0 0 0 0.030" mass="0.035"/>
              <body name="middle_distal" pos="0 0 0.030" gravcomp="1">
                <joint name="middle_dip" class="flexor"/>
                <geom name="middle_distal" class="phalanx" fromto="0 0 0 0 0 0.011" mass="0.025"/>
                <site name="middle_tip" pos="0 0 0.011"/>
              </body>
            </body>
          </body>
        </body>

        <body name="ring_base" pos="0.019 -0.015 0.087" gravcomp="1">
          <inertial pos="0 0 0.005" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
          <joint name="ring_yaw" class="yaw"/>
          <body name="ring_proximal" pos="0 0 0.010" gravcomp="1">
            <joint name="ring_pitch" class="pitch"/>
            <geom name="ring_proximal" class="phalanx" fromto="0 0 0 0 0 0.045" mass="0.05"/>
            <body name="ring_middle" pos="0 0 0.045" gravcomp="1">
              <joint name="ring_flexor" class="flexor"/>
              <geom name="ring_middle" class="phalanx" fromto="0 0 0 0 0 0.030" mass="0.035"/>
              <body name="ring_distal" pos="0 0 0.030" gravcomp="1">
                <joint name="ring_dip" class="flexor"/>
                <geom name="ring_distal" class="phalanx" fromto="0 0 0 0 0 0.011" mass="0.025"/>
                <site name="ring_tip" pos="0 0 0.011"/>
              </body>
            </body>
          </body>
        </body>

        <body name="pinky_base" pos="0.022 -0.036 0.079" gravcomp="1">
          <inertial pos="0 0 0.005" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
          <joint name="pinky_yaw" class="yaw"/>
          <body name="pinky_proximal" pos="0 0 0.010" gravcomp="1">
            <joint name="pinky_pitch" class="pitch"/>
            <geom name="pinky_proximal" class="phalanx" fromto="0 0 0 0 0 0.045" mass="0.05"/>
            <body name="pinky_middle" pos="0 0 0.045" gravcomp="1">
              <joint name="pinky_flexor" class="flexor"/>
              <geom name="pinky_middle" class="phalanx" fromto="0 0 0 0 0 0.030" mass="0.035"/>
              <body name="pinky_distal" pos="0 0 0.030" gravcomp="1">
                <joint name="pinky_dip" class="flexor"/>
                <geom name="pinky_distal" class="phalanx" fromto="0 0 0 0 0 0.011" mass="0.025"/>
                <site name="pinky_tip" pos="0 0 0.011"/>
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
    <position name="thumb_roll" joint="thumb_roll" class="thumb"/>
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
    <position name="pinky_yaw" joint="pinky_yaw" class="hand"/>
    <position name="pinky_pitch" joint="pinky_pitch" class="hand"/>
    <position name="pinky_flexor" joint="pinky_flexor" class="hand"/>
    <position name="pinky_dip" joint="pinky_dip" class="hand"/>
  </actuator>
</mujoco>
