<!-- A small wooden box on a table; its lid slides open along +x (joint lid_slide).
     A scene for ag2jax's 'mjcf' family (experiments/README.md, "Bring your own task"):
     boxes and capsules only, one material, no floor (ag2jax adds its own). -->
<mujoco model="box_with_lid">
  <compiler angle="radian"/>
  <asset>
    <material name="wood" rgba="0.62 0.42 0.24 1"/>
  </asset>
  <default>
    <!-- no contacts between scene parts: the lid is held by its joint; the proxy still
         collides with every geom (ag2jax adds its bit to each geom's conaffinity) -->
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <body name="table" pos="0 0 0">
      <geom name="table_top" type="box" pos="0 0 0.58" size="0.4 0.3 0.02" material="wood"/>
      <geom name="leg_0" type="capsule" fromto="-0.35 -0.25 0 -0.35 -0.25 0.56" size="0.02" material="wood"/>
      <geom name="leg_1" type="capsule" fromto="0.35 -0.25 0 0.35 -0.25 0.56" size="0.02" material="wood"/>
      <geom name="leg_2" type="capsule" fromto="-0.35 0.25 0 -0.35 0.25 0.56" size="0.02" material="wood"/>
      <geom name="leg_3" type="capsule" fromto="0.35 0.25 0 0.35 0.25 0.56" size="0.02" material="wood"/>
    </body>
    <body name="box" pos="0 0 0.6">
      <geom name="box_bottom" type="box" pos="0 0 0.005" size="0.15 0.1 0.005" material="wood"/>
      <geom name="box_front" type="box" pos="0 -0.095 0.08" size="0.15 0.005 0.08" material="wood"/>
      <geom name="box_back" type="box" pos="0 0.095 0.08" size="0.15 0.005 0.08" material="wood"/>
      <geom name="box_left" type="box" pos="-0.145 0 0.08" size="0.005 0.09 0.08" material="wood"/>
      <geom name="box_right" type="box" pos="0.145 0 0.08" size="0.005 0.09 0.08" material="wood"/>
      <geom name="box_inside" type="box" pos="0 0 0.011" size="0.14 0.09 0.001" rgba="0.2 0.45 0.7 1"/>
      <body name="lid" pos="0 0 0.17">
        <joint name="lid_slide" type="slide" axis="1 0 0" range="0 0.25" damping="1" frictionloss="0.05"/>
        <geom name="lid_plate" type="box" size="0.155 0.105 0.01" mass="0.3" material="wood"/>
        <geom name="knob" type="box" pos="0 0 0.025" size="0.015 0.06 0.015" mass="0.02" rgba="0.18 0.18 0.2 1"/>
      </body>
    </body>
  </worldbody>
</mujoco>
