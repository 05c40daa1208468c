# Field mission (paper section VI, Field Tests) on a Turtlebot2: ROS 2 params file for
# launch/field.launch.py, `lightplace field` and `lightplace operator`; `lightplace config init`
# copies it into the config folder, where it is edited (docs/reference/field-files.md).
# `/**` = every node: all build the same scenario (params/levels/field.yaml) from the seeds.
/**:
  ros__parameters:
    level: "field"             # params/levels/field.yaml: 13x13 grid, 0.35 m, 5 boxes, 4 lights
    env_seed: 1                # obstacle / target-light layout
    seed: 0                    # start cell and the components' random streams
    steps: 70                  # the field trial's 70 steps
    model: "factor-graph"
    trigger: "logprob"
    trigger_param: 1.07
    # Re-configuration budget: the operator moves four lights for each re-configuration (a few
    # minutes), and Logprob 1.07 alone has no limit (RESULTS.md, trigger study). At most 4
    # re-configurations, at least 10 steps (about a quarter of an hour of driving) apart: five
    # placements by hand in a 70-step run, the belief has ten new measurements before each
    # re-configuration, and the last one can still come at step 40-70 where the belief is best.
    max_reconfigurations: 4
    min_steps_between_reconfigurations: 10
    placer: "improved"
    planner: "pomcpow"
    planner_depth: 7           # the authors' field planner depth (simulation: 15)
    fixed_brightness: 1.0      # the 1440-lumen lights cannot be dimmed: placed and shown at full
    sensor_noise_std: 1.0      # unused on the robot (no simulated sensor)
    grid_nx: 13
    grid_ny: 13

turtlebot_bridge:
  ros__parameters:
    grid_origin_x: 0.0         # odom-frame position of the grid's corner (world (0, 0))
    grid_origin_y: 0.0
    grid_yaw: 0.0              # rotation of the grid's x axis in the odom frame (rad)
    odom_frame: "odom"
    position_tolerance: 0.05   # m
    heading_tolerance: 0.15    # rad
    max_linear: 0.2            # m/s
    max_angular: 1.0           # rad/s
    goal_timeout: 30.0         # s per one-cell goal
    stall_timeout: 5.0         # s without progress -> blocked

serial_lux:
  ros__parameters:
    device: "/dev/ttyACM0"     # the lux sensor's USB-serial microcontroller, one reading a line
    baud: 115200
    silence_timeout: 2.0       # s

light_sensor:
  ros__parameters:
    buffer_size: 15            # readings per stop; their median is the measurement
    buffer_timeout: 5.0        # s at a stop before a silent sensor is reported (mission pauses)
    measurement_variance: 1.0  # floor of the median's variance (model units^2)
    pose_timeout: 1.0
    sensor_intensity_constant: 3070.811   # `lightplace calibrate` writes this (authors' fit)

operator:
  ros__parameters:
    response_timeout: 600.0    # s for a person to place the lights and confirm
    feedback_period: 1.0       # s between action feedback messages while the operator works
