"""The explicit start: check every mission, arm every UAV, take off to the hold, then
release them together on schedule.

The peers are scripted stand-ins (prfi_ros.mission.testing.ScriptedPeer): MAVSDK's
autopilot side arms but never answers MAV_CMD_MISSION_START, and no real part can be told
to refuse arming or starting. The same start against real autopilots (ArduCopter and PX4
SITL) is in test_mission_sitl.py.
"""

from __future__ import annotations

import time

import pytest

from prfi_ros.mission import (
    MissionUploader,
    Origin,
    ProtocolSettings,
    StartError,
    build_mission,
    start_missions,
    trajectory_from_arrays,
)
from prfi_ros.mission.items import MAV_CMD_COMPONENT_ARM_DISARM, MAV_CMD_MISSION_START
from prfi_ros.mission.readiness import READY_GRACE_S
from prfi_ros.mission.start import IN_PROGRESS_TIMEOUTS
from prfi_ros.mission.testing import PeerScript, ScriptedPeer
from prfi_ros.planning.errors import ErrorCode

ORIGIN = Origin(47.397742, 8.545594, 488.0)
FAST = ProtocolSettings(count_timeout_s=0.2, item_timeout_s=0.1, request_timeout_s=0.5)


def _missions(delays):
    """One mission per delay: the UAV waits that long on the ground, then climbs and goes."""
    out = []
    for k, delay in enumerate(delays, start=1):
        t = [0.0, delay, delay + 6.0, delay + 10.0] if delay > 0 else [0.0, 6.0, 10.0]
        xyz = [[5, 5, 0], [5, 5, 0], [5, 5, 12], [13, 5, 12]]
        traj = trajectory_from_arrays(k, t, xyz if delay > 0 else xyz[1:])
        out.append(build_mission(traj, ORIGIN, "px4"))
    return out


@pytest.fixture
def fleet(request):
    scripts = getattr(request, "param", (PeerScript(), PeerScript()))
    peers = [ScriptedPeer(s, system_id=k) for k, s in enumerate(scripts, start=1)]
    uploaders = [
        MissionUploader(p.connection, p.system_id, uav=k, settings=FAST)
        for k, p in enumerate(peers, start=1)
    ]
    yield peers, uploaders
    for up in uploaders:
        up.close()
    for p in peers:
        p.close()


def _uploaded(fleet, delays):
    """The fleet's peers, uploaders and missions, each mission uploaded to its peer."""
    peers, uploaders = fleet
    missions = _missions(delays)
    for up, m in zip(uploaders, missions, strict=True):
        up.upload(m)
    return peers, uploaders, missions


def _commands(peer, command):
    return [(t, p1) for t, c, p1 in peer.commands if c == command]


def test_all_armed_before_any_starts_and_each_is_released_on_schedule(fleet):
    peers, uploaders, missions = _uploaded(fleet, [0.4, 0.0])
    said = []
    report = start_missions(uploaders, missions, on_status=lambda u, text: said.append((u, text)))
    arms = [t for p in peers for t, p1 in _commands(p, MAV_CMD_COMPONENT_ARM_DISARM) if p1 == 1]
    starts = {k: _commands(p, MAV_CMD_MISSION_START) for k, p in enumerate(peers, start=1)}
    assert len(arms) == 2 and all(len(s) == 1 for s in starts.values())
    assert max(arms) < min(s[0][0] for s in starts.values())
    # Both take off together and hold; the release (MISSION_SET_CURRENT to the item after the
    # hold) waits for both to hold.
    assert abs(starts[1][0][0] - starts[2][0][0]) < 0.1
    releases = {k: p.set_current for k, p in enumerate(peers, start=1)}
    for k, mission in enumerate(missions, start=1):
        assert releases[k] and all(seq == mission.hold_seq + 1 for _, seq in releases[k])
        assert releases[k][0][0] > max(s[0][0] for s in starts.values()) + 0.15  # take-off
    # UAV 1 waits 0.4 s longer on the ground in the plan: it is released 0.4 s after UAV 2.
    # Both climb straight up at 2 m/s, so they leave the 5 m hold 2.5 s after their climb
    # starts in the plan.
    gap = releases[1][0][0] - releases[2][0][0]
    assert 0.35 < gap < 0.7
    assert report.scheduled_s == {1: pytest.approx(2.9), 2: pytest.approx(2.5)}
    assert report.lateness_s < 0.1 and sorted(report.acked_at_s) == [1, 2]
    assert sorted(report.holding_s) == [1, 2]
    assert report.armed == [1, 2] and all(p.armed for p in peers)
    assert (2, "mission verified") in said and (1, "holding at 5.0 m") in said


@pytest.mark.parametrize(
    "fleet",
    [(PeerScript(), PeerScript(arm_result=4, refusal_text="Arm: EKF attitude is bad"))],
    indirect=True,
)
def test_an_arming_refusal_carries_the_autopilot_s_reason(fleet):
    peers, uploaders, missions = _uploaded(fleet, [0.0, 0.0])
    with pytest.raises(StartError) as err:
        start_missions(uploaders, missions, retries=0)
    assert (
        "UAV 2 refused to arm (MAV_RESULT_FAILED: the autopilot says Arm: EKF attitude is bad)"
        in (err.value.message)
    )
    assert not peers[0].armed


@pytest.mark.parametrize("fleet", [(PeerScript(), PeerScript(takeoff_s=None))], indirect=True)
def test_a_vehicle_that_never_reaches_its_hold_releases_nobody(fleet):
    peers, uploaders, missions = _uploaded(fleet, [0.0, 0.0])
    t0 = time.monotonic()
    with pytest.raises(StartError) as err:
        start_missions(uploaders, missions, hold_timeout_s=1.0)
    assert time.monotonic() - t0 < 1.0 + READY_GRACE_S + 2.0
    assert err.value.field == "uav2" and "did not reach its hold" in err.value.message
    assert "Started and flying: UAV 1, UAV 2" in err.value.message
    assert err.value.started == (1, 2)
    assert all(p.set_current == [] for p in peers)  # nobody was released


@pytest.mark.parametrize("fleet", [(PeerScript(), PeerScript(arm_result=4))], indirect=True)
def test_an_arming_refusal_starts_nothing_and_disarms_the_others(fleet):
    peers, uploaders, missions = _uploaded(fleet, [0.0, 0.0])
    with pytest.raises(StartError) as err:
        start_missions(uploaders, missions, retries=0)
    assert err.value.code == ErrorCode.COMMAND_REJECTED and err.value.field == "uav2"
    assert "UAV 2 refused to arm (MAV_RESULT_FAILED)" in err.value.message
    assert err.value.started == () and err.value.armed == ()
    assert not any(_commands(p, MAV_CMD_MISSION_START) for p in peers)
    assert [p1 for _, p1 in _commands(peers[0], MAV_CMD_COMPONENT_ARM_DISARM)] == [1.0, 0.0]
    assert not peers[0].armed


@pytest.mark.parametrize("fleet", [(PeerScript(), PeerScript(start_result=None))], indirect=True)
def test_an_unanswered_start_names_who_is_flying(fleet):
    peers, uploaders, missions = _uploaded(fleet, [0.0, 0.2])
    t0 = time.monotonic()
    with pytest.raises(StartError) as err:
        start_missions(uploaders, missions, command_timeout_s=0.2, retries=1)
    assert time.monotonic() - t0 < 2.0 + READY_GRACE_S
    assert err.value.started == (1,)
    assert "UAV 2 did not start its mission (no answer)" in err.value.message
    assert "Started and flying: UAV 1" in err.value.message
    assert len(_commands(peers[1], MAV_CMD_MISSION_START)) == 2  # first try and one retry
    assert not peers[1].armed  # the UAV that did not start was disarmed


@pytest.mark.parametrize(
    "fleet",
    [(PeerScript(), PeerScript(arm_result=5, in_progress_every_s=0.05))],
    indirect=True,
)
def test_an_arm_stuck_in_progress_is_waited_for_boundedly_and_starts_nothing(fleet):
    """MAV_RESULT_IN_PROGRESS extends the wait, but a vehicle that never finishes does not
    hang the start: after IN_PROGRESS_TIMEOUTS command timeouts it counts as unanswered."""
    peers, uploaders, missions = _uploaded(fleet, [0.0, 0.0])
    t0 = time.monotonic()
    with pytest.raises(StartError) as err:
        start_missions(uploaders, missions, command_timeout_s=0.2, retries=1)
    elapsed = time.monotonic() - t0
    assert elapsed < 0.2 * IN_PROGRESS_TIMEOUTS + READY_GRACE_S + 2.0, elapsed
    assert "UAV 2" in err.value.message
    assert all(not _commands(p, MAV_CMD_MISSION_START) for p in peers)


def test_a_mission_not_on_the_autopilot_blocks_everything(fleet):
    peers, uploaders = fleet
    missions = _missions([0.0, 0.0])
    uploaders[0].upload(missions[0])  # UAV 2 never got its mission
    with pytest.raises(StartError) as err:
        start_missions(uploaders, missions)
    assert err.value.field == "uav2" and "holds a different mission" in err.value.message
    assert "Nothing was armed or started" in err.value.message
    assert all(p.commands == [] for p in peers)


def test_without_verification_an_unuploaded_mission_is_refused(fleet):
    _, uploaders = fleet
    missions = _missions([0.0, 0.0])
    with pytest.raises(StartError, match="no verified upload"):
        start_missions(uploaders, missions, verify=False)


def test_two_vehicles_on_one_link_start_together():
    """Two stand-ins behind one ground-side socket (one radio, two system ids)."""
    from prfi_ros.mission import MavLink

    link = MavLink("udpin:127.0.0.1:0")
    port = link.conn.port.getsockname()[1]
    peers = [
        ScriptedPeer(PeerScript(), system_id=k, connect_to=("127.0.0.1", port)) for k in (6, 7)
    ]
    try:
        uploaders = [
            MissionUploader(link, k, uav=n, settings=FAST) for n, k in enumerate((6, 7), start=1)
        ]
        missions = _missions([0.0, 0.0])
        for up, m in zip(uploaders, missions, strict=True):
            up.upload(m)
        report = start_missions(uploaders, missions)
        assert sorted(report.acked_at_s) == [1, 2]
        for peer in peers:
            assert [c for _, c, _ in peer.commands if c != 511] == [400, 300]
            assert [seq for _, seq in peer.set_current] == [missions[0].hold_seq + 1]
    finally:
        for peer in peers:
            peer.close()
        link.close()
