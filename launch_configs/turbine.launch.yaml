# One turbine in namespace `namespace`: wind replay, regime controller, generator plant with the
# torque deviation factor `gamma`, and the energy accountant.
#   ros2 launch launch_configs/turbine.launch.yaml gamma:=0.9
#   turbine launch launch_configs/turbine.launch.yaml gamma:=0.9 method:=dynamic report:=out.json
# Losses are reported against gamma = 1 computed by the in-process core (the graph has one turbine).
launch:
- arg: {name: gamma, default: "1.0", description: "torque deviation factor: m_M = gamma * m_M,ref"}
- arg: {name: wind, default: "", description: "wind CSV; empty: the bundled La Haute Borne 2014 year"}
- arg: {name: method, default: "steady-state", description: "steady-state | dynamic"}
- arg: {name: monitor, default: "true", description: "true: a torque_monitor per turbine estimates gamma (alarms on /diagnostics)"}
- arg: {name: compensate, default: "false", description: "true: the controller divides its torque reference by the monitor's gamma_hat (within max_torque_pu)"}
- arg: {name: faults, default: "", description: "fault scenario YAML (torque, sensors, commands); empty: none"}
- arg: {name: turbulence_intensity, default: "0", description: "Kaimal turbulence intensity at the control period (dynamic method); 0: the paper's held 10-min means"}
- arg: {name: turbulence_seed, default: "1"}
- arg: {name: report, default: "", description: "JSON report path; empty: none"}
- arg: {name: speedup, default: "0", description: "0: lockstep (deterministic); N > 0: paced at N x real time"}
- arg: {name: max_samples, default: "0", description: "replay only the first N rows (0: all)"}
- arg: {name: namespace, default: "turbine"}
- arg: {name: params_file, default: "$(dirname)/params/turbine.params.yaml"}
- arg: {name: record, default: "", description: "bag directory: record the study (rosbag2, MCAP) losing nothing; empty: no recording"}
- arg: {name: record_version, default: "9", description: "metadata.yaml version of the bag: 9 (Jazzy and later) or 5 (Humble)"}
- arg: {name: foxglove, default: "false", description: "true: serve the topics to Foxglove (WebSocket, foxglove.sdk.v1) for a live view"}
- arg: {name: foxglove_port, default: "8765", description: "TCP port of the Foxglove WebSocket server (on 127.0.0.1)"}
- group:
    children:
    - push-ros-namespace: {namespace: "$(var namespace)"}
    - node:
        pkg: turbine_nodes
        exec: wind_replay
        name: wind_replay
        output: screen
        param:
        - {from: "$(var params_file)"}
        - {name: wind_file, value: "$(var wind)"}
        - {name: method, value: "$(var method)"}
        - {name: monitor, value: "$(var monitor)"}
        - {name: compensate, value: "$(var compensate)"}
        - {name: faults, value: "$(var faults)"}
        - {name: speedup, value: "$(var speedup)"}
        - {name: record, value: "$(var record)"}
        - {name: max_samples, value: "$(var max_samples)"}
        - {name: turbulence_intensity, value: "$(var turbulence_intensity)"}
        - {name: turbulence_seed, value: "$(var turbulence_seed)"}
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
    - node:
        pkg: turbine_nodes
        exec: energy_accountant
        name: energy_accountant
        output: screen
        param:
        - {from: "$(var params_file)"}
        - {name: use_sim_time, value: true}
        - {name: wind_file, value: "$(var wind)"}
        - {name: method, value: "$(var method)"}
        - {name: monitor, value: "$(var monitor)"}
        - {name: compensate, value: "$(var compensate)"}
        - {name: faults, value: "$(var faults)"}
        - {name: speedup, value: "$(var speedup)"}
        - {name: record, value: "$(var record)"}
        - {name: max_samples, value: "$(var max_samples)"}
        - {name: turbulence_intensity, value: "$(var turbulence_intensity)"}
        - {name: turbulence_seed, value: "$(var turbulence_seed)"}
        - {name: report, value: "$(var report)"}
    - node:
        pkg: turbine_nodes
        exec: bag_recorder
        name: bag_recorder
        output: screen
        if: "$(eval \"'$(var record)' != ''\")"
        param:
        - {from: "$(var params_file)"}
        - {name: use_sim_time, value: true}
        - {name: output, value: "$(var record)"}
        - {name: storage_version, value: "$(var record_version)"}
        - {name: wind_file, value: "$(var wind)"}
        - {name: method, value: "$(var method)"}
        - {name: monitor, value: "$(var monitor)"}
        - {name: compensate, value: "$(var compensate)"}
        - {name: faults, value: "$(var faults)"}
        - {name: speedup, value: "$(var speedup)"}
    - node:
        pkg: turbine_nodes
        exec: foxglove_bridge
        name: foxglove_bridge
        output: screen
        if: "$(var foxglove)"
        param:
        - {name: port, value: "$(var foxglove_port)"}
