# The paper's other field room (section VI, Field Tests): the environment with no purposely
# placed unknown lights, where the robot places five configured lights. Everything else is
# params/levels/field.yaml's: the same 13x13 grid at 0.35 m, the same five 0.5 x 0.5 m boxes
# and the same desired map from three lights for the same env_seed (the boxes and the target
# lights are drawn before, and apart from, the unknown lights: test/test_field_rooms.py).
# Choose it with `lightplace field --level field-no-unknown` (params/levels/README.md). The
# window light and the other unplanned light of the real room are measured, never listed.
# If you enter the measured boxes or target lights in field.yaml, enter the same ones here.
name: field-no-unknown
n_obstacles: 5
obstacle_side_range: [0.5, 0.5]
n_unknown_lights: 0
unknown_brightness: 1.0
n_target_lights: 3
n_configured_lights: 5
reflectivity: 0.63
grid: [13, 13]
spacing: 0.35

# The measured layout (see field.yaml): the same lists as there.
# obstacles:                          # box: [centre x, centre y, width, height]
#   - {box: [1.20, 1.00, 0.5, 0.5]}
#   - {box: [3.30, 1.40, 0.5, 0.5]}
#   - {box: [2.30, 2.30, 0.5, 0.5]}
#   - {box: [1.00, 3.40, 0.5, 0.5]}
#   - {box: [3.50, 3.60, 0.5, 0.5], reflectivity: 0.4}
# target_lights:                      # [x, y], full brightness: they define the desired map
#   - [0.6, 2.2]
#   - [2.3, 3.9]
#   - [3.9, 2.5]
