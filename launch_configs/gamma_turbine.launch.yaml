# The nodes of one turbine of a fleet (controller, plant and, with `monitor`, torque monitor), for paper_study.launch.yaml:
# include it inside a namespace; the wind and the study progress come from the root namespace.
launch:
- arg: {name: gamma}
- arg: {name: method, default: "steady-state"}
- arg: {name: monitor, default: "true", description: "true: a torque_monitor per turbine estimates gamma (alarms on /diagnostics)"}
- arg: {name: compensate, default: "false", description: "true: the controller divides its torque reference by the monitor's gamma_hat (within max_torque_pu)"}
- arg: {name: faults, default: "", description: "fault scenario YAML (torque, sensors, commands); empty: none"}
- arg: {name: speedup, default: "0"}
- arg: {name: params_file, default: "$(dirname)/params/turbine.params.yaml"}
- arg: {name: record, default: "", description: "bag being recorded of the study (the nodes then wait for the recorder)"}
- node:
    pkg: turbine_nodes
    exec: regime_controller
    name: regime_controller
    output: screen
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
- node:
    pkg: turbine_nodes
    exec: generator_plant
    name: generator_plant
    output: screen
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
- node:
    pkg: turbine_nodes
    exec: torque_monitor
    name: torque_monitor
    output: screen
    if: "$(var monitor)"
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
