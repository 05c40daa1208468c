# Robot half of the simulated mission, for a robot laptop + workstation split
# (docs/install-robot.md, "Robot + workstation"): the simulator and light-sensor ingestion. Start it first, on both hosts the
# same domain and subnet discovery:
#   lightplace launch launch/sim_robot.yaml --discovery SUBNET --domain-id 42
# It runs until Ctrl-C. launch/sim_workstation.yaml is the other half; together they are the
# graph `lightplace graph` runs on one host, with the settings of ../params/sim.yaml.
nodes:
  - name: sim
    module: lightplace_ros.nodes.sim_node
    params_file: ../params/sim.yaml
  - name: light_sensor
    module: lightplace_ros.nodes.light_sensor_node
    params_file: ../params/sim.yaml
