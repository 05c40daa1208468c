# The paper's field trial (section VI, Field Tests): Turtlebot2 in a warehouse, 13x13 grid at
# 0.35 m, five 0.5 x 0.5 m cardboard boxes, a desired map from three lights, four configured
# 1440-lumen lights (the environment with two purposely placed unknown lights; the other one,
# five configured and none unknown, is field-no-unknown.yaml, same boxes and desired map).
# Obstacles and target lights are drawn from env_seed like the simulated levels unless listed (the measured layout, commented out at the end; see
# params/levels/README.md); the unknown lights only feed the simulated truth (a real run
# measures the real ones). reflectivity: the authors' field fit (0.61-0.65); `lightplace
# calibrate` replaces it in the config folder's copy (docs/field-day.md, Calibrate).
name: field
n_obstacles: 5
obstacle_side_range: [0.5, 0.5]
n_unknown_lights: 2
unknown_brightness: 1.0      # 1800 lm wall lights vs 1440 lm configured ones: clipped to 1
n_target_lights: 3
n_configured_lights: 4
reflectivity: 0.63
grid: [13, 13]
spacing: 0.35

# The measured layout, in metres from the grid's corner (cell (0, 0) spans [0, 0.35]^2; the
# workspace is [0, 4.55] x [0, 4.55]). Uncomment and enter your measurements: each list
# replaces the seeded draw of that part (the counts above must match, or leave them out).
# obstacles:                          # box: [centre x, centre y, width, height]
#   - {box: [1.20, 1.00, 0.5, 0.5]}
#   - {box: [3.30, 1.40, 0.5, 0.5]}
#   - {box: [2.30, 2.30, 0.5, 0.5]}
#   - {box: [1.00, 3.40, 0.5, 0.5]}
#   - {box: [3.50, 3.60, 0.5, 0.5], reflectivity: 0.4}   # another material than the others
# target_lights:                      # [x, y], full brightness: they define the desired map
#   - [0.6, 2.2]
#   - [2.3, 3.9]
#   - [3.9, 2.5]
