# The controller, plant and (with `monitor`) torque monitor of one turbine, loaded into the
# `node_container` that `container` names (launch_ros' `load_composable_node`), with the same
# parameters and remaps as gamma_turbine.launch.yaml gives the separate processes; with
# `intra_process` (the default) they hand each other their samples within the process
# (rclcpp's use_intra_process_comms). gamma_turbine_container.launch.yaml gives a turbine a
# container of its own; paper_study.launch.yaml with `composition:=host` loads every turbine into
# one. Include it at the root, not inside a pushed namespace.
launch:
- arg: {name: container, description: "the node_container to load into, fully qualified (e.g. /gamma_0_9_container)"}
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
- load_composable_node:
    target: "$(var container)"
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
- load_composable_node:
    if: "$(var monitor)"
    target: "$(var container)"
    composable_node:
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
