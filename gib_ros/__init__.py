"""gib_ros: a real-time simulator of a group of individual bodies (GIB) in a container.

``gib_ros.core`` is the ROS-free numpy simulator (Kurimoto & Funahashi's model);
``gib_ros.ros`` holds the thin ROS 2 adapters; ``gib_ros.bench`` the benchmarks.
"""

__version__ = "0.1.0"
