"""ROS 2 adapters of gib_ros: the simulator node, the Wiimote/stdin tilt bridge and the demo.

Only the node modules (simulator_node, wiimote_bridge, demo) and rosutil import rclpy;
params, tilt and convert are plain Python (convert's message builders import their message
packages when called) so the benchmarks and tests reuse them without ROS.
"""
