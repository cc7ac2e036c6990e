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

  The node chain on a TurtleBot2, against a running kobuki_node (it publishes odom and takes
  geometry_msgs/Twist on commands/velocity; the Jazzy port: cmd_vel_topic:=cmd_vel):

    ros2 launch kobuki_mrac turtlebot2.launch.xml [namespace:=NS] [params_file:=FILE]
                                                  [use_sim_time:=true|false]
                                                  [cmd_vel_topic:=commands/velocity]

  The generator rests on the start pose for start_delay (5 s), then drives one lap of the
  1.5 m x 1.5 m figure eight: clear the floor. test/test_launch_files.py checks every node,
  params file and remap of this file.
-->
<launch>
  <arg name="namespace" default="" description="namespace of every node"/>
  <arg name="params_file" default="$(find-pkg-share kobuki_mrac)/config/turtlebot2.yaml"
       description="ROS parameter file of the three nodes (every value in force)"/>
  <arg name="use_sim_time" default="false" description="run on /clock"/>
  <arg name="cmd_vel_topic" default="commands/velocity"
       description="the velocity command topic of kobuki_node"/>

  <!-- the compensator first: the command path (and its watchdog) exists before anything moves -->
  <node pkg="kobuki_mrac" exec="mrac_compensator" name="mrac_compensator"
        namespace="$(var namespace)" output="screen">
    <param from="$(var params_file)"/>
    <param name="use_sim_time" value="$(var use_sim_time)"/>
    <remap from="cmd_vel" to="$(var cmd_vel_topic)"/>
  </node>
  <node pkg="kobuki_mrac" exec="kinematic_controller" name="kinematic_controller"
        namespace="$(var namespace)" output="screen">
    <param from="$(var params_file)"/>
    <param name="use_sim_time" value="$(var use_sim_time)"/>
  </node>
  <node pkg="kobuki_mrac" exec="trajectory_generator" name="trajectory_generator"
        namespace="$(var namespace)" output="screen">
    <param from="$(var params_file)"/>
    <param name="use_sim_time" value="$(var use_sim_time)"/>
  </node>
</launch>
