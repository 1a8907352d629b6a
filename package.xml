<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>vortex_autonomy</name>
  <version>0.1.0</version>
  <description>
    Onboard autonomy for the Vortex NTNU Manta AUV: stepwise C3 path generation, maneuvering
    guidance, backstepping control with depth control, 8-thruster allocation, supervision and a
    simulator for software-in-the-loop tests (after Lundby, NTNU 2019).
  </description>
  <maintainer email="software@vortexntnu.no">Vortex NTNU</maintainer>
  <license>MIT</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
