<mujoco model="mjcf_bad_ball">
  <!-- the coupler hangs from the crank by a ball joint, inside the loop: once refused, now imported (tests/test_ball.py: a spherical joint, its spin about the coupler independent) -->
  <default><joint type="hinge" axis="0 -1 0"/><geom type="capsule" size="0.01" density="1000"/></default>
  <worldbody>
    <body name="crank">
      <joint name="crank_angle"/>
      <geom fromto="0 0 0 0.1 0 0"/>
      <body name="coupler" pos="0.1 0 0" euler="0 -54.32 0">
        <joint name="coupler_angle" type="ball"/>
        <geom fromto="0 0 0 0.35 0 0"/>
      </body>
    </body>
    <body name="rocker" pos="0.4 0 0" euler="0 -108.6 0">
      <joint name="rocker_angle"/>
      <geom fromto="0 0 0 0.3 0 0"/>
    </body>
  </worldbody>
  <equality>
    <connect name="coupler_rocker" body1="coupler" body2="rocker" anchor="0.35 0 0"/>
  </equality>
  <actuator><motor name="crank_motor" joint="crank_angle"/></actuator>
</mujoco>
