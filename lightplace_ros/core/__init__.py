"""Pure algorithms (numpy, scipy, gtsam). Nothing under this package imports rclpy or messages."""
