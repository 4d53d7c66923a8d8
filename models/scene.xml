<!--
  mjxgrasp scene: the hand (hand.xml) above a table, the object (object.xml) resting on it.
  Only hand-object and object-table contacts exist: hand geoms have contype 1 / conaffinity 0,
  the object contype 2 / conaffinity 1, the table contype 0 / conaffinity 2 (no hand-table,
  no finger-finger pairs).
  Timestep 1/240 s (the paper's 240 Hz); implicitfast integrates the joint damping implicitly;
  elliptic friction cones so condim 6 (sliding, torsional, rolling friction) acts as in Bullet.
-->
<mujoco model="mjxgrasp_scene">
  <include file="hand.xml"/>
  <include file="object.xml"/>

  <option timestep="0.004166666666666667" integrator="implicitfast" cone="elliptic"
    solver="Newton" iterations="30" ls_iterations="20"/>

  <visual>
    <global offwidth="1280" offheight="960" azimuth="135" elevation="-20"/>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.78 0.7" rgb2="0.74 0.7 0.62"
      width="256" height="256"/>
    <material name="table" texture="grid" texrepeat="8 8"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.93 0.95 0.98" rgb2="0.62 0.68 0.76"
      width="64" height="64"/>
  </asset>

  <worldbody>
    <light name="top" pos="0 0 1.5" dir="0 0 -1" diffuse="0.5 0.5 0.5"/>
    <geom name="table" type="plane" size="0.6 0.6 0.02" material="table" contype="0"
      conaffinity="2" condim="6" friction="1 0.1 0.1" solref="-10000 -200"
      solimp="0.99 0.999 0.001"/>
    <!-- grasp: the phase pictures' view (mjxgrasp.viz.render), from the -y side a little
         behind the fingers' -x face, looking at (-0.03, 0, 0.205): table, box and the lifted
         hand stay in frame for boxes 0.03 to 0.12 m thick. -->
    <camera name="grasp" pos="-0.15 -0.62 0.33" xyaxes="0.982 -0.19 0 0.037 0.191 0.981" fovy="41"/>
  </worldbody>

  <keyframe>
    <!-- home: the hand open, 0.06 m above its pre-grasp pose for the cracker box (computed by
         mjxgrasp.planner.plan_grasp), the box resting centred on the table. qpos: wrist x y z,
         21 finger joints (thumb_yaw ... pinky_dip), object free joint; ctrl: wrist, fingers. -->
    <key name="home"
      qpos="-0.0781804 -0.00375 0.32  -0.141 0.252 0.106 0.355 0.797  0 0 0.1 0.1  0 0 0.1 0.1  0 0 0.1 0.1  0 0 0.1 0.1  0 0 0.105 1 0 0 0"
      ctrl="-0.0781804 -0.00375 0.32  -0.141 0.252 0.106 0.355 0.797  0 0 0.1 0.1  0 0 0.1 0.1  0 0 0.1 0.1  0 0 0.1 0.1"/>
  </keyframe>
</mujoco>
