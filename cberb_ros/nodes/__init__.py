"""rclpy nodes of cberb_ros; the only subpackage that imports rclpy.

``gyro_sim`` and ``rate_estimator`` are the console-script modules (kept light so Ctrl-C is
clean from the first moment); the node classes live in ``_gyro_sim_node`` and
``_rate_estimator_node``, the shared parameter handling in ``_parameters`` and ``_common``.
"""
