<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>palm_driver</name>
  <version>0.1.0</version>
  <description>Driver for the two-palm parts orienter: executes plans as streamed hinge and tilt setpoints.</description>

  <maintainer email="maintainers@users.noreply.project.example">Project maintainers</maintainer>

  <license>Apache-2.0</license>

  <exec_depend>palm_planner</exec_depend>
  <exec_depend>palm_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <exec_depend>unique_identifier_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
