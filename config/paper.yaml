# flexbeam parameters: the paper's scenario (Tables 1 and 2), equal to the schema defaults.
# The same names serve `flexbeam ... --params-file` and the ROS 2 nodes (--ros-args --params-file).
# Regenerate: python -c 'from flexbeam_msgs_py.parameters import *; print(to_ros_yaml(load_parameters()), end="")'
# Observer mirrors (observer.beam.*, observer.arm.*, ...) are left out: they follow the plant's values.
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
      field_rate_hz: 100.0
      real_time_factor: 1.0
      initial_positions: [2.2, 1.7, 0.2]
      initial_velocities: [0.0, 0.0, 0.0]
      initial_tip_deflection: 0.0
      no_command_torque: zero
    observer:
      kp: [22.0, 17.0, 8.0]
      kd: [37.0, 10.0, 7.0]
      initial_offset: [0.05, 0.05, 0.05]
      injection_sign: corrected
      variant: paper
      torque_source: effort
      velocity_filter_hz: 50.0
    controller:
      target_positions: [2.3, 1.8, 0.1]
      k1: [50.0, 20.0, 12.0]
      k2: [45.0, 20.0, 9.0]
      k3: [10.0, 10.0, 10.0]
      k3_form: norm
      torque_limits: [200.0, 200.0, 200.0]
      gravity: paper
      variant: paper
      timeout: 0.05
    joints: [joint1, joint2, joint3]
