# Task level B (paper Table). Same values as lightplace_ros.core.light.scenario.LEVELS["B"].
name: B
n_obstacles: 12
n_unknown_lights: 60
n_target_lights: 9
n_configured_lights: 15
unknown_brightness: 0.1
obstacle_side_range: [0.35, 0.7]
reflectivity: 0.35
grid: [13, 13]
spacing: 0.35
