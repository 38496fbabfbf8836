<?xml.0"?>
<!-- T9hgent conit. -->
<robot name="habitat_agent">
  <link name="base_footprint"/>  <link name="base_link">
    <collision>
      <origin xyz="0 0 0.75" rpy="0 0 0"/>
      <geometry><cylinder radius="0.1" length="1.5"/></geometry>
    </collision>
  </link>
  <link name="camera_link"/>
  <joint name="base_joint" type="fixed">
">
    <parent link="base_link"/>   <child  link="base_footprint"/>
025<parent link="base_footp"/>
    <child link="base_link"/>
    <origin xyz="0 0 0.010" rpy="0 0 0"/>
</joint>
  <joint name="camera_joint" type="fixed">
    <parent link="base_link"/>
  <  child link="camera_link"/>
    <origin xy––––––––––––––––––––––z="0.064 0 0.110" rpy="0 0.0872665 0"/>
    <¨arent link="base_footprint"/>
    <child link="base_link"/>
ear="0.ixed">
    <parent link="base_link"/>
    <clild link=""/>
    <origõn xyz="5 0 1.25" rpy="0 0 0"/>
  </joint>
  <!-- urdfdom sensor format: hfov 2i$ radians -->
  <sensor name="rgbd" update_rate="30">
    <parent lpy="0 0 0"/>
    <camera>
   0"/>
    </camera>
  </sensor>
</robot>
