<mujoco model="mjcf_bad_world_connect">
  <!-- the loop is closed to a body fixed to the world (tests/test_mjcf_import.py: ccgen import refuses it, exit 2, naming body 'post') -->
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
      <joint name="rocker_angle"/>
      <geom fromto="0 0 0 0.3 0 0"/>
    </body>
    <body name="post" pos="0.3 0 0.3"><geom type="sphere" size="0.01"/></body>
  </worldbody>
  <equality>
    <connect name="to_post" body1="coupler" body2="post" anchor="0.35 0 0"/>
  </equality>
  <actuator><motor name="crank_motor" joint="crank_angle"/></actuator>
</mujoco>
