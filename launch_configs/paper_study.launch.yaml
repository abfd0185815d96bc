# The paper's study over DDS: gamma in {1.0, 0.9, 0.8, 0.7} side by side, one wind replay and one
# energy accountant serving all four turbines, losses against the gamma = 1 turbine. Each
# turbine's controller, plant and monitor share one process and DDS participant (a
# turbine_container, `composition:=true`, the default): 6 processes and participants;
# `composition:=host` puts all 14 nodes (and the recorder or Foxglove bridge when asked) into
# one container, `study_container`, whose nodes hand each other every sample within the
# process; `composition:=false` runs the 14 nodes as 14 processes (mind the participant limit of
# about 12 per host over loopback).
#   ros2 launch launch_configs/paper_study.launch.yaml report:=study.json
#   turbine launch launch_configs/paper_study.launch.yaml method:=dynamic report:=study.json
#   turbine launch launch_configs/paper_study.launch.yaml foxglove:=true speedup:=600   # live view in Foxglove (one more process)
#   turbine launch launch_configs/paper_study.launch.yaml composition:=host            # the whole study in one process
#   turbine launch launch_configs/paper_study.launch.yaml composition:=false           # every node its own process
launch:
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
- arg: {name: params_file, default: "$(dirname)/params/turbine.params.yaml"}
- arg: {name: record, default: "", description: "bag directory: record the study (rosbag2, MCAP) losing nothing; empty: no recording"}
- arg: {name: record_version, default: "9", description: "metadata.yaml version of the bag: 9 (Jazzy and later) or 5 (Humble)"}
- arg: {name: foxglove, default: "false", description: "true: serve the topics to Foxglove (WebSocket, foxglove.sdk.v1) for a live view"}
- arg: {name: foxglove_port, default: "8765", description: "TCP port of the Foxglove WebSocket server (on 127.0.0.1)"}
- arg:
    name: composition
    default: "true"
    description: "true: each turbine's nodes in a turbine_container process of its own; host: every node of the study in one turbine_container (study_container); false: every node its own process"
    choice: [{value: "true"}, {value: host}, {value: "false"}]
- arg: {name: intra_process, default: "true", description: "with composition: true: a turbine's composed nodes hand each other their samples within the process (use_intra_process_comms), off DDS; false: over DDS"}
# Replay, accountant, Foxglove bridge and recorder: a process each, or (composition:=host)
# composable nodes of study_container.
- group:
    if: "$(eval \"'$(var composition)' != 'host'\")"
    children:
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
        exec: energy_accountant
        name: energy_accountant
        output: screen
        param:
        - {from: "$(var params_file)"}
        - {name: use_sim_time, value: true}
        - {name: turbines, value: ["/gamma_1_0", "/gamma_0_9", "/gamma_0_8", "/gamma_0_7"]}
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
        exec: foxglove_bridge
        name: foxglove_bridge
        output: screen
        if: "$(var foxglove)"
        param:
        - {name: turbines, value: ["/gamma_1_0", "/gamma_0_9", "/gamma_0_8", "/gamma_0_7"]}
        - {name: port, value: "$(var foxglove_port)"}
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
        - {name: turbines, value: ["/gamma_1_0", "/gamma_0_9", "/gamma_0_8", "/gamma_0_7"]}
        - {name: wind_file, value: "$(var wind)"}
        - {name: method, value: "$(var method)"}
        - {name: monitor, value: "$(var monitor)"}
        - {name: compensate, value: "$(var compensate)"}
        - {name: faults, value: "$(var faults)"}
        - {name: speedup, value: "$(var speedup)"}
- group:
    if: "$(eval \"'$(var composition)' == 'host'\")"
    children:
    - node_container:
        pkg: turbine_nodes
        exec: turbine_container
        name: study_container
        namespace: ''
        output: screen
        # One malloc arena: glibc gives each thread that allocates one of its own, and the bag
        # writer's thread added 3 MiB to a recorded year (BENCHMARKS.md).
        env: [{name: MALLOC_ARENA_MAX, value: "1"}]
        composable_node:
        - pkg: turbine_nodes
          plugin: turbine_nodes::WindReplay
          name: wind_replay
          namespace: ''
          extra_arg: [{name: use_intra_process_comms, value: "$(var intra_process)"}]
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
        - pkg: turbine_nodes
          plugin: turbine_nodes::EnergyAccountant
          name: energy_accountant
          namespace: ''
          extra_arg: [{name: use_intra_process_comms, value: "$(var intra_process)"}]
          param:
          - {from: "$(var params_file)"}
          - {name: use_sim_time, value: true}
          - {name: turbines, value: ["/gamma_1_0", "/gamma_0_9", "/gamma_0_8", "/gamma_0_7"]}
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
    - load_composable_node:
        if: "$(var foxglove)"
        target: /study_container
        composable_node:
        - pkg: turbine_nodes
          plugin: turbine_nodes::FoxgloveBridge
          name: foxglove_bridge
          namespace: ''
          extra_arg: [{name: use_intra_process_comms, value: "$(var intra_process)"}]
          param:
          - {name: turbines, value: ["/gamma_1_0", "/gamma_0_9", "/gamma_0_8", "/gamma_0_7"]}
          - {name: port, value: "$(var foxglove_port)"}
    - load_composable_node:
        if: "$(eval \"'$(var record)' != ''\")"
        target: /study_container
        composable_node:
        - pkg: turbine_nodes
          plugin: turbine_nodes::BagRecorder
          name: bag_recorder
          namespace: ''
          extra_arg: [{name: use_intra_process_comms, value: "$(var intra_process)"}]
          param:
          - {from: "$(var params_file)"}
          - {name: use_sim_time, value: true}
          - {name: output, value: "$(var record)"}
          - {name: storage_version, value: "$(var record_version)"}
          - {name: turbines, value: ["/gamma_1_0", "/gamma_0_9", "/gamma_0_8", "/gamma_0_7"]}
          - {name: wind_file, value: "$(var wind)"}
          - {name: method, value: "$(var method)"}
          - {name: monitor, value: "$(var monitor)"}
          - {name: compensate, value: "$(var compensate)"}
          - {name: faults, value: "$(var faults)"}
          - {name: speedup, value: "$(var speedup)"}
- include:
    if: "$(eval \"'$(var composition)' == 'true'\")"
    file: "$(dirname)/gamma_turbine_container.launch.yaml"
    arg: [{name: turbine, value: gamma_1_0}, {name: gamma, value: "1.0"}, {name: method, value: "$(var method)"}, {name: monitor, value: "$(var monitor)"}, {name: compensate, value: "$(var compensate)"}, {name: faults, value: "$(var faults)"}, {name: speedup, value: "$(var speedup)"}, {name: params_file, value: "$(var params_file)"}, {name: record, value: "$(var record)"}, {name: intra_process, value: "$(var intra_process)"}]
- include:
    if: "$(eval \"'$(var composition)' == 'host'\")"
    file: "$(dirname)/gamma_turbine_components.launch.yaml"
    arg: [{name: container, value: /study_container}, {name: turbine, value: gamma_1_0}, {name: gamma, value: "1.0"}, {name: method, value: "$(var method)"}, {name: monitor, value: "$(var monitor)"}, {name: compensate, value: "$(var compensate)"}, {name: faults, value: "$(var faults)"}, {name: speedup, value: "$(var speedup)"}, {name: params_file, value: "$(var params_file)"}, {name: record, value: "$(var record)"}, {name: intra_process, value: "$(var intra_process)"}]
- group:
    if: "$(eval \"'$(var composition)' == 'false'\")"
    children:
    - push-ros-namespace: {namespace: gamma_1_0}
    - include:
        file: "$(dirname)/gamma_turbine.launch.yaml"
        arg: [{name: gamma, value: "1.0"}, {name: method, value: "$(var method)"}, {name: monitor, value: "$(var monitor)"}, {name: compensate, value: "$(var compensate)"}, {name: faults, value: "$(var faults)"}, {name: speedup, value: "$(var speedup)"}, {name: params_file, value: "$(var params_file)"}, {name: record, value: "$(var record)"}]
- include:
    if: "$(eval \"'$(var composition)' == 'true'\")"
    file: "$(dirname)/gamma_turbine_container.launch.yaml"
    arg: [{name: turbine, value: gamma_0_9}, {name: gamma, value: "0.9"}, {name: method, value: "$(var method)"}, {name: monitor, value: "$(var monitor)"}, {name: compensate, value: "$(var compensate)"}, {name: faults, value: "$(var faults)"}, {name: speedup, value: "$(var speedup)"}, {name: params_file, value: "$(var params_file)"}, {name: record, value: "$(var record)"}, {name: intra_process, value: "$(var intra_process)"}]
- include:
    if: "$(eval \"'$(var composition)' == 'host'\")"
    file: "$(dirname)/gamma_turbine_components.launch.yaml"
    arg: [{name: container, value: /study_container}, {name: turbine, value: gamma_0_9}, {name: gamma, value: "0.9"}, {name: method, value: "$(var method)"}, {name: monitor, value: "$(var monitor)"}, {name: compensate, value: "$(var compensate)"}, {name: faults, value: "$(var faults)"}, {name: speedup, value: "$(var speedup)"}, {name: params_file, value: "$(var params_file)"}, {name: record, value: "$(var record)"}, {name: intra_process, value: "$(var intra_process)"}]
- group:
    if: "$(eval \"'$(var composition)' == 'false'\")"
    children:
    - push-ros-namespace: {namespace: gamma_0_9}
    - include:
        file: "$(dirname)/gamma_turbine.launch.yaml"
        arg: [{name: gamma, value: "0.9"}, {name: method, value: "$(var method)"}, {name: monitor, value: "$(var monitor)"}, {name: compensate, value: "$(var compensate)"}, {name: faults, value: "$(var faults)"}, {name: speedup, value: "$(var speedup)"}, {name: params_file, value: "$(var params_file)"}, {name: record, value: "$(var record)"}]
- include:
    if: "$(eval \"'$(var composition)' == 'true'\")"
    file: "$(dirname)/gamma_turbine_container.launch.yaml"
    arg: [{name: turbine, value: gamma_0_8}, {name: gamma, value: "0.8"}, {name: method, value: "$(var method)"}, {name: monitor, value: "$(var monitor)"}, {name: compensate, value: "$(var compensate)"}, {name: faults, value: "$(var faults)"}, {name: speedup, value: "$(var speedup)"}, {name: params_file, value: "$(var params_file)"}, {name: record, value: "$(var record)"}, {name: intra_process, value: "$(var intra_process)"}]
- include:
    if: "$(eval \"'$(var composition)' == 'host'\")"
    file: "$(dirname)/gamma_turbine_components.launch.yaml"
    arg: [{name: container, value: /study_container}, {name: turbine, value: gamma_0_8}, {name: gamma, value: "0.8"}, {name: method, value: "$(var method)"}, {name: monitor, value: "$(var monitor)"}, {name: compensate, value: "$(var compensate)"}, {name: faults, value: "$(var faults)"}, {name: speedup, value: "$(var speedup)"}, {name: params_file, value: "$(var params_file)"}, {name: record, value: "$(var record)"}, {name: intra_process, value: "$(var intra_process)"}]
- group:
    if: "$(eval \"'$(var composition)' == 'false'\")"
    children:
    - push-ros-namespace: {namespace: gamma_0_8}
    - include:
        file: "$(dirname)/gamma_turbine.launch.yaml"
        arg: [{name: gamma, value: "0.8"}, {name: method, value: "$(var method)"}, {name: monitor, value: "$(var monitor)"}, {name: compensate, value: "$(var compensate)"}, {name: faults, value: "$(var faults)"}, {name: speedup, value: "$(var speedup)"}, {name: params_file, value: "$(var params_file)"}, {name: record, value: "$(var record)"}]
- include:
    if: "$(eval \"'$(var composition)' == 'true'\")"
    file: "$(dirname)/gamma_turbine_container.launch.yaml"
    arg: [{name: turbine, value: gamma_0_7}, {name: gamma, value: "0.7"}, {name: method, value: "$(var method)"}, {name: monitor, value: "$(var monitor)"}, {name: compensate, value: "$(var compensate)"}, {name: faults, value: "$(var faults)"}, {name: speedup, value: "$(var speedup)"}, {name: params_file, value: "$(var params_file)"}, {name: record, value: "$(var record)"}, {name: intra_process, value: "$(var intra_process)"}]
- include:
    if: "$(eval \"'$(var composition)' == 'host'\")"
    file: "$(dirname)/gamma_turbine_components.launch.yaml"
    arg: [{name: container, value: /study_container}, {name: turbine, value: gamma_0_7}, {name: gamma, value: "0.7"}, {name: method, value: "$(var method)"}, {name: monitor, value: "$(var monitor)"}, {name: compensate, value: "$(var compensate)"}, {name: faults, value: "$(var faults)"}, {name: speedup, value: "$(var speedup)"}, {name: params_file, value: "$(var params_file)"}, {name: record, value: "$(var record)"}, {name: intra_process, value: "$(var intra_process)"}]
- group:
    if: "$(eval \"'$(var composition)' == 'false'\")"
    children:
    - push-ros-namespace: {namespace: gamma_0_7}
    - include:
        file: "$(dirname)/gamma_turbine.launch.yaml"
        arg: [{name: gamma, value: "0.7"}, {name: method, value: "$(var method)"}, {name: monitor, value: "$(var monitor)"}, {name: compensate, value: "$(var compensate)"}, {name: faults, value: "$(var faults)"}, {name: speedup, value: "$(var speedup)"}, {name: params_file, value: "$(var params_file)"}, {name: record, value: "$(var record)"}]
