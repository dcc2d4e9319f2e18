<!-- The Delta's default classes, included by tests/data/mjcf_delta.xml (MuJoCo's <include>). -->
<mujoco>
  <default>
    <default class="arm">
      <joint type="hinge" axis="0 1 0" armature="1e-4"/>
      <geom type="capsule" size="0.012" density="2700"/>
      <default class="forearm">
        <joint armature="0"/>
        <geom size="0.006"/>
      </default>
    </default>
    <default class="slide">
      <joint type="slide"/>
    </default>
  </default>
</mujoco>
