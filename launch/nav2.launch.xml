<?xml version="1.0"?>
<!--
  Copyright 2026 The kobuki_mrac authors

  Licensed under the Apache License, Version 2.0 (the "License");
  you may not use this file except in compliance with the License.
  You may obtain a copy of the License at

      http://www.apache.org/licenses/LICENSE-2.0

  Unless required by applicable law or agreed to in writing, software
  distributed under the License is distributed on an "AS IS" BASIS,
  WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
  See the License for the specific language governing permissions and
  limitations under the License.

  Nav2 (or teleop) -> kobuki_mrac -> kobuki_node: the MRAC compensator in drop-in mode between
  the last velocity stage of Nav2 and the base.

    Nav2 controller_server (cmd_vel_nav) -> velocity_smoother (cmd_vel_smoothed)
      -> collision_monitor (cmd_vel) -> mrac_compensator -> kobuki_node (commands/velocity)

  ros2 launch kobuki_mrac nav2.launch.xml                       # after Nav2's collision monitor
  ros2 launch kobuki_mrac nav2.launch.xml input:=cmd_vel_smoothed   # no collision monitor
  ros2 launch kobuki_mrac nav2.launch.xml input:=cmd_vel_nav        # controller_server alone
  ros2 launch kobuki_mrac nav2.launch.xml calibration:=runs/calibration/dropin.yaml

  Start Nav2 (or teleop_twist_keyboard, remapped to the input) and kobuki_node as usual; nothing
  else may publish on the output topic.
-->
<launch>
  <arg name="input" default="cmd_vel"
       description="velocity requests: collision_monitor's output (cmd_vel), velocity_smoother's (cmd_vel_smoothed) or controller_server's (cmd_vel_nav)"/>
  <arg name="output" default="commands/velocity"
       description="the base's command topic (kobuki_node: commands/velocity)"/>
  <arg name="odom" default="odom" description="the base's odometry (kobuki_node: odom)"/>
  <arg name="params_file" default="$(find-pkg-share kobuki_mrac)/config/nav2.yaml"
       description="compensator parameters"/>
  <arg name="calibration" default="$(find-pkg-share kobuki_mrac)/config/nav2.yaml"
       description="dropin.yaml of kobuki_mrac calibrate, loaded after params_file (theta0; the creep's inverse)"/>
  <arg name="namespace" default="" description="namespace of the compensator"/>
  <arg name="use_sim_time" default="false" description="run on /clock"/>

  <node pkg="kobuki_mrac" exec="mrac_compensator" name="mrac_compensator"
        namespace="$(var namespace)" output="screen">
    <param from="$(var params_file)"/>
    <param from="$(var calibration)"/>
    <param name="use_sim_time" value="$(var use_sim_time)"/>
    <remap from="cmd_vel_in" to="$(var input)"/>
    <remap from="cmd_vel" to="$(var output)"/>
    <remap from="odom" to="$(var odom)"/>
  </node>
</launch>
