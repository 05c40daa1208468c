"""rosbag2-compatible MCAP bags: writing (``writer``), reading (``reader``), schemas and QoS
metadata (``schema``), mission summaries (``info``) and offline belief rebuilds (``rebuild``).

Pure Python (mcap, mcap-ros2-support, numpy): no rclpy here; the recorder node and the replay
command add the ROS side.
"""
