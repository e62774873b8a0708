"""Foundation: a prfi_ros node process serves a prfi_interfaces service over loopback DDS."""

from __future__ import annotations

import threading
import time

import pytest
from ros_client import RosClient

from prfi_interfaces.srv import PlanRelays
from prfi_ros.nodes.node_set import NodeSet, default_nodes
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


def _plan_request() -> PlanRelays.Request:
    request = PlanRelays.Request()
    request.bs.x, request.bs.y = 5.0, 5.0
    request.ue.x, request.ue.y = 95.0, 95.0
    request.min_ue_rate_bps = 160e6
    return request


@pytest.mark.parametrize("busy", ["waiting for a map", "planning"])
def test_sigint_stops_the_planner_at_once_while_a_request_is_busy(ros_env, tmp_path, busy):
    """Before, rclpy's executor threads were joined at exit: the node outlived SIGINT and
    SIGTERM for as long as the request waited (map_wait_s, or time_budget_s) and was killed."""
    if busy == "planning":  # C = 20 000: the roadmap alone takes seconds
        specs = default_nodes(planner_parameters={"n_samples": 20_000, "time_budget_s": 60.0})
    else:
        specs = default_nodes(planner_parameters={"map_wait_s": 60.0})[1:]
        specs[0].ready_marker = "serving plan_relays"
    nodes = NodeSet(specs, env=ros_env, log_dir=tmp_path / "nodes").start()
    answer: list[object] = []

    def request() -> None:
        c = RosClient("prfi_busy_client")
        try:
            answer.append(c.call(PlanRelays, "plan_relays", _plan_request(), timeout_s=4.0))
        except TimeoutError as exc:  # the node may go before it can answer
            answer.append(exc)
        finally:
            c.close()

    thread = threading.Thread(target=request)
    try:
        thread.start()
        time.sleep(2.0)  # the request is in the node by now
        assert not answer, answer  # and still busy there
        started = time.monotonic()
        code = nodes.processes["planner_node"].stop(timeout_s=5.0)
        elapsed = time.monotonic() - started
    finally:
        nodes.stop()
        thread.join(timeout=20.0)
    assert code == 0, nodes.log("planner_node")
    assert elapsed < 3.0  # SIGINT alone, no SIGTERM / SIGKILL escalation
    if answer and isinstance(answer[0], PlanRelays.Response):
        assert answer[0].error_code in (PlanRelays.Response.UNKNOWN, PlanRelays.Response.NO_MAP), (
            answer[0].error_msg
        )
