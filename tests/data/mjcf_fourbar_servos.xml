<!-- tests/data/mjcf_fourbar.xml with servos (tests/test_actuators.py): a <position> servo on the crank through a gear
     with control and force ranges, and a <general> affine servo on a fixed tendon over the crank and the coupler.
     The four-bar itself, as that file: a crank-rocker four-bar written by hand in MJCF: the mechanism plane is
     MuJoCo's (x, z) plane, gravity along -z, every hinge about -y (so +q turns x towards +z). Ground pivots
     (0, 0, 0) and (0.4, 0, 0); the coupler's tip is pinned to the rocker by a connect equality. The crank's
     inertia is inferred from its geoms, the coupler's is given, the rocker's comes from a geom with a mass. -->
<mujoco model="mjcf_fourbar_servos">
  <compiler angle="degree"/>
  <option gravity="0 0 -9.81" timestep="1e-4"/>
  <default>
    <default class="bar">
      <joint type="hinge" axis="0 -1 0" damping="0"/>
      <geom type="capsule" size="0.01" density="2700" rgba="0.6 0.6 0.7 1"/>
      <default class="heavy">
        <geom density="7800"/>
      </default>
    </default>
  </default>
  <worldbody>
    <geom type="plane" size="1 1 0.1" pos="0 0 -0.5"/>
    <body name="crank" childclass="bar">
      <joint name="crank_angle" armature="2e-4"/>
      <geom fromto="0 0 0 0.1 0 0"/>
      <geom class="heavy" type="sphere" size="0.015" pos="0.1 0 0"/>
      <body name="coupler" pos="0.1 0 0" euler="0 -54.32 0">
        <joint name="coupler_angle"/>
        <inertial pos="0.175 0 0.002" mass="0.5" diaginertia="1.2e-4 0.0052 0.0051"/>
        <geom fromto="0 0 0 0.35 0 0"/>
      </body>
    </body>
    <body name="rocker" pos="0.4 0 0" euler="0 -108.6 0" childclass="bar">
      <joint name="rocker_angle"/>
      <geom fromto="0 0 0 0.3 0 0" mass="0.4"/>
      <body name="rocker_weight" pos="0.15 0 0">
        <geom type="box" size="0.02 0.02 0.02" mass="0.1"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <connect name="coupler_rocker" body1="coupler" body2="rocker" anchor="0.35 0 0"/>
  </equality>
  <tendon>
    <fixed name="drive"><joint joint="crank_angle" coef="1"/><joint joint="coupler_angle" coef="0.5"/></fixed>
  </tendon>
  <actuator>
    <position name="crank_servo" joint="crank_angle" gear="2" kp="3" kv="0.4" ctrlrange="-1 1" forcerange="-1.5 1.5"/>
    <general name="tendon_servo" tendon="drive" gear="-1.5" gainprm="2" biastype="affine" biasprm="0.1 -0.7 -0.05"/>
  </actuator>
  <keyframe>
    <key name="elbow_down" qpos="0 -1.896 -3.791"/>
  </keyframe>
</mujoco>
