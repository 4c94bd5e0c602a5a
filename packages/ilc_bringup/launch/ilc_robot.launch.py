"""The learning loop against a real arm on a real ROS 2 Jazzy install: learner, planner and
recorder; the arm's ros2_control stack (controller manager, joint_trajectory_controller,
joint_state_broadcaster) runs beside it.

    ros2 launch ilc_bringup ilc_robot.launch.py params_file:=/path/to/my_arm.yaml

``params_file`` is a ROS parameters file read by every node; it defaults to the installed
``share/ilc_bringup/config/ur_position_template.yaml`` (the Franka-class one:
``franka_torque_template.yaml``; docs/deployment.md). The nodes run on system time
(``use_sim_time`` false): a real controller manager publishes no ``/clock``. The recorder
(``ilc-record OUTPUT_DIR``) writes one MCAP file per run to ``output_dir``. Every node is
respawned when it dies and keeps its state in ``output_dir/state/<node>.state``. The planner
publishes its first motion (an approach move to the path start) only once the learner, the
recorder and the arm's trajectory controller subscribe to the reference. Nothing here asks
before the arm moves: ``ilc-experiment --robot external`` does (docs/usage.md).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare


def generate_launch_description() -> LaunchDescription:
    """Declare the launch arguments and start the three nodes with the scenario's parameters."""
    params_file = LaunchConfiguration("params_file")
    use_sim_time = ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool)
    output_dir = LaunchConfiguration("output_dir")

    def state_file(node: str) -> ParameterValue:
        return ParameterValue([output_dir, f"/state/{node}.state"], value_type=str)
    return LaunchDescription([
        DeclareLaunchArgument(
            "params_file",
            default_value=PathJoinSubstitution(
                [FindPackageShare("ilc_bringup"), "config", "ur_position_template.yaml"]),
            description="ROS parameters file of the arm and the path, read by every node",
        ),
        DeclareLaunchArgument(
            "use_sim_time", default_value="false",
            description="true only if the robot's stack publishes /clock",
        ),
        DeclareLaunchArgument(
            "output_dir", default_value="runs/robot",
            description="directory the recorder writes its MCAP files to",
        ),
        Node(
            package="ilc_learner", executable="ilc_learner_node", name="ilc_learner",
            parameters=[params_file, {"use_sim_time": use_sim_time,
                                      "learner.state_file": state_file("ilc_learner")}],
            output="screen",
            respawn=True, respawn_delay=1.0,
        ),
        Node(
            package="topt_planner", executable="topt_planner_node", name="topt_planner",
            parameters=[params_file, {
                "use_sim_time": use_sim_time,
                "planner.wait_for_nodes": "ilc_learner,ilc_recorder",
                # the learner, the recorder and the arm's joint_trajectory_controller
                "planner.wait_for_subscribers": 3,
                "planner.state_file": state_file("topt_planner")}],
            output="screen",
            respawn=True, respawn_delay=1.0,
        ),
        Node(
            package="ilc_recording", executable="ilc-record", name="ilc_recorder",
            arguments=[output_dir],
            parameters=[params_file, {"use_sim_time": use_sim_time}], output="screen",
            respawn=True, respawn_delay=1.0,
        ),
    ])
