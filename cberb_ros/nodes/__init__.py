"""rclpy nodes of cberb_ros (the only place that imports rclpy): gyro_sim, rate_estimator."""
