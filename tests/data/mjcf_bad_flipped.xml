<mujoco model="mjcf_bad_flipped">
  <!-- the rocker's hinge turns about +y, the others about -y: planar, with two senses of rotation. Once refused (hence the name); since issue 23 it imports with sense = -1 on rocker_angle (tests/test_sense.py checks it against MuJoCo) -->
  <default><joint type="hinge" axis="0 -1 0"/><geom type="capsule" size="0.01" density="1000"/></default>
  <worldbody>
    <body name="crank">
      <joint name="crank_angle"/>
      <geom fromto="0 0 0 0.1 0 0"/>
      <body name="coupler" pos="0.1 0 0" euler="0 -54.32 0">
        <joint name="coupler_angle" />
        <geom fromto="0 0 0 0.35 0 0"/>
      </body>
    </body>
    <body name="rocker" pos="0.4 0 0" euler="0 -108.6 0">
      <joint name="rocker_angle" axis="0 1 0"/>
      <geom fromto="0 0 0 0.3 0 0"/>
    </body>
  </worldbody>
  <equality>
    <connect name="coupler_rocker" body1="coupler" body2="rocker" anchor="0.35 0 0"/>
  </equality>
  <actuator><motor name="crank_motor" joint="crank_angle"/></actuator>
</mujoco>
