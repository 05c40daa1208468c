# Simulated mission defaults for every node of the graph (ROS 2 params file; `/**` = all nodes).
# Every node builds the same scenario from (level, env_seed, seed) and takes the same mission
# settings, so they agree on the world and each draws its own seeded random stream.
# `ros2 launch lightplace_ros sim.launch.py` uses this file; `lightplace graph` passes the same
# values as -p overrides from its flags (defaults = core.mission.MissionSettings = this file).
/**:
  ros__parameters:
    level: "A"                 # task level A, B, C (params/levels/<L>.yaml) or a level file path
    env_seed: 1                # obstacles, unknown lights, target lights
    seed: 0                    # robot start cell and every component's random stream
    steps: 100                 # mission steps (move + sense); the paper's simulations use 100
    model: "factor-graph"      # belief: factor-graph (proposed) or gp (residual-GP baseline)
    trigger: "logprob"         # logprob | every | first | last
    trigger_param: 1.07        # Logprob alpha (paper's best) or the Every-n period
    placer: "improved"         # improved (exact brightness + position search) | nelder-mead (paper)
    planner: "pomcpow"         # pomcpow | greedy | random
    planner_depth: 0           # POMCPOW depth; 0 = params/planner.yaml's (15; the field uses 7)
    fixed_brightness: 0.0      # lights that cannot be dimmed shine at this (0, 1]; 0 = dimmable
    trigger_statistic: "authors"   # what Logprob watches: authors (sigma_s + sigma_u) | exact | placement
    regime: "default"          # study regime (params/regimes.yaml): default | dim-unknown
    max_reconfigurations: 0    # re-configurations allowed after the initial one; 0 = unlimited
    min_steps_between_reconfigurations: 0   # steps from one placement to the next; 0 = any
    sensor_noise_std: 1.0      # simulated sensor noise (sensor units)
    grid_nx: 13                # must match the level's grid (checked at start)
    grid_ny: 13
