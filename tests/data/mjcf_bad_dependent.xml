<mujoco model="mjcf_bad_dependent">
  <!-- a planar four-bar in the spatial form (a driven pendulum on the crank turns about x, so the hinges are not
       all parallel): its connect gives 3 equations of rank 2, one dependent everywhere. Refused before issue 23
       item 8; now imported with the world's y row (along the hinges) dropped (tests/test_overconstrained.py) -->
  <default><joint type="hinge" axis="0 -1 0"/><geom type="capsule" size="0.01" density="1000"/></default>
  <worldbody>
    <body name="crank">
      <joint name="crank_angle"/>
      <geom fromto="0 0 0 0.1 0 0"/>
      <body name="coupler" pos="0.1 0 0" euler="0 -54.32 0">
        <joint name="coupler_angle" />
        <geom fromto="0 0 0 0.35 0 0"/>
      </body>
      <body name="pendulum" pos="0.05 0 0"><joint name="swing" axis="1 0 0"/><geom fromto="0 0 0 0 0 -0.1"/></body>
    </body>
    <body name="rocker" pos="0.4 0 0" euler="0 -108.6 0">
      <joint name="rocker_angle"/>
      <geom fromto="0 0 0 0.3 0 0"/>
    </body>
  </worldbody>
  <equality>
    <connect name="coupler_rocker" body1="coupler" body2="rocker" anchor="0.35 0 0"/>
  </equality>
  <actuator><motor name="crank_motor" joint="crank_angle"/><motor name="swing_motor" joint="swing"/></actuator>
</mujoco>
