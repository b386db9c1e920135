"""The ROS side of compliant_arm_analysis: nodes and executables that import rclpy (the pure core
beside it does not)."""
