# Copyright 2026 The kobuki_mrac authors
# Licensed under the Apache License, Version 2.0 (see LICENSE).
#
# The TurtleBot2 preset: the chain on a real Kobuki driven by kobuki_node (no fake_kobuki),
# every value in force stated (the nodes take nothing else: no scenario, no hidden default).
# kobuki_node publishes `odom` and subscribes geometry_msgs/Twist on `commands/velocity` (the
# Jazzy port: `cmd_vel`); launch/turtlebot2.launch.xml remaps the compensator's output:
#
#   ros2 launch kobuki_mrac turtlebot2.launch.xml
#
# Conservative gains for a first run on hardware (a slightly slower reference model than the
# default, dead zones at the encoder noise level, more leakage; the adaptation gain and the
# estimator memory are the defaults, measured on the wheel plant). Heading: kobuki_node
# takes yaw and yaw rate from the gyro, which is what the kinematic law and the w channel use.
/**/trajectory_generator:
  ros__parameters:
    autostart: true
    control_period: 0.02
    frame_id: odom
    laps: 1  # one lap of the 1.5 m x 1.5 m figure eight, then rest
    lemniscate:
      amplitude: 0.75
      cx: 0.0
      cy: 0.0
      period_s: 20.0
    path_step: 0.1
    preview: 0.1
    start_delay: 5.0  # at rest for 5 s after the start: clear the floor
    trajectory: lemniscate
/**/kinematic_controller:
  ros__parameters:
    control_period: 0.02
    controller: tangent
    dfl:
      kd: 4.0
      kp: 4.0
      velocity_source: measured
      xi_min: 0.05
    input:
      base_frame: ''
      future_tolerance: 1.0
      jump_distance: 0.2
      jump_yaw: 0.5
      max_position: 10000.0
      max_speed: 10.0
      max_yaw_rate: 20.0
      odom_frame: odom
    limits:
      a_max: 0.0
      a_min: 0.0
      alpha_max: 0.0
      alpha_min: 0.0
      v_max: 0.7  # the Kobuki limits
      w_max: 3.141592653589793
    reference_timeout: 0.5
    tangent:
      b: 10.0
      zeta: 0.707
/**/mrac_compensator:
  ros__parameters:
    input_mode: paired  # u_c of kinematic_controller paired by stamp (nav2.yaml: velocity)
    request_timeout: 0.5  # used in the velocity (drop-in) mode only
    control_period: 0.02
    enable_stamped_cmd_vel: false  # kobuki_node takes geometry_msgs/Twist
    frame_id: base_footprint
    input:
      base_frame: ''
      future_tolerance: 1.0
      jump_distance: 0.2
      jump_yaw: 0.5
      max_position: 10000.0
      max_speed: 10.0
      max_yaw_rate: 20.0
      odom_frame: odom
      suspect_hold: 2.0
    input_timeout: 0.3  # well under kobuki_node's 0.6 s command timeout
    limits:
      a_max: 0.0
      a_min: 0.0
      alpha_max: 0.0
      alpha_min: 0.0
      v_max: 0.7  # the Kobuki limits
      w_max: 3.141592653589793
    mode: mrac
    mrac:
      a_m: [10.0, 10.0]  # a little slower than the default 12 1/s
      b_m: [0.0, 0.0]
      dead_zone: 0.005  # one encoder tick per 20 ms is 4.3 mm/s
      delta_max: [2.0, 1.0, 1.0, 2.0, 2.0, 1.0, 1.0, 2.0]
      feedforward: 0.909  # (1 + exp(-a_m dt)) / 2: encoder means lag half a period
      freeze_on_saturation: true
      handoff: 0.0  # off: the paired mode tracks its own trajectory
      # the default: with the plain law (unit_dc_gain false) 10 chattered with a 40 ms speed filter
      gamma: [5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0]
      indirect: true
      normalize: true
      q: [1.0, 1.0]
      sigma: 0.5  # more leakage
      unit_dc_gain: true  # the firmware PID's integral holds the steady state
    integral:  # the inverse of the wheel loops' creep (kobuki_mrac/core/wheel_integral.py): off
      alpha: [1.0, 1.0]  # 1: none (config/nav2.yaml and calibrate's params.yaml set it)
      tau: [1.25, 1.25]  # [s]
    l1:  # the l1 mode only (kobuki_mrac/core/l1.py); the defaults
      omega_c: [0.5, 2.0]  # low-pass C bandwidth (v, w) [rad/s]
      sigma_max: [0.5, 2.0]
      feedforward: [0.0, 1.0]  # v: none, the kinematic command's jitter would pass (x 1/b)
      freeze_after: 0.2  # [s] of saturation: the RLS stops learning (a stall)
      nominal: rls
    rls:
      coupling_max: 0.1  # above every published |theta3|, |theta5| (0.084 at most)
      delay_max: 3  # the delay is identified online among 0..3 packets
      delay_steps: 1  # the base executes a command one 20 ms packet later
      error_dead_zone: [0.005, 0.01]  # ~3x the encoder / gyro noise
      forgetting: 0.999  # 20 s: a shorter memory follows the closed loop's own correlations
      gain_max: 5.0
      gain_min: 0.2
      min_regressor: 0.02
      offset_max: 0.0
      p0: 1.0
      p_max: 10.0
      tau_max: 5.0
      tau_min: 0.02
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
    # the nominal Kobuki: identify yours with `kobuki_mrac tune BAG`
    theta0: [0.25, 0.25, 0.0, 1.0, 0.0, 1.0]
