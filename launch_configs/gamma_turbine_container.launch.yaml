# One turbine of a study composed in one process (one DDS participant instead of three): a
# `turbine_container` named `<turbine>_container` at `/`, into which
# gamma_turbine_components.launch.yaml loads `/<turbine>/regime_controller`,
# `/<turbine>/generator_plant` and (with `monitor`) `/<turbine>/torque_monitor`, with the same
# parameters and remaps as gamma_turbine.launch.yaml gives the separate processes; with
# `intra_process` (the default) they hand each other their samples within the process (rclcpp's
# use_intra_process_comms). For paper_study.launch.yaml (include it at the root, not inside a
# pushed namespace).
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
- node_container:
    pkg: turbine_nodes
    exec: turbine_container
    name: "$(var turbine)_container"
    namespace: ''
    output: screen
- include:
    file: "$(dirname)/gamma_turbine_components.launch.yaml"
    arg: [{name: container, value: "/$(var turbine)_container"}, {name: turbine, value: "$(var turbine)"}, {name: gamma, value: "$(var gamma)"}, {name: method, value: "$(var method)"}, {name: monitor, value: "$(var monitor)"}, {name: compensate, value: "$(var compensate)"}, {name: faults, value: "$(var faults)"}, {name: speedup, value: "$(var speedup)"}, {name: params_file, value: "$(var params_file)"}, {name: record, value: "$(var record)"}, {name: intra_process, value: "$(var intra_process)"}]
