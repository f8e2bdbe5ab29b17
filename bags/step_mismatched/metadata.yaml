rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 2990000000
  starting_time:
    nanoseconds_since_epoch: 1700000000000000000
  message_count: 1802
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
  - topic_metadata:
      name: /imu/temperature
      type: sensor_msgs/msg/Temperature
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
      type_description_hash: RIHS01_72514a14126ab9f8a9abec974c78e5610a367b59db5da355ff1fb982d5bad4b8
    message_count: 300
  - topic_metadata:
      name: /spin_rate_applied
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
    message_count: 1802
  custom_data:
    cberb_ros.format: '2'
    cberb_ros.version: 0.4.0
    cberb_ros.source: simulate
    cberb_ros.parameters: '{"amplitude_drive_m": 2e-07, "amplitude_sense_m": 2e-07,
      "beam_length": 0.0004, "beam_thickness": 1e-05, "beam_width": 1e-05, "bias_drift_v_per_sqrt_s":
      5e-08, "bias_flicker_v": 2e-07, "bias_noise_v_per_sqrt_hz": 5e-08, "bias_reference_shared":
      false, "body_length": 0.0001, "body_thickness": 1e-05, "body_width": 0.0002,
      "density": 2330.0, "device_spread": 0.0, "drift_hz_per_sqrt_s": 0.0001, "eccentricity":
      5e-05, "electrode_width": 1e-05, "frame_id": "imu_link", "gap": 2e-06, "input":
      "command", "misalignment_rad": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], "misalignment_std_rad":
      0.0, "mode_match": false, "mode_match_tracking": false, "mode_match_tracking_bandwidth_hz":
      0.1, "noise": true, "permittivity": 8.854e-12, "profile": "step", "profile_amplitude":
      20.0, "profile_offset": 10.0, "profile_period": 1.0, "publish_rate": 100.0,
      "quality_factor": 10000.0, "reference_temperature_k": 300.0, "seed": 2, "sensitive_axis":
      "x", "temperature_compensation": false, "temperature_input": false, "temperature_k":
      300.0, "temperature_rate_k_per_s": 0.0, "temperature_sensor_noise_k": 0.01,
      "thermal_expansion_per_k": 2.6e-06, "thermomechanical_noise": true, "tracker_bandwidth_hz":
      50.0, "truth_timeout_s": 0.5, "vdc_drive": 10.0, "vdc_sense": 5.0, "white_noise_hz_per_sqrt_hz":
      0.0001, "youngs_modulus": 160000000000.0, "youngs_modulus_tc_per_k": -6e-05}'
    cberb_ros.command: cberb simulate --profile step --amplitude 20.0 --period 1.0
      --offset 10.0 --duration 3.0 --rate 100.0 --seed 2 --vdc-drive 10.0 --vdc-sense
      5.0 --quality-factor 10000.0 --noise --white-noise 0.0001 --drift 0.0001 --tracker-bandwidth
      50.0 --thermomechanical-noise --amplitude-drive-m 2e-07 --amplitude-sense-m
      2e-07 --bias-noise-v-per-sqrt-hz 5e-08 --bias-flicker-v 2e-07 --bias-drift-v-per-sqrt-s
      5e-08 --no-bias-reference-shared --temperature-k 300.0 --temperature-rate 0.0
      --temperature-sensor-noise-k 0.01 --no-temperature-compensation --no-mode-match-tracking
      --mode-match-tracking-bandwidth-hz 0.1 --sensitive-axis x --device-spread 0.0
      --misalignment-std 0.0 --frame-id imu_link --start-ns 1700000000000000000 --output
      bags/step_mismatched
    cberb_ros.operating_point: '{"vdc_drive_v": 10.0, "vdc_sense_v": 5.0, "quality_factor":
      10000.0, "zero_rate_lower_hz": 14843.594721737792, "zero_rate_upper_hz": 14948.68998743664,
      "zero_rate_split_hz": 105.09526569884838, "max_rate_rad_s": 92994.99039445032}'
  ros_distro: ''
