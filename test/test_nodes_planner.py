"""planner_node and channel_map_node as real processes on loopback DDS: plans and bad requests."""

from __future__ import annotations

import itertools
import math
import threading
import time

import numpy as np
import pytest
from geometry_msgs.msg import Point
from nav_msgs.msg import Path
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from ros_client import RosClient

from prfi_interfaces.msg import RelayPlan
from prfi_interfaces.srv import PlanRelays
from prfi_ros.nodes.node_set import NodeSet
from prfi_ros.nodes.qos import LATCHED_QOS
from prfi_ros.planning.plan_types import RING_TAKEOFF, PlannerSettings, PlanRequest
from prfi_ros.planning.planner import Planner
from prfi_ros.planning.radio import load_radio_profile
from prfi_ros.planning.scene_loader import load_scene

Code = PlanRelays.Response


@pytest.fixture(scope="module")
def node_set(ros_env, tmp_path_factory):
    """channel_map_node (paper city) and planner_node, ready, stopped after the module."""
    nodes = NodeSet(env=ros_env, log_dir=tmp_path_factory.mktemp("nodes")).start()
    yield nodes
    died = nodes.dead()
    codes = nodes.stop()
    assert not died, f"nodes died during the tests: {died}"
    assert all(code == 0 for code in codes.values()), codes


@pytest.fixture
def client():
    c = RosClient("prfi_planner_test")
    yield c
    c.close()


def plan_request(**fields: object) -> PlanRelays.Request:
    """A request on the paper city, BS (5, 5, 0) to UE (95, 95, 0) at 100 Mbit/s."""
    req = PlanRelays.Request()
    req.bs.x, req.bs.y, req.bs.z = 5.0, 5.0, 0.0
    req.ue.x, req.ue.y, req.ue.z = 95.0, 95.0, 0.0
    req.min_ue_rate_bps = 100e6
    for name, value in fields.items():
        target, _, attr = name.partition("__")
        if attr:
            setattr(getattr(req, target), attr, value)
        else:
            setattr(req, name, value)
    return req


def seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def call_plan(client: RosClient, request: PlanRelays.Request, node_set: NodeSet):
    response = client.call(PlanRelays, "plan_relays", request, timeout_s=30.0)
    node_set.check_alive()
    return response


def assert_good_plan(
    response: PlanRelays.Response,
    node_set: NodeSet,
    relays: int = 2,
    bs: tuple[float, float, float] = (5.0, 5.0, 0.0),
) -> None:
    """A valid plan; the relays take off from the node's default ring (6 m apart) near the
    BS, and stay 5 m apart throughout."""
    assert response.error_code == Code.SUCCESS, (response.error_msg, node_set.log("planner_node"))
    assert len(response.paths) == relays
    assert math.isfinite(response.connection_time_s) and response.connection_time_s > 0
    assert response.ue_rate_bps >= 100e6
    assert response.min_relay_distance_m >= 5.0 - 1e-6
    firsts = []
    for path in response.paths:
        epoch = seconds(path.header.stamp)
        stamps = [seconds(p.header.stamp) for p in path.poses]
        assert len(stamps) >= 2
        assert stamps[0] == pytest.approx(epoch)  # t = 0 at the take-off point
        assert all(b > a for a, b in itertools.pairwise(stamps))
        first = path.poses[0].pose.position
        firsts.append((first.x, first.y, first.z))
    firsts = np.asarray(firsts)
    assert np.allclose(firsts[:, 2], bs[2])
    assert np.all(np.linalg.norm(firsts[:, :2] - np.asarray(bs[:2]), axis=1) < 15.0)
    gaps = np.linalg.norm(firsts[:, None] - firsts[None], axis=2)[np.triu_indices(relays, 1)]
    assert np.all(gaps >= 6.0 - 1e-6)


@pytest.mark.parametrize("relays", [3, 5])
def test_plan_relays_with_more_than_two_relays(node_set, client, relays):
    response = call_plan(client, plan_request(num_relays=relays), node_set)
    assert_good_plan(response, node_set, relays)


def test_plan_on_the_paper_city_and_latched_paths(node_set, client):
    response = call_plan(client, plan_request(), node_set)
    assert_good_plan(response, node_set)
    assert response.plan_id >= 1 and response.map_revision == 1
    # A subscriber that joins after publication still gets the latched paths and plan.
    got: dict[str, object] = {}
    for k in (1, 2):
        client.node.create_subscription(
            Path, f"uav{k}/planned_path", lambda m, k=k: got.__setitem__(f"uav{k}", m), LATCHED_QOS
        )
    client.node.create_subscription(
        RelayPlan, "relay_plan", lambda m: got.__setitem__("plan", m), LATCHED_QOS
    )
    client.wait_for(
        lambda: {"uav1", "uav2", "plan"} <= set(got) and got["plan"].plan_id == response.plan_id,
        timeout_s=15.0,
        what="latched uav1/uav2 planned_path and relay_plan",
    )
    for k in (1, 2):
        latched = got[f"uav{k}"]
        sent = response.paths[k - 1]
        assert [p.pose.position for p in latched.poses] == [p.pose.position for p in sent.poses]
        assert [p.header.stamp for p in latched.poses] == [p.header.stamp for p in sent.poses]
    plan = got["plan"]
    assert plan.map_revision == response.map_revision and plan.planner == "prfi"
    assert plan.connection_time_s == response.connection_time_s
    assert plan.paths[0].header.stamp == response.paths[0].header.stamp


BAD_REQUESTS = [
    ("ue inside a building", {"ue__x": 15.0, "ue__y": 15.0}, Code.INSIDE_OBSTACLE, "ue"),
    ("bs below the ground", {"bs__z": -5.0}, Code.OUTSIDE_REGION, "bs"),
    ("geographic on a map without origin", {"geographic": True}, Code.INVALID_ARGUMENT, "bs_geo"),
    ("NaN coordinate", {"ue__y": math.nan}, Code.NON_FINITE_INPUT, "ue.y"),
    ("negative rate", {"min_ue_rate_bps": -5.0}, Code.INVALID_ARGUMENT, "min_ue_rate_bps"),
    ("unreachable rate", {"min_ue_rate_bps": 1e12}, Code.UNREACHABLE_RATE, "min_ue_rate_bps"),
    ("7 relays", {"num_relays": 7}, Code.UNSUPPORTED_RELAY_COUNT, "num_relays"),
    (
        "3 relays for benchmark 3",
        {"num_relays": 3, "planner": "benchmark3"},
        Code.UNSUPPORTED_RELAY_COUNT,
        "num_relays",
    ),
    ("unknown planner", {"planner": "rrt_star"}, Code.UNKNOWN_PLANNER, "planner"),
    ("time budget too small", {"time_budget_s": 1e-6}, Code.TIMEOUT, "time_budget_s"),
    ("negative speed", {"max_speed_mps": -1.0}, Code.INVALID_ARGUMENT, "max_speed_mps"),
    (
        "reserve above the limit",
        {"speed_reserve_mps": 3.0},
        Code.INVALID_ARGUMENT,
        "speed_reserve_mps",
    ),
    # rclpy serialises a Python int in a float64 field as 5e-324: reported, not planned with.
    (
        "int in a float field",
        {"min_ue_rate_bps": 100_000_000},
        Code.INVALID_ARGUMENT,
        "min_ue_rate_bps",
    ),
    ("other frame", {"header__frame_id": "odom"}, Code.INVALID_ARGUMENT, "header.frame_id"),
    (
        "take-off point inside a building",
        {"takeoff_points": [Point(x=5.0, y=5.0), Point(x=15.0, y=15.0)]},
        Code.INSIDE_OBSTACLE,
        "takeoff_points[1]",
    ),
    (
        "start in the air for 1 of 2 relays",
        {"start_config": [Point(x=20.0, y=5.0, z=30.0)]},
        Code.INVALID_ARGUMENT,
        "start_config",
    ),
    ("negative separation", {"min_separation_m": -1.0}, Code.INVALID_ARGUMENT, "min_separation_m"),
    ("one vehicle for two relays", {"vehicles": [2, 2]}, Code.INVALID_ARGUMENT, "vehicles"),
    ("a vehicle 0", {"vehicles": [0, 1]}, Code.INVALID_ARGUMENT, "vehicles"),
    (
        "a walking UE inside a building",
        {"ue_stretch": [Point(x=95.0, y=90.0), Point(x=15.0, y=15.0)]},
        Code.INSIDE_OBSTACLE,
        "ue_stretch[1]",
    ),
    (
        "stretch sizes that do not add up",
        {"ue_stretch": [Point(x=95.0, y=90.0)], "ue_stretch_sizes": [3, 0]},
        Code.INVALID_ARGUMENT,
        "ue_stretch_sizes",
    ),
]


def test_several_stretches_in_one_call_answer_the_first_that_plans(node_set, client):
    """ue_stretch_sizes: the two far corners cannot be served at 160 Mbit/s, the street
    ahead can: one call, plan of part 1, its paths published."""
    far = [Point(x=5.0, y=95.0), Point(x=95.0, y=5.0)]
    street = [Point(x=95.0, y=float(y)) for y in (90.0, 85.0, 80.0)]
    response = call_plan(
        client,
        plan_request(min_ue_rate_bps=160e6, ue_stretch=far + street, ue_stretch_sizes=[2, 3, 0]),
        node_set,
    )
    assert response.error_code == Code.SUCCESS, response.error_msg
    assert response.ue_stretch_part == 1 and response.plan_id > 0
    alone = call_plan(client, plan_request(min_ue_rate_bps=160e6, ue_stretch=far), node_set)
    assert alone.error_code == Code.UNREACHABLE_RATE and alone.ue_stretch_part == 0


def test_a_plan_from_the_relays_in_the_air(node_set, client):
    """start_config: the paths begin at the relays' positions in the air (replanning)."""
    config = [Point(x=8.0, y=30.0, z=45.0), Point(x=30.0, y=8.0, z=45.0)]  # above the roofs
    response = call_plan(client, plan_request(start_config=config), node_set)
    assert response.error_code == Code.SUCCESS, response.error_msg
    for path, start in zip(response.paths, config, strict=True):
        assert path.poses[0].pose.position == start
    assert response.min_relay_distance_m >= 5.0 - 1e-6


def test_bad_requests_get_their_code_and_field_then_a_good_one_works(node_set, client):
    for what, fields, code, field in BAD_REQUESTS:
        response = call_plan(client, plan_request(**fields), node_set)
        assert response.error_code == code, (what, response.error_msg)
        assert f": {field}:" in response.error_msg, (what, response.error_msg)
        assert len(response.paths) == 0 and response.plan_id == 0, what
    assert_good_plan(call_plan(client, plan_request(), node_set), node_set)


def test_zero_fields_take_the_node_parameters(node_set, client):
    request = plan_request(min_ue_rate_bps=0.0)  # 0: the node's 100 Mbit/s
    request.num_relays = 0  # 0: the node's 2 relays
    assert_good_plan(call_plan(client, request, node_set), node_set)


def _fastest_leg_mps(path: Path) -> float:
    xyz = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in path.poses])
    t = np.array([seconds(p.header.stamp) for p in path.poses])
    return float(np.max(np.linalg.norm(np.diff(xyz, axis=0), axis=1) / np.diff(t)))


def test_a_speed_reserve_plans_the_paths_below_the_limit(node_set, client):
    """speed_reserve_mps: the paths fly at most max_speed_mps minus it, and later."""
    plain = call_plan(client, plan_request(), node_set)
    kept = call_plan(client, plan_request(speed_reserve_mps=0.5), node_set)
    assert_good_plan(kept, node_set)
    fastest = max(_fastest_leg_mps(path) for path in kept.paths)
    assert 1.9 < fastest <= 2.0 + 1e-6
    assert max(_fastest_leg_mps(path) for path in plain.paths) > 2.4
    assert kept.connection_time_s > plain.connection_time_s
    # The relay plan the bridge flies keeps the limit: a relay behind may catch up to it.
    got: dict[str, RelayPlan] = {}
    client.node.create_subscription(
        RelayPlan, "relay_plan", lambda m: got.__setitem__("plan", m), LATCHED_QOS
    )
    client.wait_for(
        lambda: "plan" in got and got["plan"].plan_id == kept.plan_id,
        timeout_s=15.0,
        what="the latched relay_plan of the plan with a reserve",
    )
    assert got["plan"].max_speed_mps == 2.5


def test_time_budget_is_honoured(node_set, client):
    started = time.monotonic()
    response = call_plan(client, plan_request(time_budget_s=0.005), node_set)
    elapsed = time.monotonic() - started
    assert response.error_code in (Code.TIMEOUT, Code.SUCCESS), response.error_msg
    if response.error_code == Code.TIMEOUT:
        assert "budget" in response.error_msg
    assert response.planning_time_s < 1.0  # the budget stops planning, not the caller's wait
    assert elapsed < 20.0


def test_ten_concurrent_clients_each_get_their_own_correct_answer(node_set):
    # Ten UEs that all need the relays to fly (no direct BS link at 100 Mbit/s).
    ues = [(95.0, 95.0), (95.0, 60.0), (60.0, 95.0), (30.0, 95.0), (95.0, 30.0),
           (65.0, 65.0), (95.0, 75.0), (75.0, 95.0), (60.0, 60.0), (62.0, 95.0)]  # fmt: skip
    # the node's default take-off: the ring of 6 m and a 5 m separation
    planner = Planner(
        load_scene("paper_city"), load_radio_profile("paper"), PlannerSettings(**RING_TAKEOFF)
    )
    expected = [
        planner.plan(PlanRequest(bs=(5, 5, 0), ue=(x, y, 0), rate_bps=100e6, seed=1))
        for x, y in ues
    ]
    responses: list[PlanRelays.Response | BaseException | None] = [None] * len(ues)

    def one_client(i: int) -> None:
        c = RosClient(f"prfi_concurrent_{i}")
        try:
            req = plan_request(ue__x=ues[i][0], ue__y=ues[i][1])
            responses[i] = c.call(PlanRelays, "plan_relays", req, timeout_s=60.0)
        except BaseException as exc:
            responses[i] = exc
        finally:
            c.close()

    threads = [threading.Thread(target=one_client, args=(i,)) for i in range(len(ues))]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=90.0)
    assert not any(t.is_alive() for t in threads), "a client waited for ever"
    node_set.check_alive()
    for i, (response, want) in enumerate(zip(responses, expected, strict=True)):
        assert isinstance(response, PlanRelays.Response), (i, response)
        assert response.error_code == int(want.error_code), (i, response.error_msg)
        if want.ok:
            assert len(response.paths) == 2
            assert response.connection_time_s == pytest.approx(want.connection_time_s)
            finals = [p.poses[-1].pose.position for p in response.paths]
            got = np.array([[p.x, p.y, p.z] for p in finals])
            np.testing.assert_allclose(got, [t.positions[-1] for t in want.trajectories])
    assert all(w.ok and w.connection_time_s > 0 for w in expected)


def _set_parameters(client: RosClient, params: list[Parameter]):
    request = SetParameters.Request(parameters=[p.to_parameter_msg() for p in params])
    return client.call(SetParameters, "/planner_node/set_parameters", request, 20.0).results


def test_invalid_parameter_updates_are_rejected_with_a_reason(node_set, client):
    cases = [
        (Parameter("relays", value=0), "relays"),
        (Parameter("relays", value=7), "relays"),  # prfi supports 1 to 6
        (Parameter("planner", value="rrt"), "planner"),
        (Parameter("max_speed_mps", value=-2.0), "max_speed_mps"),
        (Parameter("speed_reserve_mps", value=2.5), "below max_speed_mps"),
        (Parameter("grid_spacing_m", value=[5.0, 0.0, 5.0]), "grid_spacing_m"),
        (Parameter("planning_channel", value="magic"), "planning_channel"),
        (Parameter("n_samples", value="many"), "type"),
    ]
    for param, words in cases:
        (result,) = _set_parameters(client, [param])
        assert not result.successful, param.name
        assert words in result.reason, (param.name, result.reason)
    (result,) = _set_parameters(client, [Parameter("neighbours", value=40)])
    assert result.successful, result.reason
    assert_good_plan(call_plan(client, plan_request(), node_set), node_set)
    # A grid far too coarse for the map is valid as a value but cannot be prepared.
    coarse = Parameter("grid_spacing_m", value=[1000.0, 1000.0, 1000.0])
    (result,) = _set_parameters(client, [coarse])
    assert result.successful, result.reason
    response = call_plan(client, plan_request(), node_set)
    assert response.error_code == Code.INVALID_CONFIG, response.error_msg
    assert "grid_spacing_m" in response.error_msg
    restore = [Parameter("neighbours", value=50), Parameter("grid_spacing_m", value=[0.0] * 3)]
    assert all(r.successful for r in _set_parameters(client, restore))
    assert_good_plan(call_plan(client, plan_request(), node_set), node_set)


def test_a_grid_too_fine_for_memory_is_refused_with_the_estimate_then_plans_again(node_set, client):
    # 2 cm spacing on the paper city: about 10^11 points; refused before any allocation.
    fine = Parameter("grid_spacing_m", value=[0.02, 0.02, 0.02])
    (result,) = _set_parameters(client, [fine])
    assert result.successful, result.reason
    response = call_plan(client, plan_request(), node_set)
    assert response.error_code == Code.INVALID_CONFIG, response.error_msg
    assert "grid_spacing" in response.error_msg and "need about" in response.error_msg
    assert "memory_limit_mb" in response.error_msg and "MemoryError" not in response.error_msg
    restore = Parameter("grid_spacing_m", value=[0.0] * 3)
    assert all(r.successful for r in _set_parameters(client, [restore]))
    assert_good_plan(call_plan(client, plan_request(), node_set), node_set)


def test_a_plan_that_overruns_its_budget_is_answered_in_time(node_set, client):
    # With C = 10000 one roadmap stage takes seconds, longer than the budget; the node
    # answers TIMEOUT after time_budget_s + timeout_grace_s (1 s) and drops the plan.
    (result,) = _set_parameters(client, [Parameter("n_samples", value=10_000)])
    assert result.successful, result.reason
    try:
        started = time.monotonic()
        response = call_plan(
            client, plan_request(min_ue_rate_bps=160e6, time_budget_s=0.2), node_set
        )
        elapsed = time.monotonic() - started
    finally:
        (result,) = _set_parameters(client, [Parameter("n_samples", value=500)])
        assert result.successful
    assert response.error_code == Code.TIMEOUT, response.error_msg
    assert "time_budget_s" in response.error_msg
    assert elapsed < 0.2 + 1.0 + 3.0  # budget + grace + generous slack for DDS and load
