"""waypoint_bridge_node as a process: relay plans in over DDS, missions out over MAVLink.

The autopilots are real mission-protocol peers: MAVSDK's MissionRawServer, one fresh
instance per UAV and test, over loopback UDP. The relay plan is published by the test
(latched, as planner_node does), so this test needs no planner.
"""

from __future__ import annotations

import math
import socket
import threading
import time
from pathlib import Path

import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path as PathMsg
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_client import RosClient
from std_srvs.srv import Trigger

from prfi_interfaces.msg import GeoPoint as GeoPointMsg
from prfi_interfaces.msg import MissionStatus, RelayPlan
from prfi_interfaces.srv import ExportMissions
from prfi_ros.mission import build_missions, parse_origin, parse_plan, read_qgc_waypoints
from prfi_ros.mission.testing import MavsdkMissionPeer, PeerScript, ScriptedPeer, demo_plan
from prfi_ros.nodes.plan_messages import stamp_plus
from prfi_ros.nodes.processes import NodeProcess, node_command
from prfi_ros.nodes.qos import LATCHED_QOS

ORIGIN = "47.397742,8.545594,488.0"


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _relay_plan(plan_id: int = 7, plan: dict | None = None) -> RelayPlan:
    """The hand-made two-relay demo plan (or ``plan``, a PLAN.json object) as planner_node
    would publish it."""
    doc = parse_plan(plan if plan is not None else demo_plan())
    epoch = Time(sec=1000, nanosec=0)
    msg = RelayPlan()
    msg.header.frame_id = "map"
    msg.header.stamp = epoch
    msg.plan_id = plan_id
    msg.planner = "prfi"
    for traj in doc.trajectories:
        path = PathMsg()
        path.header.frame_id = "map"
        path.header.stamp = epoch
        for t, (x, y, z) in zip(traj.t, traj.xyz, strict=True):
            pose = PoseStamped()
            pose.header.frame_id = "map"
            pose.header.stamp = stamp_plus(epoch, float(t))
            pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = x, y, z
            pose.pose.orientation.w = 1.0
            path.poses.append(pose)
        msg.paths.append(path)
    return msg


class BridgeHarness:
    """A bridge process, a client that publishes plans and watches mission status."""

    def __init__(self, ros_env, tmp_path, parameters):
        self.node = NodeProcess(
            "waypoint_bridge_node",
            node_command("prfi_ros.nodes.waypoint_bridge_node", parameters),
            env=ros_env,
            log_path=tmp_path / "bridge.log",
        ).start()
        self.client = RosClient("bridge_test_client")
        self.status: dict[int, MissionStatus] = {}
        for k in (1, 2):
            self.client.node.create_subscription(
                MissionStatus,
                f"uav{k}/mission_status",
                lambda msg: self.status.__setitem__(msg.uav, msg),
                LATCHED_QOS,
            )
        self.plan_pub = self.client.node.create_publisher(RelayPlan, "relay_plan", LATCHED_QOS)

    def publish_plan(self, plan: RelayPlan) -> None:
        self.plan_pub.publish(plan)
        self.client.wait_for(
            lambda: all(
                k in self.status
                and self.status[k].plan_id == plan.plan_id
                and self.status[k].state != MissionStatus.STATE_IDLE
                for k in (1, 2)
            ),
            timeout_s=20.0,
            what=f"missions built from plan {plan.plan_id}",
        )

    def trigger(self, service: str, timeout_s: float = 60.0) -> Trigger.Response:
        return self.client.call(Trigger, service, Trigger.Request(), timeout_s=timeout_s)

    def close(self) -> None:
        self.client.close()
        self.node.stop()


@pytest.fixture
def peers():
    ports = [_free_udp_port(), _free_udp_port()]
    made = [MavsdkMissionPeer(("127.0.0.1", port), system_id=k) for k, port in enumerate(ports, 1)]
    yield ports, made
    for peer in made:
        peer.close()


def test_bridge_builds_exports_uploads_and_guards_start(ros_env, tmp_path, peers):
    ports, mavsdk_peers = peers
    bridge = BridgeHarness(
        ros_env,
        tmp_path,
        {
            "origin": ORIGIN,
            "autopilot": "px4",
            "connections": f"['udpin:127.0.0.1:{ports[0]}', 'udpin:127.0.0.1:{ports[1]}']",
            "system_ids": "[1, 2]",
        },
    )
    try:
        plan = _relay_plan()
        bridge.publish_plan(plan)
        assert all(bridge.status[k].state == MissionStatus.STATE_READY for k in (1, 2))
        expected = build_missions(parse_plan(demo_plan()), parse_origin(ORIGIN), "px4")
        assert [bridge.status[k].item_count for k in (1, 2)] == [m.count for m in expected]

        # Starting before any upload is refused, and says why.
        refused = bridge.trigger("start_missions")
        assert not refused.success
        assert "upload_missions first" in refused.message

        # Export: files a person or QGroundControl loads, with the bridge's missions.
        request = ExportMissions.Request(directory=str(tmp_path / "missions"))
        exported = bridge.client.call(ExportMissions, "export_missions", request)
        assert exported.error_code == ExportMissions.Response.SUCCESS, exported.error_msg
        assert exported.plan_id == plan.plan_id
        for k, mission in enumerate(expected, start=1):
            # As QGroundControl reads it: row 0 the home, then the PX4 mission's items.
            _, items = read_qgc_waypoints(tmp_path / "missions" / f"uav{k}.waypoints")
            assert len(items) == mission.count

        # Upload to the two MAVSDK autopilots, verified by download.
        uploaded = bridge.trigger("upload_missions")
        assert uploaded.success, uploaded.message + bridge.node.output()
        for peer, mission in zip(mavsdk_peers, expected, strict=True):
            received = peer.wait_received(timeout_s=10.0)
            assert received is not None and len(received) == mission.count
            assert [it.command for it in received] == [it.command for it in mission.items]
        bridge.client.wait_for(
            lambda: all(
                bridge.status[k].state == MissionStatus.STATE_UPLOADED
                and bridge.status[k].last_good_plan_id == plan.plan_id
                for k in (1, 2)
            ),
            timeout_s=10.0,
            what="UPLOADED status for both UAVs",
        )
        assert bridge.node.alive()
    finally:
        bridge.close()


def test_failed_upload_keeps_last_good_mission_and_node_alive(ros_env, tmp_path, peers):
    ports, _ = peers
    silent = _free_udp_port()  # nobody will ever send from here: no heartbeat
    bridge = BridgeHarness(
        ros_env,
        tmp_path,
        {
            "origin": ORIGIN,
            "connections": f"['udpin:127.0.0.1:{ports[0]}', 'udpin:127.0.0.1:{silent}']",
            "system_ids": "[1, 2]",
        },
    )
    try:
        bridge.publish_plan(_relay_plan(plan_id=3))
        started = time.monotonic()
        result = bridge.trigger("upload_missions", timeout_s=90.0)
        assert time.monotonic() - started < 85.0
        assert not result.success
        assert "UAV 2" in result.message and "retry" in result.message
        assert "uploaded and verified: UAV 1" in result.message
        bridge.client.wait_for(
            lambda: (
                bridge.status[2].state == MissionStatus.STATE_FAILED
                and bridge.status[1].state == MissionStatus.STATE_UPLOADED
            ),
            timeout_s=10.0,
            what="UAV 2 FAILED and UAV 1 UPLOADED",
        )
        assert bridge.status[2].last_good_plan_id == 0
        assert bridge.status[1].last_good_plan_id == 3
        # Start is refused while UAV 2 lacks the plan's mission; the node keeps serving.
        refused = bridge.trigger("start_missions")
        assert not refused.success and "UAV 2" in refused.message
        assert bridge.node.alive()
    finally:
        bridge.close()


@pytest.mark.parametrize(
    ("parameters", "key"),
    [
        ({"origin": "north-pole"}, "origin"),
        # ROS 2 cannot type an empty list: the value was None and the node died in a TypeError
        ({"connections": "[]"}, "connections"),
    ],
)
def test_bad_config_fails_at_start_naming_the_key(ros_env, tmp_path, parameters, key):
    node = NodeProcess(
        "waypoint_bridge_node",
        node_command("prfi_ros.nodes.waypoint_bridge_node", parameters),
        env=ros_env,
        log_path=tmp_path / "bridge_bad.log",
    ).start()
    try:
        code = node.process.wait(timeout=30)
    finally:
        node.stop()
    assert code == 2, node.output()
    assert f"invalid parameter '{key}'" in node.output()


@pytest.mark.parametrize("from_plan", [True, False])
def test_a_plan_with_a_geodetic_origin_is_placed_there(ros_env, tmp_path, from_plan):
    """A map with an origin (e.g. an imported city) must not be flown at the parameter's."""
    bridge = BridgeHarness(ros_env, tmp_path, {"origin": ORIGIN, "origin_from_plan": from_plan})
    try:
        plan = _relay_plan(plan_id=4)
        plan.has_geo_origin = True
        plan.geo_origin = GeoPointMsg(latitude=-35.363261, longitude=149.16523, altitude=584.0)
        bridge.publish_plan(plan)
        request = ExportMissions.Request(directory=str(tmp_path / "out"), plan_id=4)
        exported = bridge.client.call(ExportMissions, "export_missions", request)
        assert exported.error_code == ExportMissions.Response.SUCCESS, exported.error_msg
        home, _ = read_qgc_waypoints(tmp_path / "out" / "uav1.waypoints")
        lat, lon = home.x / 1e7, home.y / 1e7
        configured = parse_origin(ORIGIN)
        expected = (
            (-35.363261, 149.16523) if from_plan else (configured.lat_deg, configured.lon_deg)
        )
        assert lat == pytest.approx(expected[0], abs=1e-3), bridge.node.output()
        assert lon == pytest.approx(expected[1], abs=1e-3)
    finally:
        bridge.close()


def test_export_without_plan_says_no_plan(ros_env, tmp_path):
    bridge = BridgeHarness(ros_env, tmp_path, {"origin": ORIGIN})
    try:
        request = ExportMissions.Request(directory=str(tmp_path / "none"))
        response = bridge.client.call(ExportMissions, "export_missions", request)
        assert response.error_code == ExportMissions.Response.NO_PLAN
        assert "relay_plan" in response.error_msg
        upload = bridge.trigger("upload_missions")
        assert not upload.success and "no plan" in upload.message
    finally:
        bridge.close()


def test_auto_upload_uploads_each_new_plan_but_never_starts(ros_env, tmp_path, peers):
    ports, mavsdk_peers = peers
    bridge = BridgeHarness(
        ros_env,
        tmp_path,
        {
            "origin": ORIGIN,
            "connections": f"['udpin:127.0.0.1:{ports[0]}', 'udpin:127.0.0.1:{ports[1]}']",
            "system_ids": "[1, 2]",
            "auto_upload": True,
        },
    )
    try:
        bridge.publish_plan(_relay_plan(plan_id=11))
        bridge.client.wait_for(
            lambda: all(
                bridge.status[k].state == MissionStatus.STATE_UPLOADED
                and bridge.status[k].last_good_plan_id == 11
                for k in (1, 2)
            ),
            timeout_s=30.0,
            what="both missions uploaded without a service call",
        )
        for peer in mavsdk_peers:
            assert peer.wait_received(timeout_s=5.0) is not None
        assert all(bridge.status[k].state != MissionStatus.STATE_STARTED for k in (1, 2))
    finally:
        bridge.close()


def _odd(plan_id: int, change) -> RelayPlan:
    plan = _relay_plan(plan_id)
    change(plan)
    return plan


def _set_pose(plan: RelayPlan, uav: int, i: int, **xyz: float) -> None:
    for axis, value in xyz.items():
        setattr(plan.paths[uav].poses[i].pose.position, axis, value)


ODD_PLANS = [
    # (what, change to the demo plan, words in UAV 1's status message)
    ("no paths", lambda p: p.paths.clear(), "(paths)"),
    ("a path without poses", lambda p: p.paths[0].poses.clear(), "(paths[0])"),
    ("one pose", lambda p: p.paths[0].poses.__delitem__(slice(1, None)), "items built"),
    ("NaN position", lambda p: _set_pose(p, 0, 2, y=math.nan), "NON_FINITE_INPUT"),
    (
        "plan in another frame",
        lambda p: setattr(p.header, "frame_id", "odom"),
        "relay_plan.header.frame_id",
    ),
    (
        "a path in another frame",
        lambda p: setattr(p.paths[1].header, "frame_id", "odom"),
        "relay_plan.paths[1].header.frame_id",
    ),
    (
        "stamps going back",
        lambda p: setattr(p.paths[0].poses[2].header, "stamp", p.paths[0].poses[0].header.stamp),
        "times must increase",
    ),
    (
        # was a multi-GB allocation in the resampler; corner waypoints (the default) make it
        # a short, very slow mission (the resampler's own guard: test_mission_resample.py)
        "a plan lasting 10^9 s",
        lambda p: setattr(
            p.paths[0].poses[-1].header, "stamp", stamp_plus(p.paths[0].header.stamp, 1e9)
        ),
        "items built",
    ),
]


def test_odd_plans_never_end_the_bridge_and_the_status_says_why(ros_env, tmp_path):
    bridge = BridgeHarness(ros_env, tmp_path, {"origin": ORIGIN})
    try:
        for plan_id, (what, change, words) in enumerate(ODD_PLANS, start=20):
            bridge.publish_plan(_odd(plan_id, change))
            status = bridge.status[1]
            assert words in status.message, (what, status.message)
            if words == "items built":
                assert status.state == MissionStatus.STATE_READY, (what, status.message)
            else:
                assert status.state == MissionStatus.STATE_FAILED, (what, status.message)
                export = ExportMissions.Request(directory=str(tmp_path / "odd"))
                response = bridge.client.call(ExportMissions, "export_missions", export)
                assert response.error_code == ExportMissions.Response.NO_PLAN, what
            assert bridge.node.alive(), (what, bridge.node.output())
        bridge.publish_plan(_relay_plan(plan_id=99))
        assert all(bridge.status[k].state == MissionStatus.STATE_READY for k in (1, 2))
    finally:
        bridge.close()


def test_a_smaller_plan_drops_the_missions_of_uavs_it_does_not_have(ros_env, tmp_path):
    bridge = BridgeHarness(ros_env, tmp_path, {"origin": ORIGIN})
    uav3: list[MissionStatus] = []
    bridge.client.node.create_subscription(
        MissionStatus, "uav3/mission_status", uav3.append, LATCHED_QOS
    )
    try:
        three = _relay_plan(plan_id=5)
        three.paths.append(three.paths[1])
        bridge.publish_plan(three)
        bridge.client.wait_for(
            lambda: uav3 and uav3[-1].state == MissionStatus.STATE_READY, 10.0, "UAV 3 READY"
        )
        bridge.publish_plan(_relay_plan(plan_id=6))
        bridge.client.wait_for(lambda: uav3[-1].plan_id == 6, 10.0, "UAV 3 status for plan 6")
        assert uav3[-1].state == MissionStatus.STATE_IDLE and uav3[-1].item_count == 0
        assert "not part of plan 6" in uav3[-1].message
        request = ExportMissions.Request(directory=str(tmp_path / "two"))
        exported = bridge.client.call(ExportMissions, "export_missions", request)
        assert exported.error_code == ExportMissions.Response.SUCCESS, exported.error_msg
        names = sorted(Path(f).name for f in exported.files)
        assert not any(name.startswith("uav3") for name in names), names
        assert "uav2.waypoints" in names
        # The folder held plan 5's uav3.* (written here by hand, as an earlier export
        # would have): a second export removes them and says so.
        for name in ("uav3.waypoints", "uav3.plan"):
            (tmp_path / "two" / name).write_text("plan 5's UAV 3\n")
        again = bridge.client.call(ExportMissions, "export_missions", request)
        assert again.error_code == ExportMissions.Response.SUCCESS, again.error_msg
        assert sorted(Path(f).name for f in again.removed) == ["uav3.plan", "uav3.waypoints"]
        assert not any(p.name.startswith("uav3") for p in (tmp_path / "two").iterdir())
    finally:
        bridge.close()


def test_an_upload_that_cannot_open_its_link_fails_and_says_so(ros_env, tmp_path):
    """A serial port that does not exist (pyserial may not even be installed): before, the
    upload thread died with an ImportError and upload_missions answered success."""
    bridge = BridgeHarness(
        ros_env,
        tmp_path,
        {"origin": ORIGIN, "connections": "['', 'serial:/dev/prfi-no-such-tty:57600']"},
    )
    try:
        bridge.publish_plan(_relay_plan(plan_id=4))
        result = bridge.trigger("upload_missions")
        assert not result.success, result.message
        assert "UAV 2: LINK_FAILED (uav2.connection): cannot open" in result.message, result.message
        assert "not connected (export only): UAV 1" in result.message
        bridge.client.wait_for(
            lambda: bridge.status[2].state == MissionStatus.STATE_FAILED, 10.0, "UAV 2 FAILED"
        )
        assert bridge.node.alive()
    finally:
        bridge.close()


def test_export_answers_for_the_plan_asked_for_waiting_for_it(ros_env, tmp_path):
    """Right after plan_relays the latched plan may not have reached the bridge: the export
    said plan_id 2 after plan 3 was made. Asked for plan 9, it waits for plan 9."""
    bridge = BridgeHarness(ros_env, tmp_path, {"origin": ORIGIN, "export_wait_s": 3.0})
    try:
        bridge.publish_plan(_relay_plan(plan_id=8))
        later = threading.Timer(0.3, bridge.plan_pub.publish, args=(_relay_plan(plan_id=9),))
        later.start()
        request = ExportMissions.Request(directory=str(tmp_path / "nine"), plan_id=9)
        exported = bridge.client.call(ExportMissions, "export_missions", request)
        later.join()
        assert exported.error_code == ExportMissions.Response.SUCCESS, exported.error_msg
        assert exported.plan_id == 9
        # A plan that never comes: a bounded wait, then NO_PLAN naming both plans; no file.
        started = time.monotonic()
        missing = ExportMissions.Request(directory=str(tmp_path / "never"), plan_id=42)
        refused = bridge.client.call(ExportMissions, "export_missions", missing)
        assert 2.5 < time.monotonic() - started < 15.0
        assert refused.error_code == ExportMissions.Response.NO_PLAN
        assert refused.plan_id == 9
        assert "plan 42" in refused.error_msg and "holds plan 9" in refused.error_msg
        assert not (tmp_path / "never").exists()
        # plan_id 0: the latest the bridge holds, as before.
        latest = ExportMissions.Request(directory=str(tmp_path / "latest"))
        answer = bridge.client.call(ExportMissions, "export_missions", latest)
        assert answer.error_code == ExportMissions.Response.SUCCESS and answer.plan_id == 9
        assert bridge.node.alive()
    finally:
        bridge.close()


def test_failed_start_is_published_and_upload_progress_is_throttled(ros_env, tmp_path):
    """After a refused start, uav<k>/mission_status said UPLOADED; and an upload published
    about 100 latched progress messages per UAV. The autopilots are scripted stand-ins
    (no real part refuses to arm on demand), UAV 2's refusing to arm."""
    peers = [
        ScriptedPeer(PeerScript(), system_id=1),
        ScriptedPeer(PeerScript(arm_result=4), system_id=2),  # MAV_RESULT_FAILED
    ]
    bridge = BridgeHarness(
        ros_env,
        tmp_path,
        {
            "origin": ORIGIN,
            "connections": f"['{peers[0].connection}', '{peers[1].connection}']",
            "system_ids": "[1, 2]",
        },
    )
    every: list[MissionStatus] = []
    deep = QoSProfile(
        depth=1000,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )
    bridge.client.node.create_subscription(MissionStatus, "uav2/mission_status", every.append, deep)
    try:
        bridge.publish_plan(_relay_plan(plan_id=12))
        bridge.client.wait_for(lambda: every, 10.0, "UAV 2 status")
        before = len(every)
        uploaded = bridge.trigger("upload_missions")
        assert uploaded.success, uploaded.message
        bridge.client.wait_for(
            lambda: every[-1].state == MissionStatus.STATE_UPLOADED, 10.0, "UAV 2 UPLOADED"
        )
        during = every[before:]
        assert 2 <= len(during) <= 12, [m.message for m in during]  # was ~2 per item (82)
        started = bridge.trigger("start_missions")
        assert not started.success and "UAV 2" in started.message
        bridge.client.wait_for(
            lambda: all(bridge.status[k].state == MissionStatus.STATE_FAILED for k in (1, 2)),
            10.0,
            "FAILED status after the refused start",
        )
        assert "start failed" in bridge.status[2].message
        assert bridge.status[2].last_good_plan_id == 12
        assert bridge.node.alive()
    finally:
        bridge.close()
        for peer in peers:
            peer.close()
