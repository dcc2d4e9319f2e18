<!-- tests/data/mjcf_fourbar.xml with joint springs and dampers, for tests/test_passive.py: a linear spring whose
     rest position (springref) differs from its joint's ref, a spring with MuJoCo's polynomial terms (the second
     and third values of stiffness and damping), a springdamper that MuJoCo turns into stiffness and damping at
     compile time, and plain damping. Angles in degrees (the compiler's default), so springref is too. -->
<mujoco model="mjcf_fourbar_spring">
  <compiler angle="degree"/>
  <option gravity="0 0 -9.81" timestep="1e-4"/>
  <default>
    <default class="bar">
      <joint type="hinge" axis="0 -1 0"/>
      <geom type="capsule" size="0.01" density="2700" rgba="0.6 0.6 0.7 1"/>
      <default class="heavy">
        <geom density="7800"/>
      </default>
    </default>
  </default>
  <worldbody>
    <body name="crank" childclass="bar">
      <joint name="crank_angle" armature="2e-4" ref="10" stiffness="0.8" springref="30" damping="0.05"/>
      <geom fromto="0 0 0 0.1 0 0"/>
      <geom class="heavy" type="sphere" size="0.015" pos="0.1 0 0"/>
      <body name="coupler" pos="0.1 0 0" euler="0 -54.32 0">
        <joint name="coupler_angle" stiffness="1.5 0.4 0.2" springref="-40" damping="0.02 0.01 0.003"/>
        <inertial pos="0.175 0 0.002" mass="0.5" diaginertia="1.2e-4 0.0052 0.0051"/>
        <geom fromto="0 0 0 0.35 0 0"/>
      </body>
    </body>
    <body name="rocker" pos="0.4 0 0" euler="0 -108.6 0" childclass="bar">
      <joint name="rocker_angle" springdamper="0.5 0.3" springref="-100"/>
      <geom fromto="0 0 0 0.3 0 0" mass="0.4"/>
      <body name="rocker_weight" pos="0.15 0 0">
        <geom type="box" size="0.02 0.02 0.02" mass="0.1"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <connect name="coupler_rocker" body1="coupler" body2="rocker" anchor="0.35 0 0"/>
  </equality>
  <actuator>
    <motor name="crank_motor" joint="crank_angle"/>
  </actuator>
</mujoco>
