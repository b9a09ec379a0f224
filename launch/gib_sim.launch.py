"""Launch gib_simulator and wiimote_bridge with the installed config/params.yaml.

    ros2 launch gib_ros gib_sim.launch.py                       # Wiimote (imu source)
    ros2 launch gib_ros gib_sim.launch.py namespace:=skillet
    ros2 launch gib_ros gib_sim.launch.py source:=stdin params_file:=/path/params.yaml

Arguments: ``namespace`` (default '': every topic, service and parameter of both nodes is
relative, so this moves them all), ``params_file`` (default share/gib_ros/config/params.yaml;
its ``/**/node:`` keys match any namespace), ``source`` of the bridge (default ``imu``: the
Wiimote driver's sensor_msgs/Imu; ``stdin`` reads nothing under launch, which does not pipe
a terminal to its processes) and ``imu_topic`` (default /imu/data, where the joystick_drivers
``wiimote_node`` publishes when started in the root namespace). Start the driver itself with
its own launch file (wiimote wiimote_lifecycle.launch.py).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

PACKAGE = 'gib_ros'


def generate_launch_description():
    namespace = LaunchConfiguration('namespace')
    params_file = LaunchConfiguration('params_file')
    return LaunchDescription([
        DeclareLaunchArgument(
            'namespace', default_value='',
            description='Namespace of both nodes (all their names are relative)'),
        DeclareLaunchArgument(
            'params_file',
            default_value=PathJoinSubstitution([FindPackageShare(PACKAGE), 'config',
                                                'params.yaml']),
            description='Parameters of gib_simulator and wiimote_bridge'),
        DeclareLaunchArgument(
            'source', default_value='imu',
            description="wiimote_bridge input: 'imu' (sensor_msgs/Imu) or 'stdin'"),
        DeclareLaunchArgument(
            'imu_topic', default_value='/imu/data',
            description='sensor_msgs/Imu topic of the Wiimote driver'),
        Node(package=PACKAGE, executable='gib_simulator', name='gib_simulator',
             namespace=namespace, output='screen', parameters=[params_file]),
        Node(package=PACKAGE, executable='wiimote_bridge', name='wiimote_bridge',
             namespace=namespace, output='screen',
             parameters=[params_file, {'source': LaunchConfiguration('source')}],
             remappings=[('imu/data', LaunchConfiguration('imu_topic'))]),
    ])
