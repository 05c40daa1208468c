"""lightplace: active signal emitter placement as a ROS 2 Jazzy node graph."""
