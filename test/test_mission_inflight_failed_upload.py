"""An in-flight replacement upload that fails mid-transfer leaves the relay on its old mission.

The relays are simulated vehicles (prfi_ros.mission.sim_vehicle, the stand-in for
ArduCopter SITL; ArduPilot flavour) on loopback UDP, flying the demo plan's missions after
our own upload and start. A replacement upload is then made to fail on purpose with the
vehicle's test fault (``SimVehicle.fail_uploads``: an error ACK, or silence, after a given
item; or, as ArduCopter does, the items that came written over the old mission). The relay
must fly on with its previous mission (MISSION_CURRENT moving on through its items, the
same items held; on ArduPilot after our uploader has put the old mission back), the
uploader must raise a coded error and keep the last good mission, and a retry once the
fault is gone must upload and switch.

The bridge's own path over DDS (``switch_missions``) is in
test_nodes_bridge_failed_switch.py.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import pytest
from test_mission_telemetry_link import _wait as wait_for

from prfi_ros.mission import (
    MissionRejectedError,
    MissionTimeoutError,
    MissionUploader,
    Origin,
    ProtocolSettings,
    build_missions,
    parse_plan,
    start_missions,
)
from prfi_ros.mission.inflight import switch_missions
from prfi_ros.mission.sim_fleet import start_fleet
from prfi_ros.mission.sim_protocol import MAV_MISSION_ERROR, UploadFault
from prfi_ros.mission.sim_vehicle import SimConfig
from prfi_ros.mission.sitl import (
    free_instance,
    home_of,
    open_link,
    start_vehicle,
    upload_when_ready,
)
from prfi_ros.mission.testing import demo_plan

ORIGIN = Origin(47.397742, 8.545594, 488.0)
FAST = ProtocolSettings(count_timeout_s=0.3, item_timeout_s=0.2, request_timeout_s=0.6)
SPEEDUP = 2.0


def shifted_plan(dy_m: float = 4.0) -> dict:
    """The demo plan with every point after the take-off moved ``dy_m`` north: other
    missions, the same take-off."""
    doc = demo_plan()
    for trajectory in doc["trajectories"]:
        for point in trajectory[1:]:
            point["y"] += dy_m
    return doc


@pytest.fixture
def airborne():
    """Two simulated relays flying the demo missions (uploaded, verified, started)."""
    plan = parse_plan(demo_plan())
    old = build_missions(plan, ORIGIN, "ardupilot")
    new = build_missions(parse_plan(shifted_plan()), ORIGIN, "ardupilot")
    assert [m.items for m in old] != [m.items for m in new]
    config = SimConfig(speedup=SPEEDUP)
    with start_fleet(2, homes=home_of(plan, ORIGIN), config=config) as fleet:
        pairs = zip(fleet.connections, fleet.system_ids, strict=True)
        ups = [
            MissionUploader(c, s, uav=k, settings=FAST) for k, (c, s) in enumerate(pairs, start=1)
        ]
        try:
            for up, mission in zip(ups, old, strict=True):
                assert up.upload(mission).verified
            start_missions(ups, old)
            vehicle = fleet.vehicles[1]
            wait_for(lambda: vehicle.current >= 4, 20.0, "UAV 2 past its first waypoint")
            yield fleet, ups, old, new
        finally:
            for up in ups:
                up.close()


@pytest.mark.parametrize(
    ("fault", "error", "restored"),
    [
        # ArduPilot writes items as they arrive (partial): the old mission is uploaded again.
        (UploadFault(5, "nack", partial=True, transfers=1), MissionRejectedError, True),
        # A vehicle that goes silent and keeps its old mission (as PX4 does); the restore
        # finds it silent too.
        (UploadFault(5, "silent"), MissionTimeoutError, False),
    ],
    ids=["nack-partial-restored", "silent"],
)
def test_a_failed_replacement_keeps_the_relay_on_its_old_mission(airborne, fault, error, restored):
    fleet, ups, old, new = airborne
    vehicle, up = fleet.vehicles[1], ups[1]
    held = vehicle.mission
    assert len(held) == old[1].count and up.last_good is old[1]
    stored = _record_stores(vehicle)
    vehicle.fail_uploads(fault)
    at_failure = vehicle.current
    with pytest.raises(error) as err:
        up.upload(new[1])
    failure = err.value
    # A coded error that says what the vehicle holds and that a retry is possible.
    assert failure.field == "uav2.upload" and failure.restored is restored
    if fault.mode == "nack":
        assert failure.result == MAV_MISSION_ERROR and failure.seq == 5
        assert "MAV_MISSION_ERROR" in failure.message
        assert "uploaded again and verified: the autopilot holds it" in failure.message
        assert stored[0] != held and stored[-1] == held  # a mix, then the old one again
    else:
        assert "stopped requesting items" in failure.message
        # every transfer attempt and the restore's met the silence
        assert vehicle.server.faulted == FAST.transfer_attempts + 1 and not stored
    assert f"the last mission verified on it is {old[1].fingerprint}" in failure.message
    assert "retry the upload" in failure.message
    assert up.last_good is old[1] and up.last_error is failure
    # The relay flies on with the old mission: same items, MISSION_CURRENT moving on.
    assert vehicle.mission == held
    assert vehicle.armed and vehicle.mode == "AUTO"
    wait_for(lambda: vehicle.current > max(at_failure, 5), 20.0, "UAV 2 on to its next item")
    assert vehicle.mission == held
    vehicle.fail_uploads(None)
    assert up.verify(old[1]) == []  # downloads as it was
    _retry_and_switch(ups, new, vehicle, held)


def test_an_ardupilot_left_with_a_mix_is_said_so(airborne):
    """The vehicle writes items as they arrive and refuses the restore too: it holds a mix
    of the two missions, and the error says so (hold or take control)."""
    fleet, ups, old, new = airborne
    vehicle, up = fleet.vehicles[1], ups[1]
    held = vehicle.mission
    vehicle.fail_uploads(UploadFault(5, "nack", partial=True))
    # Shorter than the old one: the failed restore (items 0-5 of the old mission written
    # again) leaves the old mission cut to the new count, not the old mission.
    shorter = dataclasses.replace(new[1], items=new[1].items[:10])
    with pytest.raises(MissionRejectedError) as err:
        up.upload(shorter)
    assert err.value.restored is False
    assert "may now hold a mix of the old and the new mission" in err.value.message
    assert "hold or take control" in err.value.message
    assert vehicle.mission != held and len(vehicle.mission) == 10
    assert up.last_good is old[1]
    vehicle.fail_uploads(None)
    _retry_and_switch(ups, new, vehicle, held)


def _record_stores(vehicle) -> list:
    """Every mission the vehicle stores from now on (accepted or written by a fault)."""
    stored: list = []
    keep = vehicle.server.on_stored

    def on_stored(items):
        stored.append(items)
        keep(items)

    vehicle.server.on_stored = on_stored
    return stored


def _retry_and_switch(ups, new, vehicle, held) -> None:
    """The fault gone, a retry uploads and the switch puts both relays on the new missions."""
    for u, mission in zip(ups, new, strict=True):
        assert u.upload(mission).verified and u.last_good is mission
    report = switch_missions(ups, new)
    assert sorted(report.acked_at_s) == [1, 2]
    assert len(vehicle.mission) == new[1].count and vehicle.mission != held
    assert vehicle.current > int(new[1].hold_seq or 0)


SITL = Path(__file__).resolve().parents[1].parent / "shared" / "sitl"


@pytest.mark.skipif(
    not (SITL / "run-copter").is_file(), reason=f"ArduCopter SITL not found at {SITL}"
)
def test_arducopter_refusing_an_item_mid_upload_gets_its_old_mission_back(tmp_path):
    """The real autopilot (ArduCopter SITL, ../shared/sitl): it writes each item as it
    arrives, so an upload it refuses at item 8 (an unknown command, MAV_MISSION_UNSUPPORTED)
    leaves it a mix of the two missions; our uploader puts the last verified mission back.
    Without that (``restore_last_good`` off) it holds the new count of mixed items."""
    plan = parse_plan(demo_plan())
    old = build_missions(plan, ORIGIN, "ardupilot", resample_s=0.5)[1]
    new = build_missions(parse_plan(shifted_plan()), ORIGIN, "ardupilot", resample_s=0.5)[1]
    items = list(new.items[: old.count - 4])
    items[8] = dataclasses.replace(items[8], command=31999)
    bad = dataclasses.replace(new, items=tuple(items))
    n = free_instance("ardupilot", range(8, 40))
    vehicle = start_vehicle(SITL, "ardupilot", n, home_of(plan, ORIGIN)[1], tmp_path)
    link = None
    try:
        link = open_link(vehicle)
        up = MissionUploader(link, vehicle.system_id, uav=2)
        upload_when_ready(up, old)
        with pytest.raises(MissionRejectedError) as err:
            up.upload(bad)
        assert err.value.result_name == "MAV_MISSION_UNSUPPORTED" and err.value.seq == 8
        assert err.value.restored is True and "the autopilot holds it" in err.value.message
        assert up.last_good is old and up.verify(old) == []
        plain = MissionUploader(
            link, vehicle.system_id, uav=2, settings=ProtocolSettings(restore_last_good=False)
        )
        plain.last_good = old
        with pytest.raises(MissionRejectedError) as err:
            plain.upload(bad)
        assert err.value.restored is None
        assert "may now hold a partial or old mission" in err.value.message
        held = plain.download()
        assert len(held) == bad.count and plain.verify(old) != []  # a mix, not the old one
    finally:
        if link is not None:
            link.close()
        vehicle.stop()


def test_a_later_switch_cancels_a_pending_deferred_release(airborne):
    """A relay switched to wait at its hold (its new plan's ``start_delay_s``) and switched
    again before that release is due stays on the second switch's item: the first switch's
    background release must not set its item on the mission the relay flies by then (it
    sent a relay straight through a building after two switches during the take-off)."""
    fleet, ups, old, new = airborne
    vehicle = fleet.vehicles[1]
    delay_s = 4.0
    for up, mission in zip(ups, new, strict=True):
        assert up.upload(mission).verified
    t_first = time.monotonic()
    switch_missions(ups, [new[0], dataclasses.replace(new[1], start_delay_s=delay_s)])
    # The second switch (the old missions, UAV 2 sent two items past the item after its
    # hold) comes before UAV 2's first release is due.
    skipped = dataclasses.replace(old[1], hold_seq=int(old[1].hold_seq) + 2)
    for up, mission in zip(ups, old, strict=True):
        assert up.upload(mission).verified
    assert time.monotonic() - t_first < delay_s - 0.5
    switch_missions(ups, [old[0], skipped])
    target = int(skipped.hold_seq) + 1
    wait_for(lambda: vehicle.current >= target, 5.0, "UAV 2 on the second switch's item")
    seen = []
    while time.monotonic() < t_first + delay_s + 1.5:
        seen.append(vehicle.current)
        time.sleep(0.02)
    assert min(seen) >= target, f"UAV 2 was set back to item {min(seen)} (< {target})"
