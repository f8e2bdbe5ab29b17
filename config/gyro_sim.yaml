# gyro_sim behind a simulated robot: the simulator's ideal IMU is the truth (truth/imu), the
# CBERB model adds the device's errors, and imu/data_raw goes to the robot's stack.
#
#   ros2 run cberb_ros gyro_sim --ros-args \
#     --params-file $(ros2 pkg prefix cberb_ros)/share/cberb_ros/config/gyro_sim.yaml \
#     -r truth/imu:=/imu -r imu/data_raw:=/imu/gyro
#
# A three-axis unit: one CBERB gyro per body axis (REP 103), each with its own device and
# random stream; imu/data_raw carries the three rates. `sensitive_axis: x`, `y` or `z`
# measures one axis instead. The truth's linear acceleration (gravity included) deflects
# each device; the mode-matching loop (mode_match_tracking) holds each gyro's match under it,
# as a product's tuning loop does (without it, gravity across a drive axis reopens the split
# and reads about 1.7 rad/s at rest: `cberb budget`, g_dead_band). Every parameter:
# README.md "Parameters", docs/nodes.md.
/**/gyro_sim:
  ros__parameters:
    use_sim_time: true      # the sample grid runs on the simulator's /clock
    input: imu              # truth/imu (sensor_msgs/Imu): angular velocity, linear acceleration
    truth_timeout_s: 0.5    # diagnostics WARN after this much silence (node clock); output held
    sensitive_axis: xyz     # three gyros, one per body axis
    frame_id: imu_link      # frame_id of imu/data_raw, imu/temperature, spin_rate_applied
    publish_rate: 200.0     # Hz, samples on the node clock
    seed: 0                 # same seed, same noise
    noise: true             # tracker noise, lag, drift, bias-reference noise (false: ideal)
    mode_match: true        # drive bias chosen to match the modes at vdc_sense
    mode_match_tracking: true   # a loop retunes each drive bias to hold the match (gravity, temperature)
    mode_match_tracking_bandwidth_hz: 10.0   # fast enough to follow a robot's attitude
    vdc_sense: 5.0          # V
    temperature_k: 300.0    # K
