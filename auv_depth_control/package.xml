<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>auv_depth_control</name>
  <version>0.1.0</version>
  <description>Fuzzy-lead depth autopilot for the AUV: controller, set-point, navigation
    adapter (Odometry, FluidPressure + Imu to the depth-plane state), tuning, bag recording and
    replay.</description>
  <maintainer email="auv-depth-autopilot@example.org">AUV depth autopilot maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- Every import of the package's modules has its key here (test/test_dependencies.py).
       The *-pip keys may be missing from the rosdep database of older rosdistro checkouts:
       rosdep/auv_depth_autopilot.yaml defines them (see README "Install"). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>auv_interfaces</exec_depend>
  <!-- cdr.py reads the message types' field definitions (rosidl_parser.definition) -->
  <exec_depend>rosidl_parser</exec_depend>
  <!-- the launch files (launch/*.launch.py) -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-ruamel.yaml</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>builtin_interfaces</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <!-- the cross-package tests (test/ at the repository root): bags read with an independent
       MCAP decoder, manifests validated with catkin_pkg -->
  <test_depend>python3-mcap-ros2-support-pip</test_depend>
  <test_depend>python3-catkin-pkg-modules</test_depend>
  <!-- test/test_nav_adapter.py builds the quaternions of its Odometry and Imu messages -->
  <test_depend>geometry_msgs</test_depend>
  <!-- test/ros2_cli.py: `ros2 launch` (launch_ros) needs composition_interfaces -->
  <test_depend>composition_interfaces</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
