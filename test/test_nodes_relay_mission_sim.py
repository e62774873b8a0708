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


def test_the_mission_flies_the_fleet_and_goes_on_without_a_lost_relay(ros_env, tmp_path, fleet):
    origin, vehicles = fleet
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

            # UAV 2 (next to the UE) falls silent: the mission replans with UAV 1 alone,
            # from where it is.
            vehicles.vehicles[1].link_down(True)
            alone = call.wait_feedback(
                lambda f: f.replans == 1 and f.phase != Feedback.PHASE_REPLANNING,
                60.0,
                "a replan without UAV 2",
            )
            assert any("UAV 2 lost" in f.message for f in call.feedback)
            assert len(alone.relay_positions) == 1
            call.cancel()
            status, result = call.result(timeout_s=30.0)
            assert status == GoalStatus.STATUS_CANCELED, result.error_msg
            assert len(result.plan.paths) == 1
            assert vehicles.vehicles[0].mode == "LOITER"  # the relay left holds
    finally:
        client.close()
