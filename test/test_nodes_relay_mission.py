"""The RelayMission action through the real node set over DDS: goal, feedback, result,
cancel, preemption and bad goals.

channel_map_node (paper city), planner_node, waypoint_bridge_node and relay_mission_node run
as separate processes. The autopilots are ScriptedPeer stand-ins over loopback UDP: real
mission-protocol transfers, arming and MISSION_START answered, a hold reported after the
take-off; they do not move (no relay positions are reported, so the mission's feedback
carries the plan's positions, ``positions_reported`` false).
"""

from __future__ import annotations

import math

import pytest
from action_msgs.msg import GoalStatus
from geometry_msgs.msg import PointStamped
from ros_client import RosClient
from std_srvs.srv import Trigger

from prfi_interfaces.action import RelayMission
from prfi_interfaces.srv import SetAbsorption
from prfi_ros.mission.items import MAV_CMD_COMPONENT_ARM_DISARM, MAV_CMD_MISSION_START
from prfi_ros.mission.testing import PX4_PARAMS, PeerScript, ScriptedPeer
from prfi_ros.nodes.node_set import NodeSet, relay_mission_nodes

Goal = RelayMission.Goal
Result = RelayMission.Result
Feedback = RelayMission.Feedback


@pytest.fixture(scope="module")
def peers():
    made = [
        ScriptedPeer(PeerScript(autopilot=12, params=dict(PX4_PARAMS)), system_id=k) for k in (1, 2)
    ]
    yield made
    for peer in made:
        peer.close()


def _node_set(ros_env, log_dir, peers) -> NodeSet:
    bridge = {
        "connections": f"['{peers[0].connection}', '{peers[1].connection}']",
        "system_ids": "[1, 2]",
    }
    return NodeSet(
        relay_mission_nodes(
            bridge_parameters=bridge, mission_parameters={"feedback_period_s": 0.1}
        ),
        env=ros_env,
        log_dir=log_dir,
    )


@pytest.fixture(scope="module")
def node_set(ros_env, tmp_path_factory, peers):
    nodes = _node_set(ros_env, tmp_path_factory.mktemp("nodes"), peers).start()
    yield nodes
    died = nodes.dead()
    codes = nodes.stop()
    assert not died, f"nodes died during the tests: {died}"
    assert all(code == 0 for code in codes.values()), codes


@pytest.fixture
def client():
    c = RosClient("relay_mission_test")
    yield c
    c.close()


def goal(**fields: object) -> Goal:
    """A goal on the paper city: BS (5, 5, 0), UE (95, 95, 0), 100 Mbit/s."""
    g = Goal()
    g.bs.x, g.bs.y = 5.0, 5.0
    g.ue.x, g.ue.y = 95.0, 95.0
    g.min_ue_rate_bps = 100e6
    for name, value in fields.items():
        target, _, attr = name.partition("__")
        if attr:
            setattr(getattr(g, target), attr, value)
        else:
            setattr(g, name, value)
    return g


def phases(call) -> list[str]:
    """The phases the feedback went through, each once, in order."""
    seen: list[str] = []
    for f in call.feedback:
        if not seen or seen[-1] != f.phase_name:
            seen.append(f.phase_name)
    return seen


def serving_plan_tc(call) -> float:
    """The predicted T_c the feedback gave when the UE was first served (the first plan's)."""
    return next(f for f in call.feedback if f.phase == Feedback.PHASE_SERVING).connection_time_s


def waiting(call, client: RosClient) -> Feedback:
    return call.wait_feedback(
        lambda f: f.phase == Feedback.PHASE_WAITING_TO_START, 60.0, "waiting_to_start"
    )


def test_a_goal_that_is_served_succeeds_with_the_achieved_connection_time(
    ros_env, tmp_path, client
):
    """Its own relays and node set, before the module's node set starts (one action
    server on the domain at a time)."""
    peers = [
        ScriptedPeer(PeerScript(autopilot=12, params=dict(PX4_PARAMS)), system_id=k) for k in (1, 2)
    ]
    try:
        with _node_set(ros_env, tmp_path, peers) as nodes:
            call = client.send_goal(
                RelayMission,
                "relay_mission",
                goal(start=True, max_speed_mps=10.0, ue__x=95.0, ue__y=60.0),
            )
            status, result = call.result(timeout_s=90.0)
            assert status == GoalStatus.STATUS_SUCCEEDED, result.error_msg
            assert result.error_code == Result.SUCCESS
            assert phases(call) == [
                "planning",
                "uploading",
                "waiting_to_start",
                "flying",
                "serving",
            ]
            planned = result.plan.connection_time_s
            assert abs(result.connection_time_s - planned) < 0.5, (
                result.connection_time_s,
                planned,
            )
            assert not any(p.modes for p in peers)  # not stopped: it serves on
            nodes.check_alive()
            # A failure after the success is answered too: the outcome was logged from one
            # call site at either severity, which rclpy refuses ("Logger severity cannot be
            # changed between calls") and the action callback raised instead of answering.
            bad = client.send_goal(RelayMission, "relay_mission", goal(min_ue_rate_bps=-5e6))
            status, result = bad.result()
            assert status == GoalStatus.STATUS_ABORTED
            assert result.error_code == Result.INVALID_ARGUMENT, result.error_msg
            assert "min_ue_rate_bps" in result.error_msg
            nodes.check_alive()
    finally:
        for peer in peers:
            peer.close()


def test_a_goal_plans_uploads_and_waits_for_the_operator_until_cancelled(node_set, client, peers):
    call = client.send_goal(RelayMission, "relay_mission", goal())
    fb = waiting(call, client)
    assert phases(call)[:3] == ["planning", "uploading", "waiting_to_start"]
    assert fb.plan_id > 0
    assert len(fb.relay_positions) == 2 and not fb.positions_reported
    # Before the start the relays are at their take-off points: planner_node's default
    # ring around the BS (6 m apart).
    assert all(math.hypot(p.x - 5.0, p.y - 5.0) < 10.0 for p in fb.relay_positions)
    a, b = fb.relay_positions
    assert math.hypot(a.x - b.x, a.y - b.y) >= 6.0 - 1e-6
    assert math.isfinite(fb.connection_time_s) and fb.connection_time_s > 0
    assert fb.elapsed_s == 0.0
    # The missions are on the autopilots, as many items as the feedback says; nothing armed.
    assert [len(p.stored) for p in peers] == list(fb.mission_count)
    assert all(n > 3 for n in fb.mission_count)
    assert not any(p.armed for p in peers)
    assert not any(
        c[1] in (MAV_CMD_COMPONENT_ARM_DISARM, MAV_CMD_MISSION_START)
        for p in peers
        for c in p.commands
    )

    cancel = call.cancel()
    assert len(cancel.goals_canceling) == 1
    status, result = call.result()
    assert status == GoalStatus.STATUS_CANCELED
    assert result.error_code == Result.CANCELED, result.error_msg
    assert "before the start" in result.error_msg
    assert result.plan.plan_id == fb.plan_id and len(result.plan.paths) == 2
    assert math.isinf(result.connection_time_s)
    assert not any(p.armed for p in peers)
    node_set.check_alive()


def test_a_ring_goal_takes_the_next_seed_when_its_plan_loses_a_ue_walking_off(
    node_set, client, peers
):
    """Seed 1's plan for a 20 m ring around (95, 95) first serves the UE through a building
    while the relays still fly, and a UE walking south at once loses it (about 2 s): the
    mission asks planner_node for the next seed's plan, which keeps it, and uploads that."""
    plans = {}
    for seed in (1, 2):
        call = client.send_goal(RelayMission, "relay_mission", goal(serve_radius_m=20.0, seed=seed))
        waiting(call, client)
        uploading = [f.message for f in call.feedback if f.phase == Feedback.PHASE_UPLOADING]
        call.cancel()
        status, result = call.result()
        assert status == GoalStatus.STATUS_CANCELED, result.error_msg
        plans[seed] = (result.plan, uploading)
    (plan_1, uploading_1), (plan_2, uploading_2) = plans[1], plans[2]
    assert any("walking off" in m for m in uploading_1), uploading_1
    assert not any("walking off" in m for m in uploading_2), uploading_2  # it kept at once
    # The seed-1 goal flies seed 2's plan: the same paths, the same T_c.
    assert plan_1.connection_time_s == plan_2.connection_time_s
    assert [
        [(p.pose.position.x, p.pose.position.y) for p in path.poses] for path in plan_1.paths
    ] == [[(p.pose.position.x, p.pose.position.y) for p in path.poses] for path in plan_2.paths]
    node_set.check_alive()


def test_a_new_goal_preempts_the_running_one(node_set, client, peers):
    first = client.send_goal(RelayMission, "relay_mission", goal())
    first_fb = waiting(first, client)
    second = client.send_goal(RelayMission, "relay_mission", goal(ue__x=90.0, ue__y=60.0))
    status, result = first.result()
    assert status == GoalStatus.STATUS_ABORTED
    assert result.error_code == Result.PREEMPTED, result.error_msg
    second_fb = waiting(second, client)
    assert second_fb.plan_id > first_fb.plan_id
    # The autopilots hold the second plan's missions.
    assert [len(p.stored) for p in peers] == list(second_fb.mission_count)
    second.cancel()
    status, result = second.result()
    assert status == GoalStatus.STATUS_CANCELED and result.plan.plan_id == second_fb.plan_id
    assert result.plan.ue.x == 90.0 and result.plan.ue.y == 60.0


@pytest.mark.parametrize(
    ("fields", "code", "named"),
    [
        ({"ue__x": 15.0, "ue__y": 15.0}, Result.INSIDE_OBSTACLE, "ue"),
        ({"num_relays": 7}, Result.UNSUPPORTED_RELAY_COUNT, "num_relays"),
        ({"min_ue_rate_bps": -5e6}, Result.INVALID_ARGUMENT, "min_ue_rate_bps"),
        ({"planner": "rrt"}, Result.UNKNOWN_PLANNER, "planner"),
        ({"bs__x": math.nan}, Result.NON_FINITE_INPUT, "bs"),
        ({"max_speed_mps": 3}, Result.INVALID_ARGUMENT, "max_speed_mps"),  # an int: subnormal
        ({"replan_on": "sideways"}, Result.INVALID_ARGUMENT, "replan_on"),
        ({"lookahead_s": -1.0}, Result.INVALID_ARGUMENT, "lookahead_s"),
        ({"serve_radius_m": math.inf}, Result.INVALID_ARGUMENT, "serve_radius_m"),
    ],
)
def test_bad_goals_are_answered_with_the_planner_codes_and_the_nodes_live(
    node_set, client, peers, fields, code, named
):
    stored = [p.stored for p in peers]
    call = client.send_goal(RelayMission, "relay_mission", goal(**fields))
    status, result = call.result()
    assert status == GoalStatus.STATUS_ABORTED
    assert result.error_code == code, result.error_msg
    assert named in result.error_msg
    assert [p.stored for p in peers] == stored  # nothing uploaded
    node_set.check_alive()


def test_a_started_goal_flies_serves_and_holds_when_cancelled(node_set, client, peers):
    """Last on this node set: afterwards the relays count as airborne."""
    call = client.send_goal(
        RelayMission,
        "relay_mission",
        goal(
            start=True,
            keep_serving=True,
            max_speed_mps=10.0,
            ue__x=95.0,
            ue__y=60.0,
            replan_on="distance",
        ),
    )
    serving = call.wait_feedback(lambda f: f.phase == Feedback.PHASE_SERVING, 90.0, "serving")
    assert serving.ue_rate_bps >= 100e6
    assert phases(call)[:5] == ["planning", "uploading", "waiting_to_start", "flying", "serving"]
    # The start went through the bridge: armed, MISSION_START, released from the hold.
    for peer in peers:
        assert peer.armed
        assert any(c[1] == MAV_CMD_MISSION_START for c in peer.commands)
        assert peer.set_current
    flying = [f for f in call.feedback if f.phase == Feedback.PHASE_FLYING]
    assert flying and min(f.ue_rate_bps for f in flying) < 100e6  # not served at once
    assert all(f.elapsed_s >= 0 and not f.positions_reported for f in flying)

    # The UE walks 8 m (more than replan_distance_m 5): the mission replans from where the
    # relays are and switches both to the new missions in flight.
    stored = [p.stored for p in peers]
    switches = [len(p.set_current) for p in peers]
    ue_pub = client.node.create_publisher(PointStamped, "ue/position", 10)
    moved = PointStamped()
    moved.header.frame_id = "map"
    moved.point.x, moved.point.y = 95.0, 52.0
    replanned = None
    for _ in range(40):  # until relay_mission_node's subscription has matched
        ue_pub.publish(moved)
        try:
            replanned = call.wait_feedback(
                lambda f: f.replans == 1 and f.phase == Feedback.PHASE_FLYING, 0.25, "replan"
            )
            break
        except TimeoutError:
            continue
    assert replanned is not None, [f.message for f in call.feedback[-5:]]
    assert "replanning" in phases(call) and replanned.plan_id > serving.plan_id
    assert "switched" in replanned.message
    assert all(p.stored != before for p, before in zip(peers, stored, strict=True))
    new_switch = [p.set_current[n] for p, n in zip(peers, switches, strict=True)]
    assert abs(new_switch[0][0] - new_switch[1][0]) < 0.1  # one moment for both

    # A new channel-map revision (building b11 collapses) makes it replan once more.
    collapse = SetAbsorption.Request(absorption_db_per_m=0.0, obstacle=False)
    collapse.region.min.x, collapse.region.min.y = 40.0, 40.0
    collapse.region.max.x, collapse.region.max.y, collapse.region.max.z = 50.0, 50.0, 40.0
    changed = client.call(SetAbsorption, "set_absorption", collapse)
    assert changed.voxels_changed > 0, changed.error_msg
    again = call.wait_feedback(
        lambda f: f.replans == 2 and f.phase == Feedback.PHASE_FLYING, 30.0, "map replan"
    )
    assert any("channel map revision" in f.message for f in call.feedback)
    assert again.plan_id > replanned.plan_id

    call.cancel()
    status, result = call.result()
    assert status == GoalStatus.STATUS_CANCELED
    assert result.error_code == Result.CANCELED, result.error_msg
    # In flight a cancel makes every relay hold position: PX4 AUTO.LOITER (4, 3).
    for peer in peers:
        assert peer.modes and peer.modes[-1][1:] == (4.0, 3.0), peer.modes
    assert "hold accepted" in result.error_msg
    assert result.replans == 2 and result.plan.plan_id == again.plan_id
    assert result.plan.ue.y == 52.0
    # Achieved T_c on the plan's positions: the first plan's own T_c, within the ticks.
    assert abs(result.connection_time_s - serving_plan_tc(call)) < 0.5
    node_set.check_alive()

    # The bridge's in-flight switch: the latest missions again, verified, every relay sent
    # to the item after its hold at one moment.
    before = [len(p.set_current) for p in peers]
    switched = client.call(Trigger, "switch_missions", Trigger.Request(), timeout_s=60.0)
    assert switched.success, switched.message
    sent = [p.set_current[before[i]] for i, p in enumerate(peers)]
    assert all(seq == sent[0][1] for _, seq in sent)
    assert abs(sent[0][0] - sent[1][0]) < 0.1  # both demo missions start without delay
