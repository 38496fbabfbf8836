<?xml version="1.0"?>
<!-- A robot with the dimensions of a TurtleBot3 Waffle-like base: footprint 0.281 m x 0.306 m
     (so a bounding radius of 0.208 m), body 0.141 m high, an RGB camera at the front top
     0.12 m above the floor, tilted 5 degrees down, 69 degree horizontal field of view (an
     Intel RealSense colour camera), 64x64 pixels. The camera element is a <gazebo> block.
     Approximate figures for simulation, not the vendor's model. -->
<robot name="turtlebot3_waffle_like">
  <link name="base_footprint"/>
  <link name="base_link">
    <collision>
      <origin xyz="-0.064 0 0.0705" rpy="0 0 0"/>
      <geometry><box size="0.281 0.306 0.141"/></geometry>
    </collision>
  </link>
  <link name="camera_link"/>
  <joint name="base_joint" type="fixed">
    <parent link="base_footprint"/>
    <child link="base_link"/>
    <origin xyz="0 0 0.010" rpy="0 0 0"/>
  </joint>
  <joint name="camera_joint" type="fixed">
    <parent link="base_link"/>
    <child link="camera_link"/>
    <origin xyz="0.064 0 0.110" rpy="0 0.0872665 0"/>
  </joint>
  <gazebo reference="camera_link">
    <sensor type="camera" name="realsense_rgb">
      <update_rate>30</update_rate>
      <camera>
        <horizontal_fov>1.2043</horizontal_fov>
        <image><width>64</width><height>64</height><format>R8G8B8</format></image>
        <clip><near>0.02</near><far>10.0</far></clip>
      </camera>
    </sensor>
  </gazebo>
</robot>
