"""Foundation: a prfi_ros node process serves a prfi_interfaces service over loopback DDS."""

from __future__ import annotations

import time

import pytest
from ros_client import RosClient

from prfi_interfaces.srv import PlanRelays
from prfi_ros.nodes.processes import NodeProcess, node_command


@pytest.fixture
def planner_without_map(ros_env, tmp_path):
    """A planner_node process with no channel map on its domain, stopped after the test."""
    node = NodeProcess(
        "planner_node",
        node_command("prfi_ros.nodes.planner_node", {"map_wait_s": 0.5}),
        env=ros_env,
        log_path=tmp_path / "planner_node.log",
    ).start()
    yield node
    node.stop()


def test_plan_request_without_map_gets_no_map_over_dds(planner_without_map):
    client = RosClient()
    try:
        request = PlanRelays.Request()
        request.bs.x, request.bs.y = 5.0, 5.0
        request.ue.x, request.ue.y = 95.0, 95.0
        started = time.monotonic()
        response = client.call(PlanRelays, "plan_relays", request, timeout_s=30.0)
        elapsed = time.monotonic() - started
    finally:
        client.close()
    assert response.error_code == PlanRelays.Response.NO_MAP, planner_without_map.output()
    assert "channel_map" in response.error_msg
    assert len(response.paths) == 0
    # The wait for a map is bounded by the node's map_wait_s (0.5 s), not a hang.
    assert elapsed < 25.0
    assert planner_without_map.alive()


def test_node_process_stops_cleanly_on_sigint(ros_env, tmp_path):
    node = NodeProcess(
        "planner_node",
        node_command("prfi_ros.nodes.planner_node"),
        env=ros_env,
        log_path=tmp_path / "planner.log",
    ).start()
    client = RosClient()
    try:
        client.wait_for(
            lambda: (
                "planner_node" in client.node.get_node_names()
                and client.node.count_subscribers("/channel_map") >= 1
            ),
            timeout_s=20.0,
            what="planner_node on the graph",
        )
    finally:
        client.close()
    code = node.stop(timeout_s=5.0)
    assert code == 0, node.output()
    assert not node.alive()
