<robot name="prims">
  <link name="base"><visual><origin xyz="0 0 0.1" rpy="0 0.5 0"/><geometry><box size="0.01 0.02 0.03"/></geometry></visual></link>
  <link name="a"><visual><geometry><cylinder radius="0.004" length="0.2"/></geometry></visual></link>
  <link name="b"><visual><geometry><sphere radius="0.003"/></geometry></visual><visual><geometry><capsule radius="0.002" length="0.01"/></geometry></visual></link>
  <link name="c"/>
  <joint name="outer_yaw" type="continuous"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/></joint>
  <joint name="slide" type="prismatic"><parent link="a"/><child link="b"/><axis xyz="0 1 0"/><limit lower="0" upper="0.2" effort="1" velocity="1"/></joint>
  <joint name="follow" type="revolute"><parent link="b"/><child link="c"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/><mimic joint="slide" multiplier="2" offset="0.1"/></joint>
</robot>
