"""ament_python package prfi_ros.

Installed with pip or colcon, console scripts land in ``<prefix>/bin``; ``ros2 run prfi_ros
EXE`` looks in ``<prefix>/lib/prfi_ros``, so small wrappers there (``scripts/``, installed as
data files) run the console script of the same prefix. One mechanism serves both routes.
"""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "prfi_ros"

NODE_EXECUTABLES = {
    "planner_node": "prfi_ros.nodes.planner_node:main",
    "channel_map_node": "prfi_ros.nodes.channel_map_node:main",
    "waypoint_bridge_node": "prfi_ros.nodes.waypoint_bridge_node:main",
    "relay_mission_node": "prfi_ros.nodes.relay_mission_node:main",
    "recorder_node": "prfi_ros.nodes.recorder_node:main",
}

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
        (
            f"share/{PACKAGE}/config",
            glob("config/*.yaml")
            + glob("config/*.xml")
            + glob("config/*.rviz")
            + glob("config/*.json"),
        ),
        (f"share/{PACKAGE}/config/scenes", glob("config/scenes/*.yaml")),
        (f"share/{PACKAGE}/config/radio", glob("config/radio/*.yaml")),
        (f"lib/{PACKAGE}", [f"scripts/{name}" for name in NODE_EXECUTABLES]),
    ],
    package_data={PACKAGE: ["py.typed"]},
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="prfi_ros maintainers",
    maintainer_email="maintainers@prfi-ros.invalid",
    description="PRFI relay-UAV trajectory planning on ROS 2 Jazzy, with MAVLink mission upload.",
    license="BSD-3-Clause",
    python_requires=">=3.11",
    entry_points={
        "console_scripts": [
            "prfi = prfi_ros.cli:main",
            *(f"{name} = {target}" for name, target in NODE_EXECUTABLES.items()),
        ],
    },
)
