# gyro_sim behind a simulated robot: the simulator's ideal IMU is the truth (truth/imu), the
# CBERB model adds the device's errors, and imu/data_raw goes to the robot's stack.
#
#   ros2 run cberb_ros gyro_sim --ros-args \
#     --params-file $(ros2 pkg prefix cberb_ros)/share/cberb_ros/config/gyro_sim.yaml \
#     -r truth/imu:=/imu -r imu/data_raw:=/imu/gyro
#
# One gyro_sim measures one axis, `sensitive_axis` (x, y or z of the REP 103 body frame);
# run one per axis (each in its own namespace) for a three-axis gyro. Every parameter:
# README.md "Parameters", docs/nodes.md.
/**/gyro_sim:
  ros__parameters:
    use_sim_time: true      # the sample grid runs on the simulator's /clock
    input: imu              # truth/imu (sensor_msgs/Imu): angular velocity, linear acceleration
    truth_timeout_s: 0.5    # diagnostics WARN after this much silence (node clock); output held
    sensitive_axis: z       # the yaw rate of a ground robot
    frame_id: imu_link      # frame_id of imu/data_raw, imu/temperature, spin_rate_applied
    publish_rate: 200.0     # Hz, samples on the node clock
    seed: 0                 # same seed, same noise
    noise: true             # tracker noise, lag, drift, bias-reference noise (false: ideal)
    mode_match: true        # drive bias chosen to match the modes at vdc_sense
    vdc_sense: 5.0          # V
    temperature_k: 300.0    # K
