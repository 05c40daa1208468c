# Task level C (paper Table). Same values as lightplace_ros.core.light.scenario.LEVELS["C"].
name: C
n_obstacles: 16
n_unknown_lights: 70
n_target_lights: 12
n_configured_lights: 20
unknown_brightness: 0.1
obstacle_side_range: [0.35, 0.7]
reflectivity: 0.35
grid: [13, 13]
spacing: 0.35
