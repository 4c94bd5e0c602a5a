"""The whole experiment on a real ROS 2 Jazzy install: simulator, learner, planner and recorder.

    ros2 launch ilc_bringup ilc_experiment.launch.py params_file:=/path/to/scenario.yaml

``params_file`` is a ROS parameters file (``/**: ros__parameters:``) read by every node; it
defaults to the installed ``share/ilc_bringup/config/ur5e_payload.yaml``. All nodes run on the
simulator's ``/clock`` (``use_sim_time`` true). The recorder (``ilc-record OUTPUT_DIR``) writes one
MCAP file per run to ``output_dir``. Every node is respawned when it dies and keeps its state in
``output_dir/state/<node>.state``, so it goes on where it stopped; the planner starts iteration 0
only once the simulator, the learner and the recorder subscribe to the reference
(docs/faults.md).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare


def generate_launch_description() -> LaunchDescription:
    """Declare the launch arguments and start the four nodes with the scenario's parameters."""
    params_file = LaunchConfiguration("params_file")
    use_sim_time = ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool)
    output_dir = LaunchConfiguration("output_dir")

    def state_file(node: str) -> ParameterValue:
        return ParameterValue([output_dir, f"/state/{node}.state"], value_type=str)
    return LaunchDescription([
        DeclareLaunchArgument(
            "params_file",
            default_value=PathJoinSubstitution(
                [FindPackageShare("ilc_bringup"), "config", "ur5e_payload.yaml"]),
            description="ROS parameters file of the scenario, read by every node",
        ),
        DeclareLaunchArgument(
            "use_sim_time", default_value="true",
            description="run every node on the simulator's /clock",
        ),
        DeclareLaunchArgument(
            "output_dir", default_value="runs/ros2_launch",
            description="directory the recorder writes its MCAP files to",
        ),
        Node(
            package="robot_sim", executable="robot_sim_node", name="robot_sim",
            # MuJoCo loads no GL library (60-150 ms of start-up): the simulator renders nothing
            additional_env={"MUJOCO_GL": "disable"},
            parameters=[params_file, {"use_sim_time": use_sim_time,
                                      "sim.state_file": state_file("robot_sim")}],
            output="screen",
            respawn=True, respawn_delay=1.0,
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
                "planner.wait_for_nodes": "robot_sim,ilc_learner,ilc_recorder",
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
