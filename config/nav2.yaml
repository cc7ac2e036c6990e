# Copyright 2026 The kobuki_mrac authors
# Licensed under the Apache License, Version 2.0 (see LICENSE).
#
# Nav2 (or teleop) -> kobuki_mrac -> kobuki_node: the compensator alone, in drop-in mode, as the
# last stage before the base (launch/nav2.launch.xml starts it with the remaps):
#
#   Nav2 controller_server (cmd_vel_nav) -> velocity_smoother (cmd_vel_smoothed)
#     -> collision_monitor (cmd_vel) -> mrac_compensator (cmd_vel_in -> commands/velocity)
#     -> kobuki_node
#
#   ros2 run kobuki_mrac mrac_compensator --ros-args --params-file config/nav2.yaml \
#       -r cmd_vel_in:=cmd_vel -r cmd_vel:=commands/velocity
#
# No trajectory_generator, no kinematic_controller: Nav2's controller is the kinematic layer.
# Overlay the params.yaml of `kobuki_mrac calibrate` (its theta0) after this file.
mrac_compensator:
  ros__parameters:
    scenario: kobuki-eight  # defaults only; the base is the robot
    limits: kobuki  # 0.7 m/s, pi rad/s: requests beyond are scaled into them (curvature kept)
    input_mode: velocity  # drop-in: hold the last request, one update per odometry sample
    request_timeout: 0.5  # [s] a silent source stops the base (over 5 Hz teleop, < 0.6 s)
    use_stamped: false  # Nav2 Jazzy's default (enable_stamped_cmd_vel: false); kobuki_node: Twist
    mode: mrac
    theta0_set: kobuki_nominal  # an assumption: run `kobuki_mrac calibrate` and overlay theta0
    input_timeout: 0.3  # odometry watchdog, well under kobuki_node's 0.6 s
    # the robot gains of config/turtlebot2.yaml (what the velocity-tracking benchmark measures):
    # a slower reference model, 10x less adaptation gain, a dead zone at the encoder noise
    a_m: [10.0, 10.0]
    gamma: [100.0, 100.0, 100.0, 100.0, 100.0, 100.0, 100.0, 100.0]
    dead_zone: 0.005
    sigma: 0.5
    feedforward: 0.909  # (1 + exp(-a_m dt)) / 2: kobuki_node's velocities are encoder means
    rls:
      delay_steps: 1  # the base executes a command one 20 ms packet later
      forgetting: 0.998
      error_dead_zone: [0.005, 0.01]
