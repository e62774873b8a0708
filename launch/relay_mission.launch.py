"""Start the prfi_ros node set: channel_map_node, planner_node, waypoint_bridge_node and
relay_mission_node (the RelayMission action).

    ros2 launch prfi_ros relay_mission.launch.py
    ros2 launch prfi_ros relay_mission.launch.py scene_file:=/path/city.yaml radio_profile:=paper
    ros2 launch prfi_ros relay_mission.launch.py record:=/tmp/run.mcap   # + recorder_node

Without ``ros2 launch`` (e.g. a pip-only venv), ``prfi_ros.nodes.node_set.NodeSet`` starts
the same nodes with the same parameter files as processes.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, NotEqualsSubstitution, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description() -> LaunchDescription:
    """The four nodes; launch arguments override the YAML files."""
    config = PathJoinSubstitution([FindPackageShare("prfi_ros"), "config"])
    arguments = [
        DeclareLaunchArgument(
            "channel_map_params",
            default_value=PathJoinSubstitution([config, "channel_map.yaml"]),
            description="parameter file of channel_map_node",
        ),
        DeclareLaunchArgument(
            "planner_params",
            default_value=PathJoinSubstitution([config, "planner.yaml"]),
            description="parameter file of planner_node",
        ),
        DeclareLaunchArgument(
            "bridge_params",
            default_value=PathJoinSubstitution([config, "waypoint_bridge.yaml"]),
            description="parameter file of waypoint_bridge_node",
        ),
        DeclareLaunchArgument(
            "mission_params",
            default_value=PathJoinSubstitution([config, "relay_mission.yaml"]),
            description="parameter file of relay_mission_node",
        ),
        DeclareLaunchArgument(
            "scene_file",
            default_value="paper_city",
            description="scene YAML path or bundled scene name",
        ),
        DeclareLaunchArgument(
            "radio_profile",
            default_value="paper",
            description="radio profile YAML path or bundled profile name",
        ),
        DeclareLaunchArgument(
            "record",
            default_value="",
            description="MCAP file recorder_node writes the node set's topics to (empty: none)",
        ),
    ]
    channel_map_node = Node(
        package="prfi_ros",
        executable="channel_map_node",
        name="channel_map_node",
        output="screen",
        parameters=[
            LaunchConfiguration("channel_map_params"),
            {
                "scene_file": LaunchConfiguration("scene_file"),
                "radio_profile": LaunchConfiguration("radio_profile"),
            },
        ],
    )
    planner_node = Node(
        package="prfi_ros",
        executable="planner_node",
        name="planner_node",
        output="screen",
        parameters=[LaunchConfiguration("planner_params")],
    )
    waypoint_bridge_node = Node(
        package="prfi_ros",
        executable="waypoint_bridge_node",
        name="waypoint_bridge_node",
        output="screen",
        parameters=[LaunchConfiguration("bridge_params")],
    )
    relay_mission_node = Node(
        package="prfi_ros",
        executable="relay_mission_node",
        name="relay_mission_node",
        output="screen",
        parameters=[LaunchConfiguration("mission_params")],
    )
    recorder_node = Node(
        package="prfi_ros",
        executable="recorder_node",
        name="recorder_node",
        output="screen",
        parameters=[{"output_file": LaunchConfiguration("record")}],
        condition=IfCondition(NotEqualsSubstitution(LaunchConfiguration("record"), "")),
    )
    return LaunchDescription(
        [
            *arguments,
            recorder_node,
            channel_map_node,
            planner_node,
            waypoint_bridge_node,
            relay_mission_node,
        ]
    )
