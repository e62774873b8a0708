"""The installed package is what ``ros2 run`` and the ament index expect (checked after install).

``make test`` installs prfi_ros into the venv (non-editable, with data files) before running
the tests; these tests look at that install the way ros2cli does: the ament index under
AMENT_PREFIX_PATH, then ``<prefix>/lib/<package>/<executable>``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory
from ros_client import RosClient

from prfi_interfaces.msg import ChannelMap
from prfi_interfaces.srv import PlanRelays
from prfi_ros.nodes.processes import NodeProcess
from prfi_ros.nodes.qos import LATCHED_QOS

EXECUTABLES = ("planner_node", "channel_map_node", "waypoint_bridge_node", "relay_mission_node")


@pytest.fixture(autouse=True)
def ament_prefix(monkeypatch):
    """The venv is the ament prefix of a pip install (ros2cli would need the same)."""
    monkeypatch.setenv("AMENT_PREFIX_PATH", sys.prefix)


def test_ament_index_knows_both_packages_and_their_data():
    assert Path(get_package_prefix("prfi_ros")) == Path(sys.prefix)
    share = Path(get_package_share_directory("prfi_ros"))
    assert (share / "package.xml").is_file()
    assert (share / "launch" / "relay_mission.launch.py").is_file()
    for name in ("channel_map.yaml", "planner.yaml", "waypoint_bridge.yaml", "relay_mission.yaml"):
        assert (share / "config" / name).is_file(), name
    assert (share / "config" / "scenes" / "paper_city.yaml").is_file()
    assert (Path(get_package_share_directory("prfi_interfaces")) / "srv").is_dir()


@pytest.mark.parametrize("name", EXECUTABLES)
def test_ros2_run_finds_each_node_executable(name):
    path = Path(get_package_prefix("prfi_ros")) / "lib" / "prfi_ros" / name
    assert path.is_file() and os.access(path, os.X_OK), path


def test_the_installed_executable_serves_over_dds(ros_env, tmp_path):
    """What `ros2 run prfi_ros planner_node` starts: a real node answering plan_relays."""
    exe = Path(get_package_prefix("prfi_ros")) / "lib" / "prfi_ros" / "planner_node"
    node = NodeProcess(
        "planner_node",
        [str(exe), "--ros-args", "-p", "map_wait_s:=0.3"],
        env={**ros_env, "AMENT_PREFIX_PATH": sys.prefix},
        log_path=tmp_path / "planner.log",
    ).start()
    client = RosClient("install_test_client")
    try:
        response = client.call(PlanRelays, "plan_relays", PlanRelays.Request(), timeout_s=30.0)
    finally:
        client.close()
        code = node.stop()
    assert response.error_code == PlanRelays.Response.NO_MAP, node.output()
    assert code == 0, node.output()


def test_channel_map_node_without_parameters_serves_the_paper_city(ros_env, tmp_path):
    """`ros2 run prfi_ros channel_map_node` with no parameters: the bundled paper city."""
    exe = Path(get_package_prefix("prfi_ros")) / "lib" / "prfi_ros" / "channel_map_node"
    node = NodeProcess(
        "channel_map_node",
        [str(exe)],
        env={**ros_env, "AMENT_PREFIX_PATH": sys.prefix},
        log_path=tmp_path / "channel_map.log",
    ).start()
    client = RosClient("install_test_map_client")
    got: list[ChannelMap] = []
    try:
        client.node.create_subscription(ChannelMap, "channel_map", got.append, LATCHED_QOS)
        client.wait_for(lambda: bool(got), timeout_s=30.0, what="latched channel_map")
        assert node.alive(), node.output()
    finally:
        client.close()
        code = node.stop()
    assert got[0].scene_name == "paper_city" and got[0].revision >= 1
    assert "scene paper_city" in node.output() and "bundled default" in node.output()
    assert code == 0, node.output()
