"""The simulator (MuJoCo plant and joint controller) alone on a real ROS 2 Jazzy install.

    ros2 launch ilc_bringup robot_sim.launch.py params_file:=/path/to/scenario.yaml

``params_file`` defaults to the installed ``share/ilc_bringup/config/ur5e_payload.yaml``.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare


def generate_launch_description() -> LaunchDescription:
    """Declare the launch arguments and start the simulator node with the scenario's parameters."""
    params_file = LaunchConfiguration("params_file")
    use_sim_time = ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool)
    return LaunchDescription([
        DeclareLaunchArgument(
            "params_file",
            default_value=PathJoinSubstitution(
                [FindPackageShare("ilc_bringup"), "config", "ur5e_payload.yaml"]),
            description="ROS parameters file of the scenario",
        ),
        DeclareLaunchArgument(
            "use_sim_time", default_value="true",
            description="run on the simulator's /clock",
        ),
        Node(
            package="robot_sim", executable="robot_sim_node", name="robot_sim",
            # MuJoCo loads no GL library (60-150 ms of start-up): the simulator renders nothing
            additional_env={"MUJOCO_GL": "disable"},
            parameters=[params_file, {"use_sim_time": use_sim_time}], output="screen",
            respawn=True, respawn_delay=1.0,
        ),
    ])
