# The controller, plant and (with `monitor`) torque monitor of one turbine of a fleet composed in
# one process (one DDS participant instead of three): a `turbine_container` named `<turbine>_container` at `/`, holding
# `/<turbine>/regime_controller` and `/<turbine>/generator_plant` with the same parameters and
# remaps as gamma_turbine.launch.yaml gives the two separate processes; with `intra_process` (the
# default) they hand each other their samples within the process (rclcpp's use_intra_process_comms). For paper_study.launch.yaml
# (include it at the root, not inside a pushed namespace).
launch:
- arg: {name: turbine, description: "the turbine's namespace, e.g. gamma_0_9"}
- arg: {name: gamma}
- arg: {name: method, default: "steady-state"}
- arg: {name: monitor, default: "true", description: "true: a torque_monitor per turbine estimates gamma (alarms on /diagnostics)"}
- arg: {name: compensate, default: "false", description: "true: the controller divides its torque reference by the monitor's gamma_hat (within max_torque_pu)"}
- arg: {name: faults, default: "", description: "fault scenario YAML (torque, sensors, commands); empty: none"}
- arg: {name: speedup, default: "0"}
- arg: {name: params_file, default: "$(dirname)/params/turbine.params.yaml"}
- arg: {name: record, default: "", description: "bag being recorded of the study (the nodes then wait for the recorder)"}
- arg: {name: intra_process, default: "true", description: "true: the composed nodes hand each other their samples within the process (rclcpp's use_intra_process_comms), off DDS; outside readers still get them over DDS"}
# With the monitor (three nodes) or without it (two): launch_ros has no condition on a
# composable_node, so the container is declared twice.
- node_container:
    if: "$(var monitor)"
    pkg: turbine_nodes
    exec: turbine_container
    name: "$(var turbine)_container"
    namespace: ''
    output: screen
    composable_node:
    - pkg: turbine_nodes
      plugin: turbine_nodes::RegimeController
      name: regime_controller
      namespace: "$(var turbine)"
      extra_arg: [{name: use_intra_process_comms, value: "$(var intra_process)"}]
      param:
      - {from: "$(var params_file)"}
      - {name: use_sim_time, value: true}
      - {name: method, value: "$(var method)"}
      - {name: monitor, value: "$(var monitor)"}
      - {name: compensate, value: "$(var compensate)"}
      - {name: faults, value: "$(var faults)"}
      - {name: speedup, value: "$(var speedup)"}
      - {name: record, value: "$(var record)"}
      remap:
      - {from: wind, to: /wind}
      - {from: study_progress, to: /study_progress}
    - pkg: turbine_nodes
      plugin: turbine_nodes::GeneratorPlant
      name: generator_plant
      namespace: "$(var turbine)"
      extra_arg: [{name: use_intra_process_comms, value: "$(var intra_process)"}]
      param:
      - {from: "$(var params_file)"}
      - {name: use_sim_time, value: true}
      - {name: gamma, value: "$(var gamma)"}
      - {name: method, value: "$(var method)"}
      - {name: monitor, value: "$(var monitor)"}
      - {name: compensate, value: "$(var compensate)"}
      - {name: faults, value: "$(var faults)"}
      - {name: speedup, value: "$(var speedup)"}
      - {name: record, value: "$(var record)"}
      remap:
      - {from: wind, to: /wind}
      - {from: study_progress, to: /study_progress}
    - pkg: turbine_nodes
      plugin: turbine_nodes::TorqueMonitor
      name: torque_monitor
      namespace: "$(var turbine)"
      extra_arg: [{name: use_intra_process_comms, value: "$(var intra_process)"}]
      param:
      - {from: "$(var params_file)"}
      - {name: use_sim_time, value: true}
      - {name: method, value: "$(var method)"}
      - {name: monitor, value: "$(var monitor)"}
      - {name: compensate, value: "$(var compensate)"}
      - {name: faults, value: "$(var faults)"}
      - {name: speedup, value: "$(var speedup)"}
      - {name: record, value: "$(var record)"}
      remap:
      - {from: study_progress, to: /study_progress}
- node_container:
    unless: "$(var monitor)"
    pkg: turbine_nodes
    exec: turbine_container
    name: "$(var turbine)_container"
    namespace: ''
    output: screen
    composable_node:
    - pkg: turbine_nodes
      plugin: turbine_nodes::RegimeController
      name: regime_controller
      namespace: "$(var turbine)"
      extra_arg: [{name: use_intra_process_comms, value: "$(var intra_process)"}]
      param:
      - {from: "$(var params_file)"}
      - {name: use_sim_time, value: true}
      - {name: method, value: "$(var method)"}
      - {name: monitor, value: "$(var monitor)"}
      - {name: compensate, value: "$(var compensate)"}
      - {name: faults, value: "$(var faults)"}
      - {name: speedup, value: "$(var speedup)"}
      - {name: record, value: "$(var record)"}
      remap:
      - {from: wind, to: /wind}
      - {from: study_progress, to: /study_progress}
    - pkg: turbine_nodes
      plugin: turbine_nodes::GeneratorPlant
      name: generator_plant
      namespace: "$(var turbine)"
      extra_arg: [{name: use_intra_process_comms, value: "$(var intra_process)"}]
      param:
      - {from: "$(var params_file)"}
      - {name: use_sim_time, value: true}
      - {name: gamma, value: "$(var gamma)"}
      - {name: method, value: "$(var method)"}
      - {name: monitor, value: "$(var monitor)"}
      - {name: compensate, value: "$(var compensate)"}
      - {name: faults, value: "$(var faults)"}
      - {name: speedup, value: "$(var speedup)"}
      - {name: record, value: "$(var record)"}
      remap:
      - {from: wind, to: /wind}
      - {from: study_progress, to: /study_progress}
