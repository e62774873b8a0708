"""Uploads against a real mission-protocol peer: MAVSDK's MissionRawServer over loopback UDP.

A fresh MAVSDK autopilot per test (``mavsdk`` is a test dependency: these tests fail, not
skip, without it). MAVSDK connects out (udpout), so our side listens on
127.0.0.1 port 0 and hands the port to MAVSDK; nothing else can take it.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from prfi_ros.mission import (
    MavLink,
    MissionUploader,
    Origin,
    ProtocolSettings,
    build_missions,
    compare_items,
    global_to_enu,
    parse_plan,
)
from prfi_ros.mission.flight_path import flight_path
from prfi_ros.mission.items import (
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_NAV_LOITER_UNLIM,
    MAV_CMD_NAV_TAKEOFF,
    MAV_CMD_NAV_WAYPOINT,
    POSITION_COMMANDS,
)
from prfi_ros.mission.testing import LOOPBACK, LossyUdpRelay, MavsdkMissionPeer, demo_plan

ORIGIN = Origin(47.397742, 8.545594, 488.0)


@pytest.fixture
def plan():
    return parse_plan(demo_plan())


@pytest.fixture
def link():
    link = MavLink(f"udpin:{LOOPBACK}:0")
    yield link
    link.close()


def _port(link: MavLink) -> int:
    return link.conn.port.getsockname()[1]


def _check_received_matches_trajectory(received, mission, trajectory):
    """Positions within 0.5 m of the plan after the round trip; seq contiguous; per profile."""
    assert [it.seq for it in received] == list(range(mission.count))
    first = 1 if mission.profile == "ardupilot" else 0
    if first:
        assert received[0].command == MAV_CMD_NAV_WAYPOINT and received[0].frame == 0
    assert received[first].command == MAV_CMD_NAV_TAKEOFF
    assert received[-1].command == MAV_CMD_NAV_LOITER_UNLIM
    flown = [it for it in received[first:] if it.command in POSITION_COMMANDS]
    assert all(it.frame == 6 for it in flown)  # MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    speeds = [it for it in received if it.command == MAV_CMD_DO_CHANGE_SPEED]
    assert speeds and all(it.frame == 2 for it in speeds)  # MAV_FRAME_MISSION
    x, y, z = global_to_enu(
        [it.x for it in flown], [it.y for it in flown], [it.z for it in flown], ORIGIN
    )
    points = np.stack([x, y, z], axis=1)
    # Each received position lies on the path flown after the release (the plan raised to
    # the safe take-off height; the take-off and the hold are at its start).
    path = flight_path(trajectory)
    dense = path.position_at(np.linspace(0, path.t[-1], 20001))
    off = np.min(np.linalg.norm(points[:, None, :] - dense[None, :, :], axis=2), axis=1)
    assert np.all(off < 0.5), off.max()
    # Against the sent mission the round trip is exact up to 1e-7 degree.
    sent = [it for it in mission.items[first:] if it.command in POSITION_COMMANDS]
    sx, sy, sz = global_to_enu(
        [it.x for it in sent], [it.y for it in sent], [it.z for it in sent], ORIGIN
    )
    assert np.max(np.linalg.norm(points - np.stack([sx, sy, sz], axis=1), axis=1)) < 0.5
    np.testing.assert_allclose(points[-1], trajectory.xyz[-1], atol=0.02)


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_upload_to_mavsdk_and_verify(plan, link, autopilot):
    mission = build_missions(plan, ORIGIN, autopilot)[1]
    events = []
    with MavsdkMissionPeer((LOOPBACK, _port(link)), system_id=7) as peer:
        uploader = MissionUploader(link, 7, uav=2, on_status=events.append)
        report = uploader.upload(mission)
        received = peer.wait_received(3.0)
    assert report.final_ack and report.verified and report.system == 7
    assert received is not None and compare_items(mission.items, received, autopilot) == []
    _check_received_matches_trajectory(received, mission, plan.trajectories[1])
    assert uploader.last_good is mission
    states = [e.state for e in events]
    assert states[0] == "connecting" and states[-1] == "done" and "verifying" in states
    assert max(e.sent for e in events if e.state == "uploading") == mission.count


def test_system_id_is_learnt_from_the_heartbeat(plan, link):
    mission = build_missions(plan, ORIGIN, "px4")[0]
    with MavsdkMissionPeer((LOOPBACK, _port(link)), system_id=42) as peer:
        uploader = MissionUploader(link, None, uav=1)
        uploader.upload(mission)
        assert uploader.target_system == 42 and uploader.autopilot.autopilot_name == "generic"
        assert peer.wait_received(3.0) is not None


def test_a_second_upload_replaces_the_first(plan, link):
    first, second = build_missions(plan, ORIGIN, "px4")
    with MavsdkMissionPeer((LOOPBACK, _port(link)), system_id=3) as peer:
        uploader = MissionUploader(link, 3, uav=1)
        uploader.upload(first)
        uploader.upload(second)
        assert compare_items(second.items, uploader.download(), "px4") == []
        assert uploader.verify(first) != []  # the comparison sees the difference
        assert len(peer.received) == 2
    assert uploader.last_good is second


def test_lossy_link_drops_a_fifth_each_way_and_still_verifies(plan, link):
    """A loopback relay drops 20% of datagrams in each direction (seeded)."""
    # A 15-item mission keeps the test short: MAVSDK re-requests a lost item only every
    # 0.5 s. Shorter waits than the defaults suit a loopback link (1.2 s of silence is two
    # of MAVSDK's re-requests lost in a row).
    mission = build_missions(plan, ORIGIN, "px4", resample_s=4.0)[1]
    assert mission.count == 15
    settings = ProtocolSettings(count_timeout_s=0.5, item_timeout_s=0.2, request_timeout_s=1.2)
    with (
        LossyUdpRelay((LOOPBACK, _port(link)), drop=0.2, seed=11) as relay,
        MavsdkMissionPeer((LOOPBACK, relay.port), system_id=9) as peer,
    ):
        uploader = MissionUploader(link, 9, uav=1, settings=settings)
        t0 = time.monotonic()
        report = uploader.upload(mission)
        took = time.monotonic() - t0
        received = peer.wait_received(3.0)
    assert report.verified
    assert compare_items(mission.items, received, "px4") == []
    assert took < 30.0
    lost = relay.dropped["to_target"] + relay.dropped["from_target"]
    sent = lost + relay.passed["to_target"] + relay.passed["from_target"]
    assert 0.1 < lost / sent < 0.3  # the relay really lost about a fifth
    assert report.rerequests + report.restarts + report.count_resends > 0


def test_two_autopilots_on_one_link(plan, link):
    """One radio, two system ids: each MAVSDK peer gets only its own mission."""
    first, second = build_missions(plan, ORIGIN, "px4")
    with (
        MavsdkMissionPeer((LOOPBACK, _port(link)), system_id=2) as peer2,
        MavsdkMissionPeer((LOOPBACK, _port(link)), system_id=3) as peer3,
    ):
        up2 = MissionUploader(link, 2, uav=1)
        up3 = MissionUploader(link, 3, uav=2)
        up2.upload(first)
        up3.upload(second)
        got2, got3 = peer2.wait_received(3.0), peer3.wait_received(3.0)
        assert len(peer2.received) == 1 and len(peer3.received) == 1
    assert compare_items(first.items, got2, "px4") == []
    assert compare_items(second.items, got3, "px4") == []
