<?xml version="1.0"?>
<!--
  ste-vln on the NXROBO Leo: the collision gate (sole writer of /cmd_vel) and the STE-VLN navigator,
  both reading params/leo.yaml. Start with
    ros2 launch launch/ste_vln.launch.xml                      (from the repository root)
    ros2 launch launch/ste_vln.launch.xml namespace:=leo1 scan_topic:=/scan_filtered
  `pkg="ste_vln"` resolves the executables through the ament index: `scripts/ste-vln-ament PREFIX`
  makes that index for built binaries (then AMENT_PREFIX_PATH=PREFIX:$AMENT_PREFIX_PATH).
  Without ROS, `scripts/ste-vln-up` starts the same two processes with the same arguments.
  Both nodes take relative topic names, so `namespace` moves every topic under it; the remaps
  below rename a topic for both nodes at once.
-->
<launch>
  <arg name="namespace" default="" description="Namespace of both nodes (and of their relative topics)"/>
  <arg name="params_file" default="$(dirname)/../params/leo.yaml" description="ROS 2 parameter file with collision_gate and navigator sections"/>
  <arg name="use_sim_time" default="false" description="Follow /clock (bag play --clock, the simulator)"/>
  <arg name="autostart" default="true" description="Start both nodes active; false: unconfigured, for Nav2's lifecycle manager (managed nodes)"/>
  <arg name="log_level" default="info" description="Log level of both nodes"/>
  <arg name="scan_topic" default="scan" description="sensor_msgs/LaserScan (YDLIDAR G6, best effort)"/>
  <arg name="odom_topic" default="odom" description="nav_msgs/Odometry of the base"/>
  <arg name="cmd_vel_topic" default="cmd_vel" description="What the gate publishes and the Leo base subscribes (Twist)"/>
  <arg name="cmd_vel_nav_topic" default="cmd_vel_nav" description="Nav2 / controller commands the gate also gates"/>
  <arg name="color_topic" default="camera/camera/color/image_raw" description="RealSense D435 color image"/>
  <arg name="depth_topic" default="camera/camera/aligned_depth_to_color/image_raw" description="Aligned depth image"/>
  <arg name="instruction_topic" default="instruction" description="std_msgs/String language instruction"/>
  <arg name="start_navigator" default="true" description="false: the collision gate alone (teleop, Nav2)"/>

  <node pkg="ste_vln" exec="collision_gate" name="collision_gate" namespace="$(var namespace)" output="screen" ros_args="--log-level $(var log_level)">
    <param from="$(var params_file)"/>
    <param name="use_sim_time" value="$(var use_sim_time)"/>
    <param name="autostart" value="$(var autostart)"/>
    <remap from="scan" to="$(var scan_topic)"/>
    <remap from="odom" to="$(var odom_topic)"/>
    <remap from="cmd_vel" to="$(var cmd_vel_topic)"/>
    <remap from="cmd_vel_nav" to="$(var cmd_vel_nav_topic)"/>
  </node>

  <node pkg="ste_vln" exec="navigator" name="navigator" namespace="$(var namespace)" output="screen" ros_args="--log-level $(var log_level)" if="$(var start_navigator)">
    <param from="$(var params_file)"/>
    <param name="use_sim_time" value="$(var use_sim_time)"/>
    <param name="autostart" value="$(var autostart)"/>
    <remap from="scan" to="$(var scan_topic)"/>
    <remap from="odom" to="$(var odom_topic)"/>
    <remap from="cmd_vel_nav" to="$(var cmd_vel_nav_topic)"/>
    <remap from="camera/camera/color/image_raw" to="$(var color_topic)"/>
    <remap from="camera/camera/aligned_depth_to_color/image_raw" to="$(var depth_topic)"/>
    <remap from="instruction" to="$(var instruction_topic)"/>
  </node>
</launch>
