# A wind farm: one turbine per value of `gammas` (namespaces /turbine_0, /turbine_1, … in list
# order; each turbine's controller and plant in one turbine_container), one wind replay and one
# energy accountant for all. The report is the usual JSON, `results[]` per turbine in list order,
# plus `farm` (the fleet's energy, earnings and loss against ideal torque control).
#   turbine launch launch_configs/fleet.launch.yaml gammas:=1.0,0.99,0.98,0.97 report:=farm.json
# Equal to `turbine study --gamma <the same list>` (lockstep). Each turbine is a DDS participant:
# beyond about 12 on one host RustDDS needs multicast on an interface of the discovery range
# (under ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST: `ip link set lo multicast on`); `turbine
# launch` checks that before it starts anything. The loop is Kilted's `for_each`; the list form
# of its values (`[$(var gammas)]`) is this launcher's (see turbine_ros::launch).
#
# Several hosts: every host runs this file with the same `gammas`, and starts its part:
#   host A:  turbine launch fleet.launch.yaml gammas:=1.0,0.9,0.8 turbines:= report:=farm.json
#   host B:  turbine launch fleet.launch.yaml gammas:=1.0,0.9,0.8 farm:=false turbines:=0,1
#   host C:  turbine launch fleet.launch.yaml gammas:=1.0,0.9,0.8 farm:=false turbines:=2
# (ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET with multicast between the hosts, or ROS_STATIC_PEERS).
# A host or link lost mid-run fails the others within seconds, named (parameter `peer_timeout`).
launch:
- arg: {name: gammas, default: "1.0,0.99,0.98,0.97,0.96,0.95,0.94,0.93,0.92,0.91,0.9,0.89", description: "the turbines' torque deviation factors, comma-separated: one turbine each"}
- arg: {name: farm, default: "true", description: "true: start the wind replay and the energy accountant on this host"}
- arg: {name: turbines, default: "all", description: "the turbines to start on this host: all, or their indices in gammas, comma-separated (0,2); empty: none"}
- arg: {name: wind, default: "", description: "wind CSV; empty: the bundled La Haute Borne 2014 year"}
- arg: {name: method, default: "steady-state", description: "steady-state | dynamic"}
- arg: {name: monitor, default: "false", description: "true: a torque_monitor per turbine estimates gamma (alarms on /diagnostics)"}
- arg: {name: report, default: "", description: "JSON report path; empty: none"}
- arg: {name: speedup, default: "0", description: "0: lockstep (deterministic); N > 0: paced at N x real time"}
- arg: {name: max_samples, default: "0", description: "replay only the first N rows (0: all)"}
- arg: {name: params_file, default: "$(dirname)/params/turbine.params.yaml"}
- node:
    if: "$(var farm)"
    pkg: turbine_nodes
    exec: wind_replay
    name: wind_replay
    output: screen
    param:
    - {from: "$(var params_file)"}
    - {name: wind_file, value: "$(var wind)"}
    - {name: method, value: "$(var method)"}
    - {name: monitor, value: "$(var monitor)"}
    - {name: speedup, value: "$(var speedup)"}
    - {name: max_samples, value: "$(var max_samples)"}
- node:
    if: "$(var farm)"
    pkg: turbine_nodes
    exec: energy_accountant
    name: energy_accountant
    output: screen
    param:
    - {from: "$(var params_file)"}
    - {name: use_sim_time, value: true}
    - {name: fleet, value: "'[$(var gammas)]'"}  # quoted: a string, not a YAML list
    - {name: wind_file, value: "$(var wind)"}
    - {name: method, value: "$(var method)"}
    - {name: monitor, value: "$(var monitor)"}
    - {name: speedup, value: "$(var speedup)"}
    - {name: max_samples, value: "$(var max_samples)"}
    - {name: report, value: "$(var report)"}
- for_each:
    values: "[$(var gammas)]"
    children:
    - include:
        if: "$(eval \"'$(var turbines)' == 'all' or ',$(for-var index),' in ',$(var turbines),'\")"
        file: "$(dirname)/gamma_turbine_container.launch.yaml"
        arg: [{name: turbine, value: "turbine_$(for-var index)"}, {name: gamma, value: "$(for-var value)"}, {name: method, value: "$(var method)"}, {name: monitor, value: "$(var monitor)"}, {name: speedup, value: "$(var speedup)"}, {name: params_file, value: "$(var params_file)"}]
