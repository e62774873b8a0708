"""Upload outcomes no real peer produces on demand, against a scripted stand-in peer.

``ScriptedPeer`` (prfi_ros.mission.testing) is a stand-in written with pymavlink, not an
autopilot: MAVSDK's MissionRawServer accepts everything and answers with MISSION_REQUEST_INT
only, so it cannot NACK an item with a chosen MAV_MISSION_RESULT, stay silent, ask for one
item again and again, speak ArduPilot's legacy MISSION_REQUEST, overwrite seq 0 with home,
or change what it stores. Each test says which of those behaviours it scripts.
"""

from __future__ import annotations

import dataclasses
import time

import pytest

from prfi_ros.mission import (
    LinkError,
    MissionConfigError,
    MissionProtocolError,
    MissionRejectedError,
    MissionTimeoutError,
    MissionUploader,
    MissionVerifyError,
    Origin,
    ProtocolSettings,
    build_missions,
    compare_items,
    parse_plan,
)
from prfi_ros.mission.testing import LOOPBACK, PeerScript, ScriptedPeer, bound_udp_port, demo_plan
from prfi_ros.planning.errors import ErrorCode

ORIGIN = Origin(47.397742, 8.545594, 488.0)
FAST = ProtocolSettings(
    count_timeout_s=0.15,
    item_timeout_s=0.1,
    request_timeout_s=0.4,
    max_retries=3,
    heartbeat_timeout_s=1.0,
)


@pytest.fixture(scope="module")
def missions():
    plan = parse_plan(demo_plan())
    return {ap: build_missions(plan, ORIGIN, ap, resample_s=2.0) for ap in ("px4", "ardupilot")}


def _uploader(peer, **kw):
    return MissionUploader(peer.connection, peer.system_id, uav=1, settings=FAST, **kw)


def test_nack_is_reported_with_its_result_and_the_last_good_mission_stays(missions):
    """Stand-in NACKs item 2 with MAV_MISSION_UNSUPPORTED_FRAME (as ArduPilot does for a
    local frame)."""
    good, other = missions["px4"]
    with ScriptedPeer(PeerScript()) as peer:
        up = _uploader(peer)
        up.upload(good)
        peer.script.nack = (2, 2)
        with pytest.raises(MissionRejectedError) as err:
            up.upload(other)
        e = err.value
        assert e.code == ErrorCode.MISSION_REJECTED and e.field == "uav1.upload"
        assert (e.result, e.result_name, e.seq) == (2, "MAV_MISSION_UNSUPPORTED_FRAME", 2)
        assert "does not accept the coordinate frame" in e.message and "#2 " in e.message
        assert good.fingerprint in e.message and "retry the upload" in e.message
        assert "do not start" in e.message
        assert up.last_good is good and up.last_error is e
        # Retry once the cause is gone: the new mission replaces the old one.
        peer.script.nack = None
        up.upload(other)
        assert up.last_good is other
        assert compare_items(other.items, peer.stored, "px4") == []
        up.close()


@pytest.mark.parametrize(
    ("result", "words"),
    [(3, "does not support this command"), (4, "more items than"), (15, "cancelled")],
)
def test_every_result_gets_its_own_words(missions, result, words):
    with ScriptedPeer(PeerScript(nack=(0, result))) as peer:
        up = _uploader(peer)
        with pytest.raises(MissionRejectedError) as err:
            up.upload(missions["px4"][0])
        assert words in err.value.message
        up.close()


def test_silent_peer_times_out_within_the_bound(missions):
    """Stand-in sends heartbeats but never answers the mission protocol."""
    with ScriptedPeer(PeerScript(answer_missions=False)) as peer:
        up = _uploader(peer)
        t0 = time.monotonic()
        with pytest.raises(MissionTimeoutError) as err:
            up.upload(missions["px4"][0])
        took = time.monotonic() - t0
        up.close()
    assert "did not answer MISSION_COUNT" in err.value.message and "4 tries" in err.value.message
    assert err.value.code == ErrorCode.TIMEOUT
    assert 0.5 < took < 2.0  # 4 counts, 0.15 s apart, plus connecting


def test_no_heartbeat_at_all_is_a_link_error():
    sock = bound_udp_port()  # a port nobody answers on
    port = sock.getsockname()[1]
    try:
        up = MissionUploader(f"udpout:{LOOPBACK}:{port}", 1, uav=3, settings=FAST)
        t0 = time.monotonic()
        with pytest.raises(LinkError) as err:
            up.connect()
        assert time.monotonic() - t0 < 1.5
        assert err.value.field == "uav3.connection" and "no heartbeat" in err.value.message
        up.close()
    finally:
        sock.close()


def test_re_requests_are_answered(missions):
    """Stand-in asks for items 1 and 4 again after receiving them (as after a lost request)."""
    mission = missions["px4"][0]
    with ScriptedPeer(PeerScript(repeat_requests={1: 2, 4: 1})) as peer:
        up = _uploader(peer)
        report = up.upload(mission)
        up.close()
    assert report.rerequests == 3 and report.verified
    assert peer.requests[:6] == [0, 1, 1, 1, 2, 3]
    assert compare_items(mission.items, peer.stored, "px4") == []


def test_a_peer_stuck_on_one_item_is_a_protocol_error(missions):
    """Stand-in asks for item 3 forever."""
    with ScriptedPeer(PeerScript(repeat_requests={3: 1000})) as peer:
        up = MissionUploader(
            peer.connection, 1, uav=2, settings=dataclasses.replace(FAST, max_requests_per_item=5)
        )
        with pytest.raises(MissionProtocolError) as err:
            up.upload(missions["px4"][0])
        up.close()
    assert "item 3 6 times" in err.value.message


def test_a_transfer_the_peer_abandons_is_restarted(missions):
    """Stand-in silently drops the transfer on item 4 once (MAVSDK gives up like this)."""
    mission = missions["px4"][1]
    with ScriptedPeer(PeerScript(abandon_at=4)) as peer:
        up = _uploader(peer)
        report = up.upload(mission)
        up.close()
    assert report.restarts == 1 and report.verified
    assert "restarted the transfer" in report.notes[0]
    assert compare_items(mission.items, peer.stored, "px4") == []


def test_ardupilot_style_peer(missions):
    """Stand-in speaks like ArduPilot: legacy MISSION_REQUEST, INVALID_SEQUENCE for a
    duplicate, home written over seq 0, and items stored as ArduCopter stores them
    (whole-second holds only, centimetre altitudes, frame 3 on the way back)."""
    mission = missions["ardupilot"][0]
    script = PeerScript(
        autopilot=3,
        legacy_requests=True,
        invalid_sequence_on_duplicate=True,
        home=(473977000, 85455000, 490.25),
        ardupilot_storage=True,
    )
    with ScriptedPeer(script) as peer:
        up = _uploader(peer)
        report = up.upload(mission)
        up.close()
    assert report.legacy_requests == mission.count and report.verified
    assert peer.stored[0].z == pytest.approx(490.25)  # home replaced the placeholder...
    assert peer.stored[1].command == 22  # ...and the take-off survived at seq 1
    assert any(it.frame == 3 for it in peer.stored)  # stored differently, yet verified


def test_a_px4_style_acceptance_radius_would_not_survive_ardupilot(missions):
    """Why the ArduPilot profile sends param2 = 0: ArduCopter does not keep it."""
    mission = missions["ardupilot"][0]
    with_radius = dataclasses.replace(
        mission,
        items=tuple(
            dataclasses.replace(it, param2=1.0) if it.command == 16 and it.seq > 0 else it
            for it in mission.items
        ),
    )
    with ScriptedPeer(PeerScript(autopilot=3, ardupilot_storage=True)) as peer:
        up = _uploader(peer)
        with pytest.raises(MissionVerifyError) as err:
            up.upload(with_radius)
        up.close()
    assert {m.field for m in err.value.mismatches} == {"param2"}


def test_a_mission_for_the_wrong_autopilot_is_refused(missions):
    """Stand-in announces ArduPilot; a PX4 mission would lose its take-off to seq 0."""
    with ScriptedPeer(PeerScript(autopilot=3)) as peer:
        up = _uploader(peer)
        with pytest.raises(MissionConfigError) as err:
            up.upload(missions["px4"][0])
        up.close()
    assert "is ArduPilot but the mission was written for px4" in err.value.message
    assert peer.requests == []  # nothing was sent


def test_a_lost_final_ack_is_settled_by_the_download(missions):
    """Stand-in stores the mission but never sends the closing MISSION_ACK."""
    mission = missions["px4"][0]
    with ScriptedPeer(PeerScript(final_ack=False)) as peer:
        up = _uploader(peer)
        report = up.upload(mission)
        up.close()
    assert not report.final_ack and report.verified
    assert "final MISSION_ACK was lost" in report.notes[0]


def test_a_peer_that_changes_items_fails_verification(missions):
    """Stand-in raises the final loiter's altitude by 1 m when storing it."""
    mission = missions["px4"][0]
    last = mission.count - 1

    def bump(item):
        return dataclasses.replace(item, z=item.z + 1.0) if item.seq == last else item

    with ScriptedPeer(PeerScript(alter=bump)) as peer:
        up = _uploader(peer)
        with pytest.raises(MissionVerifyError) as err:
            up.upload(mission)
        up.close()
    assert [(m.seq, m.field) for m in err.value.mismatches] == [(last, "z")]
    assert f"item {last} z" in err.value.message and up.last_good is None
