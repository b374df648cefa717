<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tlp_planner_ros</name>
  <version>0.1.0</version>
  <description>
    Jerk-limited, time-optimal trajectory planning along joint or Cartesian paths
    (TLP-ILM: a sequence of linear programs with iterative linearisation of the jerk
    constraints), with torque limits from the rigid-body dynamics. Offers a ROS 2 node
    with a PlanTrajectory service, and an offline command-line planner.
  </description>
  <maintainer email="maintainers@tlp-planner.dev">tlp_planner_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_python</buildtool_depend>
  <!-- the optional compiled interior-point iterations (setup.py builds them when it can) -->
  <build_depend>python3-dev</build_depend>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>tlp_planner_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>example-robot-data</exec_depend>
  <!-- HiGHS LP solver: a pip-only dependency (PyPI package "highspy"); rosdep has
       no system package for it, so the key below needs a local rosdep rule, or
       install it with "pip install highspy" (scripts/setup.sh does this). -->
  <exec_depend>python3-highspy-pip</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
