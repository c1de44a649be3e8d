<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>palm_sim</name>
  <version>0.1.0</version>
  <description>Simulator for the two-palm parts orienter: pymunk physics of a part between the palms, and the palm-sim command.</description>

  <maintainer email="maintainers@users.noreply.project.example">Project maintainers</maintainer>

  <license>Apache-2.0</license>

  <exec_depend>palm_planner</exec_depend>
  <!-- pymunk has no Debian package: it comes from pip (PyPI "pymunk", see requirements.txt). -->
  <exec_depend>python3-pymunk</exec_depend>

  <exec_depend>palm_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
