# flexbeam parameters: the paper's scenario (Tables 1 and 2), equal to the schema defaults.
# The same names serve `flexbeam ... --params-file` and the ROS 2 nodes (--ros-args --params-file).
# Generated from flexbeam_msgs_py.params.schema: python tools/param_table.py --write
# Observer mirrors (observer.beam.*, observer.arm.*, ...) are left out: they follow the plant.
/**:
  ros__parameters:
    model:
      preset: paper
      beam_weight: false
      floating_frame: false
      geometric_stiffening: false
    arm:
      link_lengths: [0.7, 0.6, 0.2]
      com_distances: [0.35, 0.35, 0.17]
      masses: [8.0, 8.0, 4.0]
      inertias: [0.00037, 0.00037, 0.00037]
    beam:
      flexural_rigidity: 20.0
      linear_density: 0.5
      length: 1.0
      modes: 8
      damping_ratio: 0.0
      sample_points: 21
    gravity: 9.81
    sim:
      rate_hz: 1000.0
      max_substeps: 1000
      field_rate_hz: 100.0
      real_time_factor: 1.0
      start_timeout: 5.0
      command_lag: 1
      initial_positions: [2.2, 1.7, 0.2]
      initial_velocities: [0.0, 0.0, 0.0]
      initial_tip_deflection: 0.0
      no_command_torque: zero
      kernels: auto
      blowup_energy_rtol: 0.05
      blowup_energy_atol: 0.001
    observer:
      kp: [22.0, 17.0, 8.0]
      kd: [37.0, 10.0, 7.0]
      initial_offset: [0.05, 0.05, 0.05]
      injection_sign: corrected
      variant: paper
      torque_source: effort
      velocity_filter_hz: 50.0
      injected_decay_rate: 1.0
      injected_measurement_weight: 0.0001
    controller:
      target_positions: [2.3, 1.8, 0.1]
      k1: [50.0, 20.0, 12.0]
      k2: [45.0, 20.0, 9.0]
      k3: [10.0, 10.0, 10.0]
      k3_form: norm
      k3_filter_hz: 2.0
      torque_limits: [200.0, 200.0, 200.0]
      gravity: paper
      variant: paper
      timeout: 0.05
      damping:
        modes: 1
        position_gains: [-4735.132, 86.226, 40.579]
        velocity_gains: [20.047, -31.236, 4.0]
        washout_hz: 0.318
    faults:
      seed: 0
      position_noise_std: [0.0, 0.0, 0.0]
      velocity_noise_std: [0.0, 0.0, 0.0]
      encoder_counts_per_rev: 0
      velocity_from_difference: false
      measurement_delay_periods: 0
      drop_probability: 0.0
      drop_burst_length: 1
      torque_delay_periods: 0
      actuator_torque_limits: [0.0, 0.0, 0.0]
    input:
      gap_periods: 20
      warn_interval: 1.0
    joints: [joint1, joint2, joint3]
