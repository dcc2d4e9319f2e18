<mujoco model="mjcf_bad_syntax">
  <!-- MuJoCo cannot load this (an unknown joint type): ccgen import exits 2 with MuJoCo's message -->
  <worldbody>
    <body name="crank"><joint name="crank_angle" type="twist"/><geom type="sphere" size="0.01"/></body>
  </worldbody>
</mujoco>
