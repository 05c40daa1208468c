# The two-node smoke graph for `lightplace launch` / `lightplace smoke` (pip installs).
# launch/smoke.launch.py starts the same graph with `ros2 launch` on a full ROS install.
nodes:
  - name: talker
    module: lightplace_ros.nodes.smoke_talker
    parameters: {rate_hz: 10.0}
  - name: listener
    module: lightplace_ros.nodes.smoke_listener
    parameters: {n_lights: 2, timeout_s: 30.0}
    on_exit: shutdown
