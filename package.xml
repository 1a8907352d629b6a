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

  <!-- Every ROS and third-party module the code imports, as a rosdep key (the table in
       test/test_packaging.py maps each import to its key and checks this list against the
       imports of the package, the launch files and the tests). Keys ending in -pip are
       defined in rosdep/vortex_autonomy.yaml (PyPI packages without a system package). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- the launch files (launch/*.launch.py) and `ros2 launch` itself -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ros2launch</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-transitions-pip</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-mcap-ros2-support-pip</exec_depend>

  <!-- The SIL and its tools (vortex_sim: figures, studies, the live view) and the tests: not
       on the robot. rosdep with the dependency type exec leaves them out (docs/architecture.md
       has the command); for pip they are setup.py's "sil" and "test" extras. -->
  <test_depend>python3-matplotlib</test_depend>
  <test_depend>python3-tqdm</test_depend>
  <test_depend>python3-dask-distributed-pip</test_depend>
  <test_depend>python3-foxglove-sdk-pip</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>
  <test_depend>rosidl_parser</test_depend>
  <test_depend>python3-pytest-xdist</test_depend>
  <test_depend>python3-ruff-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
