<!-- Clavel's Delta robot written by hand in MJCF, for tests/test_mjcf_import.py (the spatial case): three
     motors at 120 degrees, each turning an arm about its tangent; each forearm hangs from a universal joint
     (two hinges b<i>_1, b<i>_2 at one point); the platform translates on three slides and meets the
     forearms' tips by connect equalities (two by body anchors, one by sites). Forearm 3's hinges keep the
     arms' armature, so they import as two revolutes with a massless cross, not as a universal joint. Every
     moving body's inertia is inferred from its geoms except the platform's; the default classes are
     <include>d from mjcf_delta_defaults.xml. Geometry as codegen/mechanisms/delta.toml (R_b 0.2, L_a 0.25,
     L_f 0.55, r_p 0.05 m), written with Euler angles in degrees. -->
<mujoco model="mjcf_delta">
  <compiler angle="degree"/>
  <option gravity="0 0 -9.81"/>
  <include file="mjcf_delta_defaults.xml"/>
  <worldbody>
    <body name="arm1" pos="0.200000 0.000000 0" euler="0 0 0" childclass="arm">
      <joint name="theta1"/>
      <geom fromto="0 0 0 0.25 0 0"/>
      <body name="forearm1" pos="0.25 0 0" euler="0 136.6582 0" childclass="forearm">
        <joint name="b1_1" axis="0 1 0"/>
        <joint name="b1_2" axis="0 0 1"/>
        <geom class="forearm" fromto="0 0 0 0.55 0 0"/>
      </body>
    </body>
    <body name="arm2" pos="-0.100000 0.173205 0" euler="0 0 120" childclass="arm">
      <joint name="theta2"/>
      <geom fromto="0 0 0 0.25 0 0"/>
      <body name="forearm2" pos="0.25 0 0" euler="0 136.6582 0" childclass="forearm">
        <joint name="b2_1" axis="0 1 0"/>
        <joint name="b2_2" axis="0 0 1"/>
        <geom class="forearm" fromto="0 0 0 0.55 0 0"/>
      </body>
    </body>
    <body name="arm3" pos="-0.100000 -0.173205 0" euler="0 0 240" childclass="arm">
      <joint name="theta3"/>
      <geom fromto="0 0 0 0.25 0 0"/>
      <body name="forearm3" pos="0.25 0 0" euler="0 136.6582 0">
        <joint name="b3_1" axis="0 1 0"/>
        <joint name="b3_2" axis="0 0 1"/>
        <geom class="forearm" fromto="0 0 0 0.55 0 0"/>
          <site name="tip3" pos="0.55 0 0"/>
      </body>
    </body>
    <body name="platform" pos="0 0 -0.3774917">
      <joint name="x" class="slide" axis="1 0 0"/>
      <joint name="y" class="slide" axis="0 1 0"/>
      <joint name="z" class="slide" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="0.4" diaginertia="2e-4 2e-4 4e-4"/>
      <site name="c3" pos="-0.025000 -0.043301 0"/>
    </body>
  </worldbody>
  <equality>
    <connect name="loop1" body1="forearm1" body2="platform" anchor="0.55 0 0"/>
    <connect name="loop2" body1="forearm2" body2="platform" anchor="0.55 0 0"/>
    <connect name="loop3" site1="tip3" site2="c3"/>
  </equality>
  <actuator>
    <motor joint="theta1"/>
    <motor joint="theta2"/>
    <motor joint="theta3"/>
  </actuator>
</mujoco>
