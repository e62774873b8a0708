"""waypoint_bridge_node's telemetry: uav<k>/pose, uav<k>/fix and uav<k>/relay_state over DDS.

The bridge runs as its own process; the relays are simulated vehicles
(prfi_ros.mission.sim_vehicle, the stand-in for ArduCopter SITL, here at 4x speed) on
loopback UDP, flying the demo plan's missions uploaded and started through the bridge's
own services. A relay whose link goes down (the simulated radio falls silent) must be
reported lost while the other stays ok.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from ros_client import RosClient
from sensor_msgs.msg import NavSatFix
from std_srvs.srv import Trigger
from test_nodes_bridge import ORIGIN, _relay_plan

from prfi_interfaces.msg import MissionStatus, RelayState
from prfi_ros.mission import parse_origin, parse_plan
from prfi_ros.mission.sim_fleet import start_fleet
from prfi_ros.mission.sim_vehicle import SimConfig
from prfi_ros.mission.sitl import home_of
from prfi_ros.mission.testing import demo_plan
from prfi_ros.nodes.processes import NodeProcess, node_command
from prfi_ros.nodes.qos import LATCHED_QOS

LINK_TIMEOUT_S = 1.5


class Watcher:
    """A client that keeps every pose, the last fix and relay state of UAVs 1 and 2."""

    def __init__(self) -> None:
        self.client = RosClient("telemetry_test_client")
        self.poses: dict[int, list[tuple[float, np.ndarray, PoseStamped]]] = {1: [], 2: []}
        self.fix: dict[int, NavSatFix] = {}
        self.state: dict[int, RelayState] = {}
        self.states: dict[int, list[RelayState]] = {1: [], 2: []}
        self.status: dict[int, MissionStatus] = {}
        node = self.client.node
        for k in (1, 2):
            node.create_subscription(
                PoseStamped, f"uav{k}/pose", lambda m, k=k: self._pose(k, m), 10
            )
            node.create_subscription(
                NavSatFix, f"uav{k}/fix", lambda m, k=k: self.fix.__setitem__(k, m), 10
            )
            node.create_subscription(
                RelayState, f"uav{k}/relay_state", lambda m, k=k: self._state(k, m), LATCHED_QOS
            )
            node.create_subscription(
                MissionStatus,
                f"uav{k}/mission_status",
                lambda m: self.status.__setitem__(m.uav, m),
                LATCHED_QOS,
            )

    def _pose(self, k: int, msg: PoseStamped) -> None:
        p = msg.pose.position
        self.poses[k].append((time.monotonic(), np.array([p.x, p.y, p.z]), msg))

    def _state(self, k: int, msg: RelayState) -> None:
        self.state[k] = msg
        self.states[k].append(msg)

    def latest(self, k: int) -> np.ndarray:
        return self.poses[k][-1][1]

    def trigger(self, service: str, timeout_s: float = 90.0) -> Trigger.Response:
        return self.client.call(Trigger, service, Trigger.Request(), timeout_s=timeout_s)


def start_bridge(fleet, ros_env, tmp_path, **parameters) -> NodeProcess:
    """A bridge process connected to ``fleet`` (ArduPilot missions, 10 Hz telemetry, relay
    state at 4 Hz unless ``parameters`` say otherwise)."""
    values = {
        "origin": ORIGIN,
        "autopilot": "ardupilot",
        "connections": str(fleet.connections),
        "system_ids": str(fleet.system_ids),
        "telemetry_rate_hz": 10.0,
        "state_rate_hz": 4.0,
        **parameters,
    }
    return NodeProcess(
        "waypoint_bridge_node",
        node_command("prfi_ros.nodes.waypoint_bridge_node", values),
        env=ros_env,
        log_path=tmp_path / "bridge.log",
    ).start()


@pytest.fixture
def flying(ros_env, tmp_path):
    """Two simulated relays at the demo plan's take-off points, a bridge connected to them
    and a watching client."""
    plan = parse_plan(demo_plan())
    origin = parse_origin(ORIGIN)
    with start_fleet(2, homes=home_of(plan, origin), config=SimConfig(speedup=4.0)) as fleet:
        bridge = start_bridge(fleet, ros_env, tmp_path, link_timeout_s=LINK_TIMEOUT_S)
        watcher = Watcher()
        try:
            yield fleet, bridge, watcher, origin
        finally:
            watcher.client.close()
            bridge.stop()


def test_telemetry_follows_the_relays_through_upload_start_and_a_lost_link(flying):
    fleet, bridge, watcher, origin = flying
    c = watcher.client
    c.wait_for(
        lambda: all(
            k in watcher.state and watcher.state[k].link_state == RelayState.LINK_OK
            and watcher.state[k].position_valid and watcher.poses[k] and k in watcher.fix
            for k in (1, 2)
        ),
        30.0,
        "both relays' link ok with positions and fixes",
    )  # fmt: skip
    for k, vehicle in enumerate(fleet.vehicles, start=1):
        state = watcher.state[k]
        assert (state.uav, state.system_id, state.autopilot) == (k, k, 3)
        assert state.mode == "STABILIZE" and not state.armed
        assert 0 <= state.heartbeat_age_s < LINK_TIMEOUT_S
        # On the ground at its take-off point: the plan's start (5, 5, 0) in the map frame.
        assert np.allclose(watcher.latest(k), vehicle.position_enu(origin), atol=0.05)
        assert np.allclose(watcher.latest(k), [5.0, 5.0, 0.0], atol=0.05)
        pose = watcher.poses[k][-1][2]
        assert pose.header.frame_id == "map"
        fix = watcher.fix[k]
        lat, lon, _ = vehicle.geodetic()
        assert math.isclose(fix.latitude, lat, abs_tol=1e-7)
        assert math.isclose(fix.longitude, lon, abs_tol=1e-7)
        assert math.isclose(fix.altitude, vehicle.home.alt_m, abs_tol=0.01)

    # Upload through the bridge; telemetry keeps flowing on the same connections.
    watcher.client.node.create_publisher(type(_relay_plan()), "relay_plan", LATCHED_QOS).publish(
        _relay_plan(plan_id=3)
    )
    c.wait_for(
        lambda: all(k in watcher.status and watcher.status[k].plan_id == 3 for k in (1, 2)),
        20.0,
        "missions built",
    )
    upload = watcher.trigger("upload_missions")
    assert upload.success, upload.message
    assert all(watcher.state[k].link_state == RelayState.LINK_OK for k in (1, 2))

    # Start: the service holds both links for the whole start (arming, take-off, hold,
    # release); the poses must keep coming meanwhile and show the climb.
    asked = time.monotonic()
    start = watcher.trigger("start_missions")
    answered = time.monotonic()
    assert start.success, start.message
    during = [xyz for t, xyz, _ in watcher.poses[2] if asked < t < answered]
    assert len(during) > 10 and max(xyz[2] for xyz in during) > 4.0
    c.wait_for(
        lambda: all(watcher.state[k].armed and watcher.state[k].mode == "AUTO" for k in (1, 2)),
        5.0,
        "armed in AUTO",
    )
    # The flight: mission progress and the poses follow each vehicle.
    c.wait_for(
        lambda: all(watcher.state[k].last_reached >= 4 for k in (1, 2)), 30.0, "waypoints reached"
    )
    for k, vehicle in enumerate(fleet.vehicles, start=1):
        state = watcher.state[k]
        assert state.mission_total == len(vehicle.mission) - 1  # ArduPilot: without home
        assert state.mission_current > 3
        assert 0.0 < state.battery_remaining <= 1.0
    # At the end each relay holds its final position: the pose is where the vehicle is.
    for k, vehicle in enumerate(fleet.vehicles, start=1):
        final = len(vehicle.mission) - 1
        c.wait_for(
            lambda k=k, v=vehicle, final=final: (
                watcher.state[k].mission_current == final
                and np.linalg.norm(v.flight.body.velocity) < 0.01
                and watcher.poses[k][-1][0] > time.monotonic() - 0.3
            ),
            30.0,
            f"UAV {k} holding its final position",
        )
        settled = time.monotonic() + 0.5  # poses sent after it stopped
        c.wait_for(lambda settled=settled: time.monotonic() > settled, 2.0, "settling")
        gap = np.linalg.norm(watcher.latest(k) - vehicle.position_enu(origin))
        assert gap < 0.05, f"UAV {k}: pose {gap:.2f} m from the vehicle"
        assert np.linalg.norm(watcher.state[k].velocity.x) < 0.1
    moved = np.linalg.norm(watcher.latest(2) - watcher.poses[2][0][1])
    assert moved > 50.0  # UAV 2 flies from (5, 5) to (58, 42)

    # UAV 2's radio falls silent: lost within the timeout (plus a state period), UAV 1 ok.
    silenced = time.monotonic()
    fleet.vehicles[1].link_down()
    c.wait_for(
        lambda: watcher.state[2].link_state == RelayState.LINK_LOST, LINK_TIMEOUT_S + 3.0, "lost"
    )
    took = time.monotonic() - silenced
    # The last heartbeat came up to 1 s before the silence.
    assert LINK_TIMEOUT_S - 1.1 < took < LINK_TIMEOUT_S + 2.5
    lost = watcher.state[2]
    assert lost.heartbeat_age_s > LINK_TIMEOUT_S and "no heartbeat" in lost.link_message
    assert watcher.state[1].link_state == RelayState.LINK_OK
    fleet.vehicles[1].link_down(False)
    c.wait_for(lambda: watcher.state[2].link_state == RelayState.LINK_OK, 5.0, "back")
    assert bridge.alive()


def test_a_connection_that_cannot_open_is_reported_and_retried(ros_env, tmp_path):
    """A serial port that does not exist: relay_state says why, and the node stays up."""
    bridge = NodeProcess(
        "waypoint_bridge_node",
        node_command(
            "prfi_ros.nodes.waypoint_bridge_node",
            {"origin": ORIGIN, "connections": "['serial:/dev/prfi-no-such-tty:57600', '']"},
        ),
        env=ros_env,
        log_path=tmp_path / "bridge.log",
    ).start()
    watcher = Watcher()
    try:
        watcher.client.wait_for(
            lambda: 1 in watcher.state and "cannot open" in watcher.state[1].link_message,
            20.0,
            "the reason in relay_state",
        )
        state = watcher.state[1]
        assert state.link_state == RelayState.LINK_NONE and state.heartbeat_age_s == -1.0
        assert not state.position_valid
        assert 2 not in watcher.state  # UAV 2 has no connection: no telemetry
        assert bridge.alive()
    finally:
        watcher.client.close()
        bridge.stop()


def test_telemetry_off_publishes_nothing_and_uploads_still_work(ros_env, tmp_path):
    """``telemetry:=false``: no telemetry topics; the connection opens at the upload."""
    plan = parse_plan(demo_plan())
    origin = parse_origin(ORIGIN)
    with start_fleet(2, homes=home_of(plan, origin)) as fleet:
        bridge = NodeProcess(
            "waypoint_bridge_node",
            node_command(
                "prfi_ros.nodes.waypoint_bridge_node",
                {
                    "origin": ORIGIN,
                    "autopilot": "ardupilot",
                    "connections": str(fleet.connections),
                    "system_ids": str(fleet.system_ids),
                    "telemetry": False,
                },
            ),
            env=ros_env,
            log_path=tmp_path / "bridge.log",
        ).start()
        watcher = Watcher()
        try:
            watcher.client.node.create_publisher(
                type(_relay_plan()), "relay_plan", LATCHED_QOS
            ).publish(_relay_plan(plan_id=5))
            watcher.client.wait_for(
                lambda: all(k in watcher.status and watcher.status[k].plan_id == 5 for k in (1, 2)),
                20.0,
                "missions built",
            )
            upload = watcher.trigger("upload_missions")
            assert upload.success, upload.message
            assert all(len(v.mission) > 0 for v in fleet.vehicles)
            assert not watcher.state and not watcher.poses[1] and not watcher.fix
            assert bridge.alive()
        finally:
            watcher.client.close()
            bridge.stop()
