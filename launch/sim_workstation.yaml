# Workstation half of the simulated mission (docs/install-robot.md, "Robot + workstation"):
# belief, planner, placer and the mission monitor, which writes mission_result.json (the JSON of
# `lightplace mission --json`) in the current directory and ends this half:
#   lightplace launch launch/sim_workstation.yaml --discovery SUBNET --domain-id 42
# launch/sim_robot.yaml is the robot half; both take the settings of ../params/sim.yaml.
nodes:
  - name: belief
    module: lightplace_ros.nodes.belief_node
    params_file: ../params/sim.yaml
  - name: planner
    module: lightplace_ros.nodes.planner_node
    params_file: ../params/sim.yaml
  - name: placer
    module: lightplace_ros.nodes.placer_node
    params_file: ../params/sim.yaml
  - name: mission_monitor
    module: lightplace_ros.nodes.mission_monitor_node
    params_file: ../params/sim.yaml
    parameters: {result_file: mission_result.json}
    on_exit: shutdown
