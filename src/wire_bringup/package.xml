<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>wire_bringup</name>
  <version>0.1.0</version>
  <description>Starts and supervises the three testbed nodes (wire-sim CLI).</description>
  <maintainer email="maintainers@wire-actuator-testbed.invalid">maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>wire_core</exec_depend>
  <exec_depend>wire_graph</exec_depend>
  <exec_depend>wire_interfaces</exec_depend>
  <exec_depend>wire_recorder_node</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
