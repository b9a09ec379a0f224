"""gib_ros: ament_python package that also installs with plain pip (see README.md)."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'gib_ros'

setup(
    name=PACKAGE,
    version='0.1.0',
    description='Real-time height-field simulator of granular food with a ROS 2 service',
    license='Apache-2.0',
    python_requires='>=3.10',
    packages=find_packages(include=[PACKAGE, PACKAGE + '.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config',
         sorted(glob('config/*.yaml') + glob('config/*.txt'))),
        ('share/' + PACKAGE + '/launch', sorted(glob('launch/*.launch.py'))),
    ],
    install_requires=['numpy', 'numba', 'pyyaml'],
    extras_require={
        'ros': [
            'ros-rclpy==9.1.2',
            'ros-std-msgs',
            'ros-sensor-msgs',
            'ros-rmw-fastrtps-cpp',
            'ros-std-srvs',
            'ros-visualization-msgs',
            'ros-diagnostic-msgs',
            'mcap',
            'mcap-ros2-support',
            'matplotlib',
        ],
        'test': [
            'flake8',
            'pytest',
            'pytest-timeout',
            'hypothesis',
            'matplotlib',
            'setuptools',
            'rosbags',
        ],
    },
    zip_safe=True,
    entry_points={
        'console_scripts': [
            'gib_simulator = gib_ros.ros.simulator_node:main',
            'wiimote_bridge = gib_ros.ros.wiimote_bridge:main',
            'gib_demo = gib_ros.ros.demo:main',
            'gib_bench = gib_ros.bench.cli:main',
            'gib_record = gib_ros.ros.record:record_main',
            'gib_replay = gib_ros.ros.record:replay_main',
        ],
    },
)
