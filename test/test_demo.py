"""The main job end to end: ``prfi demo`` as a user runs it, in a temporary directory."""

from __future__ import annotations

import json
import math
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from prfi_ros.mission import read_qgc_waypoints
from prfi_ros.nodes.domains import pick_free_domain

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _node_processes_on_domain(domain: int) -> list[int]:
    """Pids of prfi_ros node processes whose environment names ROS_DOMAIN_ID ``domain``."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes()
            environ = (entry / "environ").read_bytes()
        except OSError:
            continue
        if b"prfi_ros.nodes." in cmdline and f"ROS_DOMAIN_ID={domain}\0".encode() in environ:
            found.append(int(entry.name))
    return found


def _demo_command(tmp_path: Path, domain: int, *extra: str) -> list[str]:
    """``prfi demo`` writing to ``tmp_path/out`` on ROS domain ``domain``."""
    return [
        sys.executable,
        "-m",
        "prfi_ros.cli",
        "demo",
        "--out",
        str(tmp_path / "out"),
        "--domain-id",
        str(domain),
        "--timeout",
        "60",
        *extra,
    ]


def _run_demo(tmp_path: Path, *extra: str, domain: int) -> subprocess.CompletedProcess:
    return subprocess.run(
        _demo_command(tmp_path, domain, *extra),
        capture_output=True,
        text=True,
        timeout=240,
        check=False,
    )


@pytest.fixture
def domain():
    """A free domain in 1..101, held while the test runs (the demo's own lease mechanism)."""
    with pick_free_domain() as lease:
        yield lease.domain_id


def test_demo_writes_every_output_and_leaves_no_process(tmp_path, domain):
    result = _run_demo(tmp_path, domain=domain)
    assert result.returncode == 0, result.stdout + result.stderr
    out = tmp_path / "out"
    plan = json.loads((out / "plan.json").read_text())
    assert plan["status"] == "success"
    assert plan["connection_time_s"] is not None and math.isfinite(plan["connection_time_s"])
    assert len(plan["trajectories"]) == 2
    for name in ("trajectories_3d.png", "top_view.png", "rates.png"):
        data = (out / name).read_bytes()
        assert data.startswith(PNG_SIGNATURE) and len(data) > 10_000, name
    summary = json.loads((out / "missions.json").read_text())
    for k in (1, 2):
        _, items = read_qgc_waypoints(out / f"uav{k}.waypoints")  # row 0 is the home
        assert len(items) == summary["missions"][k - 1]["items"] > 3
        qgc = json.loads((out / f"uav{k}.plan").read_text())
        assert qgc["fileType"] == "Plan"
    assert "connection time" in result.stdout and "all node processes stopped" in result.stdout
    assert _node_processes_on_domain(domain) == []


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--bs", "1,2"], "--bs must be X,Y,Z"),
        (["--rate", "-5"], "--rate must be a positive"),
        (["--relays", "0"], "--relays must be in 1..6"),
        (["--timeout", "nan"], "--timeout must be a positive"),
        (["--autopilot", "3=udpin:127.0.0.1:14540"], "--autopilot UAV 3 is not in 1..2"),
    ],
)
def test_bad_demo_arguments_exit_2_before_any_node_starts(tmp_path, capsys, args, words):
    from prfi_ros.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(["demo", "--out", str(tmp_path / "out"), *args])
    assert exit_info.value.code == 2
    assert words in capsys.readouterr().err
    assert not (tmp_path / "out" / "logs").exists()


def test_demo_with_ue_inside_a_building_fails_clearly_and_cleans_up(tmp_path, domain):
    result = _run_demo(tmp_path, "--ue", "15,15,0", domain=domain)
    assert result.returncode == 2  # a UE the scene cannot take is bad input
    assert "INSIDE_OBSTACLE" in result.stderr and "ue" in result.stderr
    assert _node_processes_on_domain(domain) == []


def test_demo_picks_a_free_domain_in_the_recommended_range(tmp_path):
    """It picked 150..199, outside the 0..101 ROS 2 recommends on Linux."""
    command = [c for c in _demo_command(tmp_path, 0, "--ue", "15,15,0") if c != "0"]
    command.remove("--domain-id")
    result = subprocess.run(command, capture_output=True, text=True, timeout=240, check=False)
    assert result.returncode == 2, result.stdout + result.stderr  # UE inside a building
    found = re.search(r"ROS_DOMAIN_ID (\d+)", result.stdout)
    assert found, result.stdout
    domain = int(found.group(1))
    assert 1 <= domain <= 101
    assert _node_processes_on_domain(domain) == []


def test_demo_with_unreachable_rate_fails_clearly(tmp_path, domain):
    result = _run_demo(tmp_path, "--rate", "5e9", domain=domain)
    assert result.returncode == 1
    assert "UNREACHABLE_RATE" in result.stderr
    assert _node_processes_on_domain(domain) == []


def _mission_peers(n: int) -> tuple[list[int], list]:
    """``n`` MAVSDK MissionRawServer autopilots (system ids 1..n) on free loopback ports."""
    from prfi_ros.mission.testing import MavsdkMissionPeer

    ports = []
    for _ in range(n):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.bind(("127.0.0.1", 0))
            ports.append(sock.getsockname()[1])
    peers = [MavsdkMissionPeer(("127.0.0.1", port), system_id=k) for k, port in enumerate(ports, 1)]
    return ports, peers


def test_demo_uploads_both_missions_to_real_autopilot_peers(tmp_path, domain):
    """--autopilot: the bridge uploads to two MAVSDK MissionRawServer autopilots on loopback."""
    ports, peers = _mission_peers(2)
    try:
        result = _run_demo(
            tmp_path,
            "--autopilot",
            f"udpin:127.0.0.1:{ports[0]}",
            f"2=udpin:127.0.0.1:{ports[1]}",
            domain=domain,
        )
        assert result.returncode == 0, result.stdout + result.stderr
        assert "uploaded and verified: UAV 1, 2" in result.stdout
        summary = json.loads((tmp_path / "out" / "missions.json").read_text())
        for peer, mission in zip(peers, summary["missions"], strict=True):
            received = peer.wait_received(timeout_s=5.0)
            assert received is not None and len(received) == mission["items"]
    finally:
        for peer in peers:
            peer.close()
    assert _node_processes_on_domain(domain) == []


def test_demo_with_three_relays_plans_uploads_and_draws_all_three(tmp_path, domain):
    """--relays 3: the planner node plans three relays from the 6 m ring with 5 m between
    them, the bridge uploads three missions to three MAVSDK MissionRawServer autopilots
    on loopback, and the pictures and files cover UAV-1 … UAV-3."""
    from prfi_ros.planning import Trajectory, closest_approach
    from prfi_ros.planning.separation import config_min_distance

    ports, peers = _mission_peers(3)
    try:
        specs = [f"{k}=udpin:127.0.0.1:{port}" for k, port in enumerate(ports, 1)]
        result = _run_demo(tmp_path, "--relays", "3", "--autopilot", *specs, domain=domain)
        assert result.returncode == 0, result.stdout + result.stderr
        assert "uploaded and verified: UAV 1, 2, 3" in result.stdout
        assert "UAV-3" in result.stdout
        out = tmp_path / "out"
        plan = json.loads((out / "plan.json").read_text())
        assert plan["status"] == "success" and len(plan["trajectories"]) == 3
        trajs = [
            Trajectory(
                np.array([w["t"] for w in tr]), np.array([[w["x"], w["y"], w["z"]] for w in tr])
            )
            for tr in plan["trajectories"]
        ]
        assert closest_approach(trajs).keeps(5.0)  # the node's default ring and separation
        starts = np.array([tr.positions[0] for tr in trajs])
        assert np.all(config_min_distance(starts[None]) >= 6.0 - 1e-6)  # three take-off points
        summary = json.loads((out / "missions.json").read_text())
        assert len(summary["missions"]) == 3
        for k, (peer, mission) in enumerate(zip(peers, summary["missions"], strict=True), 1):
            _, items = read_qgc_waypoints(out / f"uav{k}.waypoints")
            assert len(items) == mission["items"] > 3
            received = peer.wait_received(timeout_s=5.0)
            assert received is not None and len(received) == mission["items"]
        for name in ("trajectories_3d.png", "top_view.png", "rates.png"):
            data = (out / name).read_bytes()
            assert data.startswith(PNG_SIGNATURE) and len(data) > 10_000, name
    finally:
        for peer in peers:
            peer.close()
    assert _node_processes_on_domain(domain) == []


def test_a_failed_demo_upload_advises_what_works_once_the_nodes_are_stopped(tmp_path, domain):
    """The demo passed on the bridge's 'retry with upload_missions', a service that is gone
    when the demo ends; it now gives the prfi mission upload command line."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        silent = sock.getsockname()[1]  # nobody sends from here: no heartbeat
    result = _run_demo(tmp_path, "--autopilot", f"udpin:127.0.0.1:{silent}", domain=domain)
    assert result.returncode == 1, result.stdout + result.stderr
    out = result.stdout + result.stderr
    assert "retry with upload_missions" not in out
    plan = tmp_path / "out" / "plan.json"
    assert f"prfi mission upload {plan} --origin=" in out
    assert f"--uav 1=udpin:127.0.0.1:{silent}" in out
    assert _node_processes_on_domain(domain) == []


def _start_demo(tmp_path: Path, domain: int) -> subprocess.Popen:
    """The demo as a terminal starts it: SIGINT at its default (a test runner may ignore it)."""
    return subprocess.Popen(
        _demo_command(tmp_path, domain),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def _wait_until_nodes_ready(out: Path, domain: int, timeout_s: float) -> None:
    """Until every node process runs and each has logged its ready line."""
    from prfi_ros.nodes.node_set import relay_mission_nodes

    markers = {spec.name: spec.ready_marker for spec in relay_mission_nodes()}
    deadline = time.monotonic() + timeout_s
    while True:
        logs = {name: out / "logs" / f"{name}.log" for name in markers}
        ready = [
            name
            for name, marker in markers.items()
            if logs[name].exists() and marker in logs[name].read_text(errors="replace")
        ]
        if len(ready) == len(markers) and len(_node_processes_on_domain(domain)) == len(markers):
            return
        assert time.monotonic() < deadline, f"only {ready} ready within {timeout_s} s"
        time.sleep(0.02)


def _wait_no_nodes(domain: int, timeout_s: float) -> list[int]:
    deadline = time.monotonic() + timeout_s
    while (left := _node_processes_on_domain(domain)) and time.monotonic() < deadline:
        time.sleep(0.1)
    return left


@pytest.mark.parametrize(
    "signals",
    [(signal.SIGINT,), (signal.SIGTERM,), (signal.SIGINT, signal.SIGINT)],
    ids=["ctrl-c", "sigterm", "ctrl-c-twice"],
)
def test_interrupted_demo_stops_every_node_and_says_so(tmp_path, domain, signals):
    """Ctrl-C (SIGINT to the demo), SIGTERM, or an impatient second Ctrl-C during the
    teardown, once the nodes are up and the demo is planning: exit 130, nothing left."""
    demo = _start_demo(tmp_path, domain)
    try:
        _wait_until_nodes_ready(tmp_path / "out", domain, timeout_s=60.0)
        sent = time.monotonic()
        for sig in signals:
            demo.send_signal(sig)
            time.sleep(0.05)
        _, err = demo.communicate(timeout=30.0)
        elapsed = time.monotonic() - sent
    finally:
        if demo.poll() is None:
            demo.kill()
            demo.communicate()
    left = _wait_no_nodes(domain, timeout_s=5.0)
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    assert demo.returncode == 130, err
    assert f"interrupted ({signals[0].name})" in err and "all node processes stopped" in err
    assert "Traceback" not in err, err
    assert left == []
    assert elapsed < 10.0  # every node stops on the first SIGINT, without escalation


def test_killed_demo_leaves_no_node_behind(tmp_path, domain):
    """SIGKILL runs no teardown; the kernel's parent-death signal stops the running nodes."""
    demo = _start_demo(tmp_path, domain)
    try:
        _wait_until_nodes_ready(tmp_path / "out", domain, timeout_s=60.0)
        demo.kill()
        demo.communicate(timeout=10.0)
    finally:
        if demo.poll() is None:
            demo.kill()
    left = _wait_no_nodes(domain, timeout_s=15.0)
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    assert left == []
