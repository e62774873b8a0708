"""The RelayMission action flying a simulated relay fleet: reported positions, a lost relay.

The node set (paper city: map, planner, bridge, relay_mission_node) runs as processes; the
relays are simulated vehicles (prfi_ros.mission.sim_fleet, ArduCopter flavour) in this
process behind real MAVLink endpoints on loopback UDP: a stand-in for SITL, which is not
installed everywhere. The bridge's telemetry (uav<k>/pose, uav<k>/relay_state) comes from
them, so the mission's feedback carries the flown positions.
"""

from __future__ import annotations

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from ros_client import RosClient

from prfi_interfaces.action import RelayMission
from prfi_ros.geodetic import GeoPoint, enu_to_geodetic
from prfi_ros.mission.sim_fleet import start_fleet
from prfi_ros.mission.sim_vehicle import SimConfig
from prfi_ros.nodes.node_set import NodeSet, relay_mission_nodes

ORIGIN = "47.397742,8.545594,488.0"
Feedback = RelayMission.Feedback
Result = RelayMission.Result


@pytest.fixture
def fleet():
    origin = GeoPoint(*(float(v) for v in ORIGIN.split(",")))
    lat, lon, _ = enu_to_geodetic(5.0, 5.0, 0.0, origin)
    home = (float(lat), float(lon), origin.alt_m)
    with start_fleet(2, homes=[home, home], config=SimConfig(speedup=2.0)) as made:
        yield origin, made


@pytest.mark.parametrize("lost", [2, 1])
def test_the_mission_flies_the_fleet_and_goes_on_without_a_lost_relay(
    ros_env, tmp_path, fleet, lost
):
    """UAV 2 (next to the UE) or UAV 1 (next to the BS) falls silent: the other one goes on
    alone as the plan's UAV 1, from where it is."""
    origin, vehicles = fleet
    left = 3 - lost
    bridge = {
        "origin": ORIGIN,
        "autopilot": "ardupilot",
        "connections": "[" + ", ".join(f"'{c}'" for c in vehicles.connections) + "]",
        "system_ids": "[1, 2]",
        "link_timeout_s": 1.5,
    }
    client = RosClient("relay_mission_sim_test")
    try:
        with NodeSet(relay_mission_nodes(bridge_parameters=bridge), env=ros_env, log_dir=tmp_path):
            goal = RelayMission.Goal()
            goal.bs.x, goal.bs.y = 5.0, 5.0
            goal.ue.x, goal.ue.y = 95.0, 60.0
            goal.min_ue_rate_bps = 100e6
            goal.start, goal.keep_serving = True, True
            call = client.send_goal(RelayMission, "relay_mission", goal, timeout_s=30.0)
            serving = call.wait_feedback(
                lambda f: f.phase == Feedback.PHASE_SERVING, 120.0, "serving"
            )
            # Served on the flown positions, which the feedback reports (telemetry).
            assert serving.positions_reported
            flown = np.stack([v.position_enu(origin) for v in vehicles.vehicles])
            reported = np.array([(p.x, p.y, p.z) for p in serving.relay_positions])
            assert np.all(np.linalg.norm(flown - reported, axis=1) < 3.0), (flown, reported)
            assert all(c > 0 for c in serving.mission_current)

            vehicles.vehicles[lost - 1].link_down(True)
            before = vehicles.vehicles[left - 1].position_enu(origin)
            alone = call.wait_feedback(
                lambda f: f.replans == 1 and f.phase != Feedback.PHASE_REPLANNING,
                60.0,
                f"a replan without UAV {lost}",
            )
            assert any(f"UAV {lost} lost" in f.message for f in call.feedback)
            assert len(alone.relay_positions) == 1
            # The feedback follows the vehicle that is left (its telemetry).
            here = np.array([(p.x, p.y, p.z) for p in alone.relay_positions])[0]
            assert np.linalg.norm(here - before) < 10.0, (here, before)
            call.cancel()
            status, result = call.result(timeout_s=30.0)
            assert status == GoalStatus.STATUS_CANCELED, result.error_msg
            assert len(result.plan.paths) == 1 and list(result.plan.vehicles) == [left]
            # The relay left flew the new plan from where it was, and holds.
            first = result.plan.paths[0].poses[0].pose.position
            assert np.linalg.norm(np.array([first.x, first.y, first.z]) - before) < 10.0
            assert vehicles.vehicles[left - 1].mode == "LOITER", vehicles.vehicles[left - 1].mode
    finally:
        client.close()


def _walk(
    client: RosClient,
    pub,
    start: tuple[float, float],
    velocity: tuple[float, float],
    seconds: float,
) -> tuple[float, float]:
    """Publish the UE walking from ``start`` at ``velocity`` (m/s) for ``seconds``, every 0.2 s."""
    import time

    from geometry_msgs.msg import PointStamped

    t0 = time.monotonic()
    x, y = start
    while (t := time.monotonic() - t0) <= seconds:
        x, y = start[0] + velocity[0] * t, start[1] + velocity[1] * t
        msg = PointStamped()
        msg.header.frame_id = "map"
        msg.point.x, msg.point.y = x, y
        pub.publish(msg)
        client.executor.spin_once(timeout_sec=0.2)
    return x, y


def test_a_walking_ue_keeps_the_relays_while_served_then_gets_a_plan_for_its_walk(
    ros_env, tmp_path, fleet
):
    """replan_on rate: no replan while the destination serves the UE's predicted walk; a
    replan, for the walk ahead (ue_stretch), once it will not."""
    from geometry_msgs.msg import PointStamped

    from prfi_ros.live import RatePredictor
    from prfi_ros.planning import load_radio_profile, load_scene

    _, vehicles = fleet
    bridge = {
        "origin": ORIGIN,
        "autopilot": "ardupilot",
        "connections": "[" + ", ".join(f"'{c}'" for c in vehicles.connections) + "]",
        "system_ids": "[1, 2]",
    }
    predictor = RatePredictor(load_scene("paper_city"), load_radio_profile("paper"))
    client = RosClient("relay_mission_walk_test")
    try:
        with NodeSet(relay_mission_nodes(bridge_parameters=bridge), env=ros_env, log_dir=tmp_path):
            pub = client.node.create_publisher(PointStamped, "ue/position", 10)
            goal = RelayMission.Goal()
            goal.bs.x, goal.bs.y = 5.0, 5.0
            goal.ue.x, goal.ue.y = 95.0, 60.0
            goal.min_ue_rate_bps = 100e6
            goal.start, goal.keep_serving = True, True
            goal.replan_on, goal.lookahead_s, goal.plan_ahead_s = "rate", 4.0, 20.0
            call = client.send_goal(RelayMission, "relay_mission", goal, timeout_s=30.0)
            serving = call.wait_feedback(
                lambda f: f.phase == Feedback.PHASE_SERVING, 120.0, "serving"
            )
            first = call.feedback[-1].plan_id
            # The first plan's destination serves the east street north of the UE for a
            # few metres (y < ~72 m): walking 3 m north it is predicted to serve on.
            x, y = _walk(client, pub, (95.0, 60.0), (0.0, 1.5), 2.0)
            assert call.feedback[-1].replans == 0, [f.message for f in call.feedback[-3:]]
            assert call.feedback[-1].plan_id == first
            # Walking on, the walk ahead leaves what it serves: a replan for the walk.
            x, y = _walk(client, pub, (x, y), (0.0, 1.5), 8.0)
            replanned = call.wait_feedback(
                lambda f: f.replans >= 1 and f.phase != Feedback.PHASE_REPLANNING,
                30.0,
                "a replan for the walk",
            )
            reasons = [f.message for f in call.feedback if f.phase == Feedback.PHASE_REPLANNING]
            assert reasons and "destination gives the UE" in reasons[0], reasons
            assert replanned.plan_id > first
            call.cancel()
            status, result = call.result(timeout_s=30.0)
            assert status == GoalStatus.STATUS_CANCELED, result.error_msg
            # The new destination serves the UE where it was replanned for and 6 m on.
            dest = np.array(
                [
                    [
                        p.poses[-1].pose.position.x,
                        p.poses[-1].pose.position.y,
                        p.poses[-1].pose.position.z,
                    ]
                    for p in result.plan.paths
                ]
            )
            ue_y = result.plan.ue.y
            for ahead in (0.0, 6.0):
                rate = predictor.ue_rate((5.0, 5.0, 0.0), dest, (95.0, ue_y + ahead, 0.0), 1e3)
                assert rate >= 100e6, (ahead, rate, dest)
            assert serving.ue_rate_bps >= 100e6
    finally:
        client.close()
