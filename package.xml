<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>shaker_twin</name>
  <version>0.12.5</version>
  <description>
    Digital twin of the crank-driven three-tray shaking conveyor of Korendiy et al. (2025):
    an exact, vectorised kinematic model, live ROS 2 nodes, bag recording, replay and validation.
  </description>
  <maintainer email="shaker-twin@example.com">shaker_twin maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- the material's point mass: its time stepping compiled (a loop per particle) -->
  <exec_depend>python3-numba</exec_depend>
  <!-- calibrate: scipy.optimize.least_squares fits the model to a rig's recording -->
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- rosbags is on PyPI only: rosdep installs it with pip (key python3-rosbags-pip); it
       brings lz4 (record's lz4 mcap chunks), which has no rosdep key of its own. -->
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- repair reads the records of a cut-off mcap file with the mcap library; rosdep has no key
       for mcap itself, and mcap-ros2-support (a pip key) brings it as its dependency. -->
  <exec_depend>mcap-ros2-support</exec_depend>
  <!-- foxglove_server (also started by bringup's foxglove option) needs the vendor's
       foxglove-sdk, which is on PyPI only and has no rosdep key: pip install foxglove-sdk (the
       package's `foxglove` extra). Without it the node ends at start with one line saying so;
       nothing else needs it. -->

  <!-- what the tests use: pytest, hypothesis, psutil; the ament linters' rules applied with
       flake8 (and its quotes and import-order plugins) and pydocstyle; a colcon build -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-xdist</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-psutil</test_depend>
  <test_depend>python3-flake8</test_depend>
  <test_depend>python3-flake8-quotes</test_depend>
  <test_depend>python3-flake8-import-order</test_depend>
  <test_depend>pydocstyle</test_depend>
  <test_depend>python3-mypy</test_depend>
  <test_depend>python3-colcon-common-extensions</test_depend>
  <!-- the Foxglove server's tests watch it with a plain WebSocket client -->
  <test_depend>python3-websockets</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
