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
# Overlay the dropin.yaml of `kobuki_mrac calibrate` (theta0, the creep's inverse) after this
# file (nav2.launch.xml calibration:=.../dropin.yaml).
/**/mrac_compensator:
  ros__parameters:
    input_mode: velocity  # drop-in: hold the last request, one update per odometry sample
    request_timeout: 0.5  # [s] a silent source stops the base (over 5 Hz teleop, < 0.6 s)
    enable_stamped_cmd_vel: false  # Nav2 Jazzy's default; kobuki_node takes Twist
    control_period: 0.02
    input_timeout: 0.3  # odometry watchdog, well under kobuki_node's 0.6 s
    limits:  # requests beyond are scaled into them (curvature kept)
      v_max: 0.7
      w_max: 3.141592653589793
    # before a calibration: the MRAC, never worse than the pass-through on the wheel-level
    # base. The dropin.yaml of `kobuki_mrac calibrate` turns this into `mode: kinematic` with
    # the inverse of your wheel loops' creep (integral.*), measured on your robot: 0.25 / 0.36
    # of the pass-through's error behind ramps on the wheel-level base, against 0.81 / 0.56
    # here; values not measured on the robot can be worse than nothing (README)
    mode: mrac
    integral:  # off until calibrated (kobuki_mrac/core/wheel_integral.py)
      alpha: [1.0, 1.0]
      tau: [1.25, 1.25]
    # the robot gains of config/turtlebot2.yaml but no command-rate feedforward (what the
    # velocity-tracking benchmark measures: kobuki_mrac.core.velocity_profiles.dropin_gains)
    mrac:
      a_m: [10.0, 10.0]
      dead_zone: 0.005
      feedforward: 0.0  # none: it would differentiate the request held between samples
      gamma: [5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0]
      handoff: 1.5  # [s] the steady correction handed to the firmware's integral (its creep)
      unit_dc_gain: false  # the hand-off above holds the steady state instead
      sigma: 0.5
    rls:
      delay_max: 3  # the delay is identified online among 0..3 packets
      delay_steps: 1  # the base executes a command one 20 ms packet later
      error_dead_zone: [0.005, 0.01]
      forgetting: 0.999
    supervisor:  # the adaptation supervisor (kobuki_mrac/app/supervisor.py)
      enabled: true
      window: 2.0
      chatter_ratio: 40.0
      tv_floor: [0.1, 0.5]
      saturation_max: 0.75
      prediction_error_max: [0.15, 0.35]
      prediction_fallback: [0.3, 1.0]
      bound_fraction_max: 0.9
      recover_time: 5.0
      recover_time_max: 60.0
      relapse_window: 10.0
      max_relapses: 1
      prediction_triggers: false
      warmup: 2.0
    # the nominal Kobuki, an assumption: run `kobuki_mrac calibrate` and overlay its theta0
    theta0: [0.25, 0.25, 0.0, 1.0, 0.0, 1.0]
