<!-- Two spatial two-link arms (non-parallel hinges) tied only by a joint equality (b2 of a1, nonlinear polycoef, refs
     on both): a spatial mechanism closed by a coupling alone. tests/test_coupling.py. -->
<mujoco model="spatial_coupled">
  <compiler angle="radian"/>
  <option gravity="0 -3 -9.81"/>
  <worldbody>
    <body name="arm1" pos="0 0 0">
      <joint name="a1" type="hinge" axis="0 0 1" ref="0.2"/>
      <inertial pos="0.1 0.01 0" mass="0.4" fullinertia="2e-4 1.2e-3 1.3e-3 1e-5 2e-5 -1e-5"/>
      <body name="fore1" pos="0.2 0 0">
        <joint name="b1" type="hinge" axis="0 1 0"/>
        <inertial pos="0.08 0 0.02" mass="0.3" diaginertia="1e-4 8e-4 8e-4"/>
      </body>
    </body>
    <body name="arm2" pos="0 0.3 0">
      <joint name="a2" type="hinge" axis="1 0 0"/>
      <inertial pos="0 0.1 0" mass="0.35" diaginertia="1e-3 2e-4 1e-3"/>
      <body name="fore2" pos="0 0.2 0.05">
        <joint name="b2" type="hinge" axis="0 0.6 0.8" ref="-0.4"/>
        <inertial pos="0.05 0.05 0" mass="0.25" diaginertia="4e-4 5e-4 3e-4"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <joint joint1="b2" joint2="a1" polycoef="0.1 0.8 0.2 -0.1 0.05"/>
  </equality>
  <actuator><motor joint="a1"/><motor joint="b1"/><motor joint="a2"/></actuator>
</mujoco>
