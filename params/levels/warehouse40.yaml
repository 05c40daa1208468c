# Warehouse-size task level: 40x40 cells of 0.35 m (14 m x 14 m), issue 17.
#
# Scaling rule: level A's densities kept per unit area. The grid has 1600 / 169 = 9.47 times
# level A's cells, so every count is level A's times 9.47, rounded to the nearest integer:
#   obstacles 8 -> 76, unknown lights 40 -> 379, target lights 7 -> 66, configured lights 10 -> 95.
# Obstacle sizes, brightness, reflectivity, spacing and clip distance are level A's: a warehouse
# is a larger room of the same clutter, not a room of larger clutter.
name: warehouse40
n_obstacles: 76
n_unknown_lights: 379
n_target_lights: 66
n_configured_lights: 95
unknown_brightness: 0.1
obstacle_side_range: [0.35, 0.7]
reflectivity: 0.35
grid: [40, 40]
spacing: 0.35
