# Copyright 2026 The kobuki_mrac authors
# Licensed under the Apache License, Version 2.0 (see LICENSE).
#
# The paper preset: section 5's run over topics, circle R = 2 m at 2 m/s (w_r = 1 rad/s), the
# Pioneer 3-DX plant (Martins et al. 2008) with the limits off (.inf), on the ideal simulated
# base, every value in force stated. Beyond a Kobuki's 0.7 m/s: simulation only. The second run
# (step disturbances of 0.5 on v_ref at 15 s and on w_ref at 10 s): on fake_kobuki
# `disturbances: {time: [15.0, 10.0], dv: [0.5, 0.0], dw: [0.0, 0.5]}`.
/**/trajectory_generator:
  ros__parameters:
    autostart: true
    circle:
      cx: 0.0
      cy: 0.0
      phase: 0.0
      radius: 2.0
      speed: 2.0
    control_period: 0.02
    frame_id: odom
    laps: 0
    path_step: 0.1
    preview: 0.1
    start_delay: 0.0
    trajectory: circle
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
      v_max: .inf
      w_max: .inf
    reference_timeout: 0.5
    tangent:
      b: 10.0
      zeta: 0.707
/**/mrac_compensator:
  ros__parameters:
    input_mode: paired  # u_c of kinematic_controller paired by stamp (nav2.yaml: velocity)
    request_timeout: 0.5  # used in the velocity (drop-in) mode only
    control_period: 0.02
    enable_stamped_cmd_vel: false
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
    input_timeout: 0.3
    limits:
      a_max: 0.0
      a_min: 0.0
      alpha_max: 0.0
      alpha_min: 0.0
      v_max: .inf
      w_max: .inf
    mode: mrac
    mrac:
      a_m: [20.0, 20.0]
      b_m: [0.0, 0.0]
      dead_zone: 0.0
      delta_max: [2.0, 1.0, 1.0, 2.0, 2.0, 1.0, 1.0, 2.0]
      feedforward: 1.0
      freeze_on_saturation: true
      handoff: 0.0
      gamma: [1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0]
      indirect: true
      normalize: true
      q: [1.0, 1.0]
      sigma: 0.2
      unit_dc_gain: false  # the paper's base has no integral action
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
      coupling_max: 0.5
      delay_max: 0  # the paper's plant has no delay
      delay_steps: 0
      error_dead_zone: [0.0, 0.0]
      forgetting: 0.995
      gain_max: 5.0
      gain_min: 0.2
      min_regressor: 0.02
      offset_max: 0.0
      p0: 1.0
      p_max: 10.0
      tau_max: 5.0
      tau_min: 0.02
    supervisor:  # the adaptation supervisor (kobuki_mrac/app/supervisor.py)
      enabled: false  # the paper's scheme, unsupervised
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
    theta0: [0.25, 0.25, 0.0, 1.0, 0.0, 1.0]
/**/fake_kobuki:
  ros__parameters:
    plant: theta  # the paper reproduction runs the theta model
    wheels:  # the wheel-level Kobuki (kobuki_mrac/core/wheels.py); used with plant: wheels
      battery_voltage: 15.5
      floor: hard
      payload: [0.0, 0.0, 0.0]  # mass [kg], x, y [m]
      payload_change:
        payload: [0.0, 0.0, 0.0]
        time: -1.0
      pid: factory  # the documented gains, proportional-dominant
      pid_gains: 1.0
      pid_rate: 100.0
      speed_filter: 0.01
    accel_limiter: false
    base_frame: base_footprint
    command_delay: 0
    command_encoding: false
    command_timeout: 0.6
    control_period: 0.02
    disturbances:
      dv: [0.0]
      dw: [0.0]
      time: [-1.0]
    enable_stamped_cmd_vel: false
    encoders: false
    gyro: false
    gyro_bias: 0.001
    gyro_noise: 0.002
    limits:
      a_max: 0.0
      a_min: 0.0
      alpha_max: 0.0
      alpha_min: 0.0
      v_max: .inf
      w_max: .inf
    lockstep: false
    lockstep_autostart: true
    lockstep_subscribers: 2
    lockstep_timeout: 1.0
    odom_frame: odom
    seed: 0
    start_pose: [2.0, 0.0, 1.5707963267948966]
    theta: [0.2604, 0.2509, -0.000499, 0.9965, 0.00263, 1.0768]
    theta_change:
      theta: [0.2604, 0.2509, -0.000499, 0.9965, 0.00263, 1.0768]
      time: -1.0
    velocity_noise: [0.0, 0.0]
    wheel_left_joint_name: wheel_left_joint
    wheel_right_joint_name: wheel_right_joint
