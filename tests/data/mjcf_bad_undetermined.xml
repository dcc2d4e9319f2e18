<mujoco model="mjcf_bad_undetermined">
  <!-- a pendulum swings from the coupler: no loop or motor fixes its joint. Refused before issue 23 item 4; now its joint is an independent coordinate no actuator drives (tests/test_mjcf_import.py), and refused only with the motor removed, when nothing drives the mechanism -->
  <default><joint type="hinge" axis="0 -1 0"/><geom type="capsule" size="0.01" density="1000"/></default>
  <worldbody>
    <body name="crank">
      <joint name="crank_angle"/>
      <geom fromto="0 0 0 0.1 0 0"/>
      <body name="coupler" pos="0.1 0 0" euler="0 -54.32 0">
        <joint name="coupler_angle" />
        <geom fromto="0 0 0 0.35 0 0"/>
        <body name="pendulum" pos="0.2 0 0"><joint name="swing"/><geom fromto="0 0 0 0 0 -0.1"/></body>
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
