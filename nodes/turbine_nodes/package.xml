<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>turbine_nodes</name>
  <version>0.1.0</version>
  <description>ROS 2 nodes of turbine-gamma: wind_replay, regime_controller, generator_plant, energy_accountant (Rust, ros2-client), with the launch and parameter files.</description>
  <maintainer email="dev@turbine-gamma.invalid">turbine-gamma developers</maintainer>
  <license>MIT OR Apache-2.0</license>

  <exec_depend>turbine_msgs</exec_depend>

  <export>
    <build_type>ament_cargo</build_type>
  </export>
</package>
