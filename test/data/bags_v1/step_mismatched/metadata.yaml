rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 2990000000
  starting_time:
    nanoseconds_since_epoch: 1700000000000000000
  message_count: 1202
  topics_with_message_count:
  - topic_metadata:
      name: /spin_rate_cmd
      type: geometry_msgs/msg/Vector3Stamped
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_d4829622288cbb443886e7ea94ea5671a3b1be6bab4ad04224432a65f7d7887a
    message_count: 300
  - topic_metadata:
      name: /modal_frequencies
      type: geometry_msgs/msg/Vector3Stamped
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_d4829622288cbb443886e7ea94ea5671a3b1be6bab4ad04224432a65f7d7887a
    message_count: 300
  - topic_metadata:
      name: /imu/data_raw
      type: sensor_msgs/msg/Imu
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b
    message_count: 300
  - topic_metadata:
      name: /rate_estimate
      type: sensor_msgs/msg/Imu
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b
    message_count: 300
  - topic_metadata:
      name: /diagnostics
      type: diagnostic_msgs/msg/DiagnosticArray
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e
    message_count: 2
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - step_mismatched_0.mcap
  files:
  - path: step_mismatched_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1700000000000000000
    duration:
      nanoseconds: 2990000000
    message_count: 1202
  custom_data:
    cberb_ros.format: '1'
    cberb_ros.version: 0.1.0
    cberb_ros.source: simulate
    cberb_ros.parameters: '{"beam_length": 0.0004, "beam_thickness": 1e-05, "beam_width":
      1e-05, "body_length": 0.0001, "body_thickness": 1e-05, "body_width": 0.0002,
      "density": 2330.0, "drift_hz_per_sqrt_s": 0.0001, "eccentricity": 5e-05, "electrode_width":
      1e-05, "frame_id": "imu_link", "gap": 2e-06, "mode_match": false, "noise": true,
      "permittivity": 8.854e-12, "profile": "step", "profile_amplitude": 20.0, "profile_offset":
      10.0, "profile_period": 1.0, "publish_rate": 100.0, "quality_factor": 10000.0,
      "seed": 2, "sensitive_axis": "x", "tracker_bandwidth_hz": 50.0, "vdc_drive":
      10.0, "vdc_sense": 5.0, "white_noise_hz_per_sqrt_hz": 0.0001, "youngs_modulus":
      160000000000.0}'
    cberb_ros.command: cberb simulate --profile step --amplitude 20.0 --period 1.0
      --offset 10.0 --duration 3.0 --rate 100.0 --seed 2 --vdc-drive 10.0 --vdc-sense
      5.0 --quality-factor 10000.0 --white-noise 0.0001 --drift 0.0001 --tracker-bandwidth
      50.0 --sensitive-axis x --frame-id imu_link --start-ns 1700000000000000000 --output
      bags/step_mismatched
    cberb_ros.operating_point: '{"vdc_drive_v": 10.0, "vdc_sense_v": 5.0, "quality_factor":
      10000.0, "zero_rate_lower_hz": 14843.59472173779, "zero_rate_upper_hz": 14948.689987436643,
      "zero_rate_split_hz": 105.09526569885202, "max_rate_rad_s": 92994.99039444991}'
  ros_distro: ''
