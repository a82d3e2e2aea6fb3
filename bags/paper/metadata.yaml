rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    flexbeam.parameters: "/**:\n  ros__parameters:\n    model:\n      preset: paper\n\
      \      beam_weight: false\n      floating_frame: false\n      geometric_stiffening:
      false\n    arm:\n      link_lengths: [0.7, 0.6, 0.2]\n      com_distances: [0.35,
      0.35, 0.17]\n      masses: [8.0, 8.0, 4.0]\n      inertias: [0.00037, 0.00037,
      0.00037]\n    beam:\n      flexural_rigidity: 20.0\n      linear_density: 0.5\n\
      \      length: 1.0\n      modes: 8\n      damping_ratio: 0.0\n      sample_points:
      21\n    gravity: 9.81\n    sim:\n      rate_hz: 1000.0\n      field_rate_hz:
      100.0\n      real_time_factor: 1.0\n      initial_positions: [2.2, 1.7, 0.2]\n\
      \      initial_velocities: [0.0, 0.0, 0.0]\n      initial_tip_deflection: 0.0\n\
      \      no_command_torque: zero\n      blowup_energy_rtol: 0.05\n      blowup_energy_atol:
      0.001\n    observer:\n      kp: [22.0, 17.0, 8.0]\n      kd: [37.0, 10.0, 7.0]\n\
      \      initial_offset: [0.05, 0.05, 0.05]\n      injection_sign: corrected\n\
      \      variant: paper\n      torque_source: effort\n      velocity_filter_hz:
      50.0\n      injected_decay_rate: 1.0\n      injected_measurement_weight: 0.0001\n\
      \    controller:\n      target_positions: [2.3, 1.8, 0.1]\n      k1: [50.0,
      20.0, 12.0]\n      k2: [45.0, 20.0, 9.0]\n      k3: [10.0, 10.0, 10.0]\n   \
      \   k3_form: norm\n      k3_filter_hz: 2.0\n      torque_limits: [200.0, 200.0,
      200.0]\n      gravity: paper\n      variant: paper\n      timeout: 0.05\n  \
      \    damping:\n        modes: 1\n        position_gains: [-4735.132, 86.226,
      40.579]\n        velocity_gains: [20.047, -31.236, 4.0]\n        washout_hz:
      0.318\n    faults:\n      seed: 0\n      position_noise_std: [0.0, 0.0, 0.0]\n\
      \      velocity_noise_std: [0.0, 0.0, 0.0]\n      encoder_counts_per_rev: 0\n\
      \      velocity_from_difference: false\n      measurement_delay_periods: 0\n\
      \      drop_probability: 0.0\n      drop_burst_length: 1\n      torque_delay_periods:
      0\n      actuator_torque_limits: [0.0, 0.0, 0.0]\n    input:\n      gap_periods:
      20\n      warn_interval: 1.0\n    joints: [joint1, joint2, joint3]\n"
  duration:
    nanoseconds: 10000000000
  files:
  - duration:
      nanoseconds: 10000000000
    message_count: 46010
    path: paper.mcap
    starting_time:
      nanoseconds_since_epoch: 0
  message_count: 46010
  relative_file_paths:
  - paper.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 0
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 10001
    topic_metadata:
      name: /joint_states
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  - message_count: 10001
    topic_metadata:
      name: /effort_controller/commands
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: std_msgs/msg/Float64MultiArray
      type_description_hash: 
        RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f
  - message_count: 10001
    topic_metadata:
      name: /clock
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 1
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: rosgraph_msgs/msg/Clock
      type_description_hash: 
        RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564
  - message_count: 1001
    topic_metadata:
      name: /flexbeam/truth/beam
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: sensor_msgs/msg/PointCloud2
      type_description_hash: 
        RIHS01_9198cabf7da3796ae6fe19c4cb3bdd3525492988c70522628af5daa124bae2b5
  - message_count: 1001
    topic_metadata:
      name: /flexbeam/estimate/beam
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: sensor_msgs/msg/PointCloud2
      type_description_hash: 
        RIHS01_9198cabf7da3796ae6fe19c4cb3bdd3525492988c70522628af5daa124bae2b5
  - message_count: 1001
    topic_metadata:
      name: /flexbeam/truth/tip
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: geometry_msgs/msg/PointStamped
      type_description_hash: 
        RIHS01_4c0296af86e01e562e9e0405d138a01537247580076c58ea38d7923ac1045897
  - message_count: 1001
    topic_metadata:
      name: /flexbeam/estimate/tip
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: geometry_msgs/msg/PointStamped
      type_description_hash: 
        RIHS01_4c0296af86e01e562e9e0405d138a01537247580076c58ea38d7923ac1045897
  - message_count: 1001
    topic_metadata:
      name: /flexbeam/truth/root_wrench
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: geometry_msgs/msg/WrenchStamped
      type_description_hash: 
        RIHS01_8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77
  - message_count: 1001
    topic_metadata:
      name: /flexbeam/estimate/root_wrench
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: geometry_msgs/msg/WrenchStamped
      type_description_hash: 
        RIHS01_8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77
  - message_count: 10001
    topic_metadata:
      name: /flexbeam/estimate/joint_states
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  version: 9
