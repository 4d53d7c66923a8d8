<!--
  The object template: a free box named "object" (body and geom), the YCB 003 cracker box by
  default: full extents 0.060 x 0.158 x 0.210 m (x is the grasp axis), 0.411 kg.
  Per-world sizes replace geom_size (half extents) at run time (mjxgrasp.scene.batch_models).
  Contact parameters match the hand's collision class; friction is set per evaluation from
  GraspConfig.friction.
-->
<mujoco model="mjxgrasp_object">
  <compiler angle="radian" autolimits="true"/>
  <worldbody>
    <body name="object" pos="0 0 0.105">
      <freejoint name="object"/>
      <geom name="object" type="box" size="0.030 0.079 0.105" mass="0.411" contype="2"
        conaffinity="1" condim="6" friction="1 0.1 0.1" solref="-10000 -200"
        solimp="0.99 0.999 0.001" rgba="0.85 0.2 0.15 1"/>
    </body>
  </worldbody>
</mujoco>
