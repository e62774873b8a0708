"""An in-flight replacement upload that fails mid-transfer leaves the relay on its old mission.

The relays are simulated vehicles (prfi_ros.mission.sim_vehicle, the stand-in for
ArduCopter SITL; ArduPilot flavour) on loopback UDP, flying the demo plan's missions after
our own upload and start. A replacement upload is then made to fail on purpose with the
vehicle's test fault (``SimVehicle.fail_uploads``: an error ACK, or silence, after a given
item). The relay must fly on with its previous mission (MISSION_CURRENT moving on through
its items, the same items held), the uploader must raise a coded error and keep the last
good mission, and a retry once the fault is gone must upload and switch.

The bridge's own path over DDS (``switch_missions``) is in
test_nodes_bridge_failed_switch.py.
"""

from __future__ import annotations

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
from prfi_ros.mission.sitl import home_of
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
    ("mode", "error"), [("nack", MissionRejectedError), ("silent", MissionTimeoutError)]
)
def test_a_failed_replacement_keeps_the_relay_on_its_old_mission(airborne, mode, error):
    fleet, ups, old, new = airborne
    vehicle, up = fleet.vehicles[1], ups[1]
    held = vehicle.mission
    assert len(held) == old[1].count and up.last_good is old[1]
    vehicle.fail_uploads(UploadFault(after_item=5, mode=mode))
    at_failure = vehicle.current
    with pytest.raises(error) as err:
        up.upload(new[1])
    failure = err.value
    # A coded error that says what the vehicle holds and that a retry is possible.
    assert failure.field == "uav2.upload"
    if mode == "nack":
        assert failure.result == MAV_MISSION_ERROR and failure.seq == 5
        assert "MAV_MISSION_ERROR" in failure.message
    else:
        assert "stopped requesting items" in failure.message
        assert vehicle.server.faulted == FAST.transfer_attempts  # each restart failed too
    assert f"the last mission verified on it is {old[1].fingerprint}" in failure.message
    assert "retry the upload" in failure.message
    assert up.last_good is old[1] and up.last_error is failure
    # The relay flies on with the old mission: same items, MISSION_CURRENT moving on.
    assert vehicle.mission == held
    assert vehicle.armed and vehicle.mode == "AUTO"
    wait_for(lambda: vehicle.current > max(at_failure, 5), 20.0, "UAV 2 on to its next item")
    assert vehicle.mission == held
    assert up.verify(old[1]) == []  # downloads as it was
    # The fault gone, a retry uploads and the switch puts both relays on the new missions.
    vehicle.fail_uploads(None)
    for u, mission in zip(ups, new, strict=True):
        assert u.upload(mission).verified and u.last_good is mission
    report = switch_missions(ups, new)
    assert sorted(report.acked_at_s) == [1, 2]
    assert len(vehicle.mission) == new[1].count and vehicle.mission != held
    assert vehicle.current > int(new[1].hold_seq or 0)
