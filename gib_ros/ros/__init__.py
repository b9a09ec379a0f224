"""ROS 2 adapters of gib_ros: the simulator node, the Wiimote/stdin tilt bridge and the demo.

Only the node modules (simulator_node, wiimote_bridge, demo) import rclpy; paths, params,
tilt and convert are plain Python so the benchmarks and tests reuse them without ROS.
"""
