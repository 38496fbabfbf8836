<?xml version="1.0"?>
<!-- The default topoplan robot, with Habitat's agent conventions: a 0.1 m radius disc, an RGB-D
     camera 1.25 m above the floor looking straight ahead, 90 degree horizontal field of view,
     64x64 pixels. The root link (base_footprint) is on the floor; heights are measured from it. -->
<robot name="habitat_agent">
  <link name="base_footprint"/>
  <link name="base_link">
    <collision>
      <origin xyz="0 0 0.75" rpy="0 0 0"/>
      <geometry><cylinder radius="0.1" length="1.5"/></geometry>
    </collision>
  </link>
  <link name="camera_link"/>
  <joint name="base_joint" type="fixed">
    <parent link="base_footprint"/>
    <child link="base_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="camera_joint" type="fixed">
    <parent link="base_link"/>
    <child link="camera_link"/>
    <origin xyz="0 0 1.25" rpy="0 0 0"/>
  </joint>
  <!-- urdfdom sensor format: hfov in radians -->
  <sensor name="rgbd" update_rate="30">
    <parent link="camera_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <camera>
      <image width="64" height="64" hfov="1.5707963" format="R8G8B8" near="0.02" far="10.0"/>
    </camera>
  </sensor>
</robot>
