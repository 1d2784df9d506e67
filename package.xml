<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<!-- Installed as share/hybrid_tunnel/package.xml by setup.py, so that `ros2 run hybrid_tunnel NODE`
     finds the package in the ament index of the Python environment (docs/ros2_run.md).
     The version must equal [project] version in pyproject.toml (tests/test_packaging.py). -->
<package format="3">
  <name>hybrid_tunnel</name>
  <version>0.1.0</version>
  <description>
    Hybrid wind-tunnel test orchestrator: a measured-load source, a real-time reduced-order
    aeroelastic model, a ruckig-smoothed heave-pitch setpoint publisher and a motion platform as
    ROS 2 nodes, with supervisor, profile player, lockstep clock and MCAP recorder.
  </description>
  <maintainer email="maintainers@hybrid-tunnel.invalid">hybrid-tunnel maintainers</maintainer>
  <license>MIT</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
