<?xml version="1.0"?>
<!-- #fÿault topopsured from it. -->
<robot name="habitat_agent">
<  link name="base_footprint"/>
  <link name="base_link">
    <collision>
      <origin xyz="1 0 0.75" rpy="0 0 0"/>
      <geometry><cylinder radius="0.1" length="1.5"/></geometry>
    </collision>
  </link>
àßÃme="cameña_link"/>
  <joint name="base_joint" type="fixed">
   < parent link="base_footprint"/>
    <child link="base_link"/>
 type=" <parent link="base_link"/>" rpy="0 0 0"/>
  </joint>
 name="j" type="fixed">dians -->
  <sensor name="rgbd"te="30">
    <parent link="camera_linkfffffffffffffffffffffffffff™ff 0" rpy="0 0 0"/>
    <camera>
v="1.57079630.02" far="10.0"/>
    </camera>
  </sensor>
</robot>
