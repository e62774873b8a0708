"""The README's colcon route, built for real: ``colcon build --base-paths . prfi_interfaces``.

colcon comes from PyPI (``colcon-common-extensions`` in requirements/dev.in) and builds
against this venv's ROS 2 wheels, in a copy of the repository's files under tmp_path (the
tracked files plus new untracked ones, as a clone with the working changes). Then one node
runs from ``install/``: ``channel_map_node`` through the install's ``lib/prfi_ros`` wrapper
(what ``ros2 run prfi_ros channel_map_node`` executes) after sourcing the install's
``local_setup.bash``, and publishes its latched ``channel_map`` over DDS. About 1-3 minutes
(the interface package's rosidl build dominates; see docs/SETUP.md).
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from ros_client import RosClient

from prfi_interfaces.msg import ChannelMap
from prfi_ros.nodes.processes import NodeProcess
from prfi_ros.nodes.qos import LATCHED_QOS

REPO = Path(__file__).resolve().parents[1]
VENV = Path(sys.prefix)
BUILD_TIMEOUT_S = 900


def _copy_sources(dest: Path) -> None:
    """The files a clone has, plus untracked new ones (not ignored), copied to ``dest``."""
    listed = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=REPO,
        capture_output=True,
        check=True,
    ).stdout.decode()
    for name in filter(None, listed.split("\0")):
        src = REPO / name
        if src.is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name)


def _build_env() -> dict[str, str]:
    """The venv as the ROS prefix (what sourcing /opt/ros/jazzy/setup.bash gives with apt)."""
    env = dict(os.environ)
    env["PATH"] = f"{VENV / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    env["AMENT_PREFIX_PATH"] = str(VENV)
    env["CMAKE_PREFIX_PATH"] = str(VENV)
    env.pop("PYTHONPATH", None)
    return env


@pytest.fixture(scope="module")
def workspace(tmp_path_factory) -> Path:
    if shutil.which("git") is None or not (REPO / ".git").exists():
        pytest.skip("needs the repository's git checkout to know its files")
    ws = tmp_path_factory.mktemp("colcon_ws")
    _copy_sources(ws)
    env = _build_env()
    listed = subprocess.run(
        ["colcon", "list", "--base-paths", ".", "prfi_interfaces"],
        cwd=ws,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert listed.returncode == 0, listed.stderr
    kinds = {line.split()[0]: line.split()[-1] for line in listed.stdout.splitlines() if line}
    assert kinds == {"prfi_interfaces": "(ros.ament_cmake)", "prfi_ros": "(ros.ament_python)"}
    built = subprocess.run(
        ["colcon", "build", "--base-paths", ".", "prfi_interfaces"],
        cwd=ws,
        env=env,
        capture_output=True,
        text=True,
        timeout=BUILD_TIMEOUT_S,
    )
    assert built.returncode == 0, built.stdout[-4000:] + built.stderr[-4000:]
    assert "2 packages finished" in built.stdout
    return ws


def _in_install(ws: Path, command: str) -> list[str]:
    """bash: source the install's local_setup.bash, then run ``command`` from ``/``."""
    setup = shlex.quote(str(ws / "install" / "local_setup.bash"))
    return ["bash", "-c", f"source {setup} && cd / && exec {command}"]


def test_the_install_holds_both_packages_and_the_ros2_run_wrappers(workspace):
    install = workspace / "install"
    for name in ("planner_node", "channel_map_node", "waypoint_bridge_node", "relay_mission_node"):
        wrapper = install / "prfi_ros" / "lib" / "prfi_ros" / name
        assert wrapper.is_file() and os.access(wrapper, os.X_OK), wrapper
    share = install / "prfi_ros" / "share"
    assert (share / "ament_index" / "resource_index" / "packages" / "prfi_ros").is_file()
    assert (share / "prfi_ros" / "config" / "channel_map.yaml").is_file()
    assert (install / "prfi_interfaces" / "share" / "prfi_interfaces" / "srv").is_dir()
    # After sourcing, Python finds both packages in install/, not in the venv
    found = subprocess.run(
        _in_install(
            workspace,
            f"{shlex.quote(sys.executable)} -c 'import prfi_ros, prfi_interfaces; "
            "print(prfi_ros.__file__); print(prfi_interfaces.__file__)'",
        ),
        env={**os.environ, "AMENT_PREFIX_PATH": str(VENV)},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert found.returncode == 0, found.stderr
    for line in found.stdout.split():
        assert Path(line).is_relative_to(install), line


def test_channel_map_node_runs_from_the_install_and_publishes_over_dds(
    workspace, ros_env, tmp_path
):
    install = workspace / "install"
    wrapper = install / "prfi_ros" / "lib" / "prfi_ros" / "channel_map_node"
    params = install / "prfi_ros" / "share" / "prfi_ros" / "config" / "channel_map.yaml"
    node = NodeProcess(
        "channel_map_node",
        _in_install(
            workspace,
            f"{shlex.quote(str(wrapper))} --ros-args --params-file {shlex.quote(str(params))}",
        ),
        env={**ros_env, "AMENT_PREFIX_PATH": str(VENV)},
        log_path=tmp_path / "channel_map.log",
    ).start()
    client = RosClient("colcon_route_client")
    got: list[ChannelMap] = []
    try:
        client.node.create_subscription(ChannelMap, "channel_map", got.append, LATCHED_QOS)
        client.wait_for(lambda: bool(got), timeout_s=60.0, what="channel_map from the install")
    finally:
        client.close()
        code = node.stop()
    assert got[0].header.frame_id == "map" and got[0].scene_name, node.output()
    assert code == 0, node.output()
