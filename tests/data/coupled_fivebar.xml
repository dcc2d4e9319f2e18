<!-- A planar five-bar whose second crank a2 is coupled to the first, a1, by a joint equality with a nonlinear
     polycoef; both cranks have a ref (qpos0 != 0), so the offsets x0, y0 of the polynomial matter. tests/test_coupling.py. -->
<mujoco model="hand_coupled">
  <compiler angle="radian"/>
  <option gravity="0 0 -9.81"/>
  <worldbody>
    <body name="crank1" pos="0 0 0">
      <joint name="a1" type="hinge" axis="0 1 0" ref="-1.5"/>
      <inertial pos="0.05 0 0" mass="0.2" diaginertia="1e-4 2e-4 2e-4"/>
      <body name="coupler1" pos="0.1 0 0">
        <joint name="b1" type="hinge" axis="0 1 0"/>
        <inertial pos="0.12 0 0.01" mass="0.3" diaginertia="1e-4 1.6e-3 1.6e-3"/>
        <site name="s1" pos="0.25 0 0"/>
      </body>
    </body>
    <body name="crank2" pos="0.2 0 0">
      <joint name="a2" type="hinge" axis="0 1 0" ref="-1.2"/>
      <inertial pos="0.06 0 0" mass="0.25" diaginertia="1e-4 3e-4 3e-4"/>
      <body name="coupler2" pos="0.12 0 0">
        <joint name="b2" type="hinge" axis="0 1 0"/>
        <inertial pos="0.11 0 0" mass="0.35" diaginertia="1e-4 1.4e-3 1.4e-3"/>
        <site name="s2" pos="0.22 0 0"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <connect site1="s1" site2="s2"/>
    <joint joint1="a2" joint2="a1" polycoef="0 1.0 0.3 -0.2 0.1"/>
  </equality>
  <actuator><motor joint="a1"/></actuator>
  <keyframe><key name="home" qpos="-1.6 1.05926 -1.29679 2.02228"/></keyframe>
</mujoco>
