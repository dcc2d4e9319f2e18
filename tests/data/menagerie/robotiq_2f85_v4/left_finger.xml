<mujoco model="Dual_wrist_camera">
  <!-- One-finger cut (left four-bar, palm fixed) of the stripped copy of robotiq_2f85_v4/2f85.xml (google-deepmind/mujoco_menagerie
       @ d4da3fd332c491aa684bcca4f634592402c734f6): <mesh> assets and mesh geoms removed;
       everything else as published. See ../README.md. -->
  <compiler angle="radian" meshdir="assets" autolimits="true"/>

  <option cone="elliptic" impratio="10"/>

  <asset>

    <material name="metal" rgba="0.58 0.58 0.58 1"/>
    <material name="silicone" rgba="0.1882 0.1882 0.1882 1"/>
    <material name="black" rgba="0.149 0.149 0.149 1"/>

  </asset>


  <default>
    <default class="2f85">
      <mesh scale="0.001 0.001 0.001"/>
      <general biastype="affine"/>

      <joint axis="0 0 1"/>
      <default class="driver">
        <joint range="0 0.9" armature="0.005" damping="0.1" solimplimit="0.95 0.99 0.001" solreflimit="0.005 1"/>
      </default>
      <default class="follower">
        <joint range="-0.872664 0.9" armature="0.001"  solimplimit="0.95 0.99 0.001" solreflimit="0.005 1"/>
      </default>
      <default class="spring_link">
        <joint range="-0.29670597283 0.9" armature="0.001" stiffness="0.05" springref="2.62" damping="0.00125"/>
      </default>
      <default class="coupler">
        <joint range="-1.57 0" armature="0.001" solimplimit="0.95 0.99 0.001" solreflimit="0.005 1"/>
      </default>

      <default class="visual">
        <geom type="mesh" contype="0" conaffinity="0" group="2" material="black"/>
      </default>
      <default class="collision">
        <geom type="mesh" group="3"/>
        <default class="pad_box1">
          <geom mass="1e-6" type="box" pos="0.043258  0 0.12"  size="0.002 0.011 0.009375" friction="0.7"
            solimp="0.95 0.99 0.001" solref="0.004 1" priority="1" rgba="0.55 0.55 0.55 1"/>
        </default>
        <default class="pad_box2">
          <geom mass="1e-6" type="box" pos="0.043258 0 0.13875" size="0.002 0.011 0.009375" friction="0.6"
            solimp="0.95 0.99 0.001" solref="0.004 1" priority="1" rgba="0.45 0.45 0.45 1"/>
        </default>
      </default>
    </default>
  </default>


  <worldbody>
    <body name="base" childclass="2f85">
      <inertial mass="0.777441" pos="0 -2.70394e-05 0.0354675" quat="1 -0.00152849 0 0"
        diaginertia="0.000260285 0.000225381 0.000152708"/>
      <!-- Left-hand side 4-bar linkage -->
      <body name="left_driver" pos="-0.0306011 0.00475 0.0657045" quat="1 -1 0 0">
        <inertial mass="0.00899563" pos="0 0.0177547 0.00107314" quat="0.681301 0.732003 0 0"
            diaginertia="1.72352e-06 1.60906e-06 3.22006e-07"/>
        <joint name="left_driver_joint" class="driver"/>
        <body name="left_coupler" pos="-0.0314249 0.00453223 -0.0102" quat="0 0 0 1">
          <inertial mass="0.0140974" pos="0 0.00301209 0.0232175" quat="0.705636 -0.0455904 0.0455904 0.705636"
          diaginertia="4.16206e-06 3.52216e-06 8.88131e-07"/>
        </body>
      </body>
      <body name="left_spring_link" pos="-0.0127 -0.012 0.07222" quat="1 -1 0 0">
        <inertial mass="0.0221642" pos="-8.65005e-09 0.0181624 0.0212658" quat="0.663403 -0.244737 0.244737 0.663403"
            diaginertia="8.96853e-06 6.71733e-06 2.63931e-06"/>
        <joint name="left_spring_link_joint" class="spring_link"/>
        <body name="left_follower" pos="-0.0382079 -0.0425003 0.00295" quat="0 -1 -1.90231e-05 0">
          <inertial mass="0.0125222" pos="0 -0.011046 0.0124786" quat="1 0.1664 0 0"
          diaginertia="2.67415e-06 2.4559e-06 6.02031e-07"/>
          <joint name="left_follower" class="follower"/>
          <body name="left_pad" pos="-0.0377897 -0.103916 -0.0091" quat="1 -1 0 0" >
            <geom class="pad_box1" name="left_pad1"/>
            <geom class="pad_box2" name="left_pad2"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <exclude body1="base" body2="left_driver"/>
    <exclude body1="base" body2="left_spring_link"/>
    <exclude body1="left_coupler" body2="left_follower"/>
  </contact>

  <equality>
    <connect anchor="-0.0179014 -0.00651468 0.0044" body1="left_follower" body2="left_coupler" solimp="0.95 0.99 0.001" solref="0.005 1"/>
  </equality>

  <!-- Cut: the published actuator drives the fixed tendon "split" (coef 0.485 on each driver).
       With one finger left, that tendon has one joint; a joint transmission with gear=0.485 is
       the same transmission (length 0.485 q, moment 0.485). -->
  <actuator>
    <general class="2f85" name="fingers_actuator" joint="left_driver_joint" gear="0.485" forcerange="-5 5" ctrlrange="0 255"
      gainprm="0.3137255 0 0" biasprm="0 -100 -10"/>
  </actuator>

</mujoco>
