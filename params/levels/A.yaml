# Task level A (paper Table). Same values as lightplace_ros.core.light.scenario.LEVELS["A"].
name: A
n_obstacles: 8
n_unknown_lights: 40
n_target_lights: 7
n_configured_lights: 10
unknown_brightness: 0.1
obstacle_side_range: [0.35, 0.7]
reflectivity: 0.35
grid: [13, 13]
spacing: 0.35
