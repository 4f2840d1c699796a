<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dsp_bridge_node</name>
  <version>0.1.0</version>
  <description>ROS 2 node emulating the DSP board: ADC quantization, compute delay, DAC/PWM output.</description>
  <maintainer email="maintainers@wire-actuator-testbed.invalid">maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>wire_core</exec_depend>
  <exec_depend>wire_graph</exec_depend>
  <exec_depend>wire_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
