<mujoco model="mjcf_bad_many">
  <!-- a four-bar with three blockers at once: a servo with activation dynamics (dyntype filter) on the crank, a weld beside the connect, and gravcomp on the
       coupler (tests/test_mjcf_import.py: ccgen import lists all three, one error line each, exit 2) -->
  <default><joint type="hinge" axis="0 -1 0"/><geom type="capsule" size="0.01" density="1000"/></default>
  <worldbody>
    <body name="crank">
      <joint name="crank_angle"/>
      <geom fromto="0 0 0 0.1 0 0"/>
      <body name="coupler" pos="0.1 0 0" euler="0 -54.32 0" gravcomp="1">
        <joint name="coupler_angle" />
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
    <weld name="coupler_weld" body1="coupler" body2="rocker"/>
  </equality>
  <actuator><general name="crank_servo" joint="crank_angle" dyntype="filter" dynprm="0.01"/></actuator>
</mujoco>
