"""The simulated relay vehicle (prfi_ros.mission.sim_vehicle) against our own MAVLink code.

The vehicle is a stand-in for ArduCopter / PX4 SITL (which fly the same start path in
test_mission_sitl.py): a point mass with speed, climb-rate and acceleration limits behind a
real MAVLink endpoint on loopback. Here our uploader, start and telemetry code talk to it
over UDP and TCP, and its flights are checked against the plans they come from. Flights run
at a simulation speed-up, so each test takes a few seconds.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import time

import numpy as np
import pytest

from prfi_ros.mission import (
    MissionUploader,
    Origin,
    ProtocolSettings,
    StartError,
    build_missions,
    parse_plan,
    start_missions,
)
from prfi_ros.mission.errors import MissionConfigError, MissionRejectedError
from prfi_ros.mission.flight_path import flight_path
from prfi_ros.mission.link import MavLink
from prfi_ros.mission.sim_fleet import start_fleet
from prfi_ros.mission.sim_protocol import MAV_MISSION_UNSUPPORTED_FRAME
from prfi_ros.mission.sim_vehicle import SimConfig, SimVehicle
from prfi_ros.mission.sitl import home_of
from prfi_ros.mission.start import command_long
from prfi_ros.mission.telemetry import position_row, recording_from_rows, request_position
from prfi_ros.mission.testing import demo_plan
from prfi_ros.mission.timed import _set_mode

ORIGIN = Origin(47.397742, 8.545594, 488.0)
FAST = ProtocolSettings(count_timeout_s=0.3, item_timeout_s=0.2, request_timeout_s=1.0)
SPEEDUP = 4.0


def _uploaders(fleet):
    return [
        MissionUploader(c, s, uav=k, settings=FAST)
        for k, (c, s) in enumerate(zip(fleet.connections, fleet.system_ids, strict=True), start=1)
    ]


@pytest.fixture
def demo(request):
    """The demo plan, its missions (ArduPilot, or the autopilot the test is parametrized
    with) and a two-vehicle fleet of that flavour at its take-off points."""
    autopilot = getattr(request, "param", "ardupilot")
    plan = parse_plan(demo_plan())
    missions = build_missions(plan, ORIGIN, autopilot)
    config = SimConfig(autopilot=autopilot, speedup=SPEEDUP)
    with start_fleet(2, homes=home_of(plan, ORIGIN), config=config) as fleet:
        uploaders = _uploaders(fleet)
        yield plan, missions, fleet, uploaders
        for up in uploaders:
            up.close()


def test_upload_and_download_speak_ardupilot(demo):
    """Items come back as ArduCopter stores them (home at 0, legacy requests) and verify."""
    _, missions, fleet, uploaders = demo
    report = uploaders[0].upload(missions[0])
    assert report.verified and report.final_ack
    assert report.legacy_requests == missions[0].count  # ArduPilot asks with MISSION_REQUEST
    held = fleet.vehicles[0].mission
    assert len(held) == missions[0].count
    home = fleet.vehicles[0].home
    assert held[0].x == round(home.lat_deg * 1e7) and held[0].y == round(home.lon_deg * 1e7)
    assert {it.frame for it in held[1:] if it.command == 16} == {3}  # stored as frame 3
    assert uploaders[0].verify(missions[0]) == []


def test_px4_flavour_refuses_a_speed_change_outside_the_mission_frame():
    """PX4 takes DO_CHANGE_SPEED only in MAV_FRAME_MISSION; the old mission stays."""
    plan = parse_plan(demo_plan())
    good = build_missions(plan, ORIGIN, "px4")[0]
    bad_items = tuple(
        dataclasses.replace(it, frame=3) if it.command == 178 else it for it in good.items
    )
    bad = dataclasses.replace(good, items=bad_items)
    with SimVehicle(1, home_of(plan, ORIGIN)[0], SimConfig(autopilot="px4")) as vehicle:
        up = MissionUploader(vehicle.connection, 1, uav=1, settings=FAST)
        try:
            up.upload(good)
            with pytest.raises(MissionRejectedError) as err:
                up.upload(bad)
            assert err.value.result == MAV_MISSION_UNSUPPORTED_FRAME
            assert up.verify(good) == [] and len(vehicle.mission) == good.count
            assert up.autopilot.autopilot == 12
        finally:
            up.close()


def _record(fleet, links, seconds):
    """GLOBAL_POSITION_INT rows (10 Hz, t = the vehicle's simulation time) and the
    MISSION_ITEM_REACHED seqs per vehicle, for ``seconds`` wall-clock s."""
    rows = [[] for _ in links]
    reached = [[] for _ in links]
    for link, system in zip(links, fleet.system_ids, strict=True):
        request_position(link, system, 10.0)
    t0 = time.monotonic()
    end = t0 + seconds
    while time.monotonic() < end:
        for k, (link, system) in enumerate(zip(links, fleet.system_ids, strict=True)):
            msg = link.recv(
                ["GLOBAL_POSITION_INT", "MISSION_ITEM_REACHED"],
                min(end, time.monotonic() + 0.05),
                lambda m, system=system: m.get_srcSystem() == system,
            )
            if msg is None:
                continue
            if msg.get_type() == "MISSION_ITEM_REACHED":
                reached[k].append(msg.seq)
            else:
                rows[k].append(position_row(msg, msg.time_boot_ms / 1000.0))
    return rows, reached


@pytest.mark.parametrize("demo", ["ardupilot", "px4"], indirect=True)
def test_start_and_fly_the_demo_plan(demo):
    """Our upload and start (take-off, hold, synchronised release) fly the plan: positions
    follow the flown path as closely as ArduCopter SITL follows it, every waypoint is
    passed, speeds stay within the commanded ones, and each relay ends holding its final
    position about when the plan ends."""
    plan, missions, fleet, uploaders = demo
    for up, mission in zip(uploaders, missions, strict=True):
        up.upload(mission)
    statuses = []
    report = start_missions(
        uploaders, missions, on_status=lambda uav, text: statuses.append((uav, text))
    )
    assert sorted(report.armed) == [1, 2] and sorted(report.acked_at_s) == [1, 2]
    assert all(v.armed and v.mode == v.flavour.mission_mode for v in fleet.vehicles)
    span = max(m.end_time_s for m in missions) + 4.0
    rows, reached = _record(fleet, [up.link for up in uploaders], span / SPEEDUP)
    for k, mission in enumerate(missions):
        vehicle = fleet.vehicles[k]
        # Released (left the hold) at this simulation time; start delays are wall-clock
        # in the start path, so plan time counts from each relay's own release.
        released = next(t for t, seq in vehicle.flight.set_current_log if seq > mission.hold_seq)
        rec = recording_from_rows(rows[k], ORIGIN)
        assert len(rec.t) > 20
        t = rec.t - released + mission.start_delay_s
        path = flight_path(plan.trajectories[k], mission.takeoff_alt_m, mission.ground_z_m)
        planned = path.position_at(np.clip(t, 0.0, path.t[-1]))
        lag = np.linalg.norm(rec.xyz - planned, axis=1)
        # ArduCopter SITL flies these missions up to 9.2 m from the plan (docs/MISSION.md):
        # each start from a hover and each corner costs time the mission cannot make up.
        assert lag.max() < 12.0, f"UAV {k + 1} is {lag.max():.1f} m from the plan"
        arrived = t[np.flatnonzero(np.linalg.norm(rec.xyz - path.xyz[-1], axis=1) < 0.3)[0]]
        assert path.t[-1] - 1.0 < arrived < path.t[-1] + 5.0  # SITL: T_c 2.5 s late
        waypoints = [it.seq for it in mission.items if it.command == 16 and it.frame != 0]
        assert reached[k] == waypoints  # every waypoint reached, in order
        assert np.linalg.norm(rec.xyz[-1] - path.xyz[-1]) < 0.3
        speed = np.linalg.norm(rec.velocity[:, :2], axis=1)
        assert speed.max() <= mission.speed_limit_mps + 0.05


def test_readiness_and_refusals_are_the_autopilots_words():
    """Before its GPS/EKF is ready the vehicle refuses to arm with a STATUSTEXT reason, and
    the start path passes that reason on; once ready it arms."""
    plan = parse_plan(demo_plan())
    mission = build_missions(plan, ORIGIN, "ardupilot")[:1]
    config = SimConfig(ready_after_s=60.0)
    with SimVehicle(1, home_of(plan, ORIGIN)[0], config) as vehicle:
        up = MissionUploader(vehicle.connection, 1, uav=1, settings=FAST)
        try:
            up.upload(mission[0])
            with pytest.raises(StartError) as err:
                start_missions([up], mission, ready_timeout_s=1.0, command_timeout_s=0.3)
            assert "waiting for GPS fix and EKF position" in err.value.message
            assert not vehicle.armed
            vehicle.flight.ready_after_s = 0.0
            report = start_missions([up], mission, release=False, ready_timeout_s=5.0)
            assert report.armed == [1] and vehicle.armed
        finally:
            up.close()


def test_guided_velocity_then_timeout_and_mission_set_current(demo):
    """GUIDED: a velocity target moves the vehicle until GUID_TIMEOUT, then it stops;
    MISSION_SET_CURRENT in AUTO jumps to that item at once (MISSION_CURRENT says so)."""
    _, missions, fleet, uploaders = demo
    up = uploaders[0]
    up.upload(missions[0])
    start_missions([up], missions[:1], release=False)
    vehicle = fleet.vehicles[0]
    assert _set_mode(up, "timed")[0] == 0 and vehicle.mode == "GUIDED"
    before = vehicle.position_local()
    sent = time.monotonic()
    while time.monotonic() - sent < 0.4:  # 2 s of simulation time at 2 m/s east
        up.link.mav.set_position_target_local_ned_send(
            0, 1, 1, 1, 0b110111000111, 0, 0, 0, 0, 2.0, 0, 0, 0, 0, 0, 0
        )
        time.sleep(0.05)
    time.sleep(7.0 / SPEEDUP)  # past GUID_TIMEOUT (3 s) and the braking
    moved = vehicle.position_local() - before
    assert 2.0 < moved[0] < 15.0 and abs(moved[1]) < 0.5
    still = vehicle.position_local()
    time.sleep(1.0)
    assert np.linalg.norm(vehicle.position_local() - still) < 0.05
    assert _set_mode(up, "mission")[0] == 0 and vehicle.mode == "AUTO"
    last = missions[0].count - 1
    up.link.mav.mission_set_current_send(1, 1, last)
    msg = up.link.recv(["MISSION_CURRENT"], time.monotonic() + 2.0, lambda m: m.seq == last)
    assert msg is not None and vehicle.current == last
    assert command_long(up, 224, [9999.0], timeout_s=0.5, retries=0) == 4  # no such item


def test_link_down_silences_the_vehicle_and_it_comes_back():
    with SimVehicle(3, (47.397742, 8.545594, 488.0), tcp=True) as vehicle:
        link = MavLink(vehicle.connection)
        try:
            link.heartbeat()
            assert link.wait_autopilot(3, 3.0).autopilot == 3
            vehicle.link_down()
            time.sleep(0.1)
            while link.recv(["HEARTBEAT"], time.monotonic() + 0.05) is not None:
                pass  # drain what was sent before
            assert link.recv(["HEARTBEAT"], time.monotonic() + 2.0) is None
            vehicle.link_down(False)
            assert link.recv(["HEARTBEAT"], time.monotonic() + 2.0) is not None
        finally:
            link.close()


def test_bad_configuration_names_the_field():
    with pytest.raises(MissionConfigError) as err:
        SimConfig(speedup=0)
    assert err.value.field == "speedup"
    with pytest.raises(MissionConfigError) as err:
        SimConfig(autopilot="inav")
    assert err.value.field == "autopilot"
    with pytest.raises(MissionConfigError) as err:
        start_fleet(0)
    assert err.value.field == "count"


def test_sim_fleet_command_serves_heartbeats():
    """``prfi sim-fleet`` runs vehicles on consecutive ports until it is stopped."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "prfi_ros.cli", "sim-fleet", "--count", "2", "--base-port", "0",
         "--duration", "20"],
        stdout=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    try:
        lines = [proc.stdout.readline() for _ in range(2)]
        connections = [line.split(", ")[1] for line in lines]
        assert [line.split(":")[0] for line in lines] == ["UAV 1", "UAV 2"]
        for system, connection in enumerate(connections, start=1):
            link = MavLink(connection)
            try:
                link.heartbeat()
                assert link.wait_autopilot(system, 5.0).system == system
            finally:
                link.close()
    finally:
        proc.terminate()
        proc.wait(timeout=10)
