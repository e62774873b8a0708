"""Against the real autopilots: ArduCopter and PX4 SITL fly a short two-relay plan on time.

The vehicles are ArduPilot's and PX4's own flight code in software-in-the-loop builds,
started with ``../shared/sitl/run-copter`` and ``run-px4`` (beside the repository; the
tests skip, saying so, where that folder is absent). Two vehicles per autopilot boot
together (about 40 s to a GPS fix and a good EKF), take the missions through the same
upload and start as ``prfi mission start --confirm`` (readiness, parameters, arm, take-off
to the safe height, hold, synchronised release), and their positions, recorded at 10 Hz
from the release, are compared with the flown path at the same time. Every wait is
bounded; the vehicles are killed in the fixture's teardown; each has a fresh work folder.
"""

from __future__ import annotations

import contextlib
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from prfi_ros.mission import (
    MissionOptions,
    Origin,
    StartError,
    build_missions,
    parse_plan,
)
from prfi_ros.mission.flight_path import flight_path
from prfi_ros.mission.readiness import wait_ready
from prfi_ros.mission.sitl import (
    fly,
    free_instance,
    home_of,
    open_link,
    start_vehicle,
    upload_when_ready,
)
from prfi_ros.mission.telemetry import record
from prfi_ros.mission.timed import begin_timed
from prfi_ros.mission.uploader import MissionUploader

SITL = Path(__file__).resolve().parents[1].parent / "shared" / "sitl"
ORIGIN = Origin(-35.363261, 149.165230, 584.0)
#: A short two-relay plan from one take-off point (5, 5, 0): UAV 1 climbs and goes north,
#: UAV 2 climbs higher and goes east then north-east; 2 m/s at most; about 22 s.
PLAN = {
    "status": "success",
    "error_code": 0,
    "message": "short SITL plan",
    "trajectories": [
        [
            {"t": 0.0, "x": 5, "y": 5, "z": 0},
            {"t": 6.0, "x": 5, "y": 10, "z": 10},
            {"t": 16.0, "x": 5, "y": 28, "z": 10},
        ],
        [
            {"t": 0.0, "x": 5, "y": 5, "z": 0},
            {"t": 8.0, "x": 12, "y": 5, "z": 14},
            {"t": 14.0, "x": 23, "y": 5, "z": 14},
            {"t": 22.0, "x": 33, "y": 15, "z": 14},
        ],
    ],
}

pytestmark = pytest.mark.skipif(
    not (SITL / "run-copter").exists() or not (SITL / "run-px4").exists(),
    reason=f"no SITL autopilots beside the repository ({SITL} has no run-copter/run-px4)",
)


@pytest.fixture(scope="module")
def vehicles(tmp_path_factory):
    """Two ArduCopter and two PX4 vehicles, and one more ArduCopter for the stopped flight,
    booting together; killed at the end."""
    plan = parse_plan(PLAN)
    started = {"ardupilot": [], "px4": [], "stopped": []}
    try:
        for autopilot in ("ardupilot", "px4"):
            taken: list[int] = []
            for home in home_of(plan, ORIGIN):
                # PX4 knows instances 0..9 only (0-5 are used by hand on this machine)
                candidates = range(6, 10) if autopilot == "px4" else range(8, 40)
                n = free_instance(autopilot, candidates, taken)
                taken.append(n)
                work = tmp_path_factory.mktemp(f"{autopilot}{n}")
                started[autopilot].append(start_vehicle(SITL, autopilot, n, home, work))
        taken = [v.instance for v in started["ardupilot"]]
        n = free_instance("ardupilot", range(8, 40), taken)
        work = tmp_path_factory.mktemp(f"stopped{n}")
        started["stopped"].append(
            start_vehicle(SITL, "ardupilot", n, home_of(plan, ORIGIN)[0], work)
        )
        yield started
    finally:
        for group in started.values():
            for v in group:
                v.stop()


def _fly(vehicles, autopilot):
    links = [open_link(v) for v in vehicles[autopilot]]
    try:
        plan = parse_plan(PLAN)
        flight = fly(
            links,
            [v.system_id for v in vehicles[autopilot]],
            plan,
            ORIGIN,
            autopilot,
            options=MissionOptions(takeoff_alt_m=5.0),
            after_end_s=4.0,
            ready_timeout_s=120.0,
            timed=True,
        )
    finally:
        for link in links:
            link.close()
    return plan, flight


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_real_autopilots_fly_the_plan_on_time_in_the_timed_mode(vehicles, autopilot):
    plan, flight = _fly(vehicles, autopilot)
    assert sorted(flight.start.holding_s) == [1, 2]  # both held at 5 m before the release
    for traj, rec in zip(plan.trajectories, flight.recordings, strict=True):
        path = flight_path(traj, 5.0)
        assert len(rec.t) > 10 * path.t[-1] * 0.8  # recorded at about 10 Hz
        gap = np.linalg.norm(path.position_at(rec.t) - rec.xyz, axis=1)
        worst = int(np.argmax(gap))
        # Within a few metres of where the plan is at the same time, throughout (the
        # vehicles accelerate; the plan's speed changes are instantaneous).
        assert gap[worst] < 5.0, f"UAV {traj.uav}: {gap[worst]:.2f} m off at {rec.t[worst]:.1f} s"
        # And it got there: at the end it holds the plan's final position.
        np.testing.assert_allclose(rec.xyz[-1], path.xyz[-1], atol=1.5)
        # Never much faster than the plan's fastest leg (the timed mode caps the speed).
        fastest = flight.missions[traj.uav - 1].speed_limit_mps
        speed = np.linalg.norm(rec.velocity, axis=1)
        assert speed.max() < fastest + 0.3, f"UAV {traj.uav} flew {speed.max():.2f} m/s"


def test_a_refused_arm_says_the_autopilot_s_reason(tmp_path):
    """Right after boot ArduCopter refuses to arm (no GPS fix / EKF yet): the start fails,
    naming the reason the autopilot gave in its STATUSTEXT, and nothing flies."""
    plan = parse_plan(PLAN)
    n = free_instance("ardupilot", range(8, 40))
    vehicle = start_vehicle(SITL, "ardupilot", n, home_of(plan, ORIGIN)[0], tmp_path)
    link = None
    try:
        link = open_link(vehicle)
        from prfi_ros.mission import start_missions

        mission = build_missions(plan, ORIGIN, "ardupilot")[0]
        up = MissionUploader(link, vehicle.system_id, uav=1)
        # Just booted, ArduCopter refuses missions for a few seconds (NO_SPACE): retry.
        upload_when_ready(up, mission, timeout_s=25.0)
        t0 = time.monotonic()
        with pytest.raises(StartError) as err:
            start_missions([up], [mission], ready_timeout_s=3.0)
        assert time.monotonic() - t0 < 30.0
        assert "refused to arm" in err.value.message
        assert "the autopilot says" in err.value.message or "not ready" in err.value.message
        assert err.value.started == ()
    finally:
        if link is not None:
            with contextlib.suppress(Exception):
                link.close()
        vehicle.stop()


def test_a_stopped_timed_flight_goes_on_with_its_mission(vehicles):
    """The fallback on a real autopilot: 5 s into a timed flight the streaming stops (as on
    a link loss, or a bridge shut down): the relay is given its mission back
    (DO_CHANGE_SPEED, MISSION_SET_CURRENT to the next corner, AUTO) and flies the rest of
    it by itself, to its final loiter."""
    vehicle = vehicles["stopped"][0]
    plan = parse_plan(PLAN)
    link = open_link(vehicle)
    try:
        up = MissionUploader(link, vehicle.system_id, uav=1)
        up.connect(timeout_s=120.0)
        wait_ready([(link, vehicle.system_id)], 120.0)
        mission = build_missions(plan, ORIGIN, "ardupilot")[0]
        up.upload(mission)
        flight = begin_timed([up], [mission], [plan.trajectories[0]], ready_timeout_s=120.0)
        timer = threading.Timer(5.0 + flight.followers[0].control.lead_total_s, flight.stop.set)
        timer.start()
        report = flight.run()
        timer.join()
        assert flight.stopped_at_s == pytest.approx(5.0, abs=0.5)
        assert report.recordings[0].t[-1] < 6.0  # the streaming ended there
        # From then on the mission flies it: to its final loiter (the plan's end point).
        path = flight_path(plan.trajectories[0], 5.0)
        until = time.monotonic() + path.t[-1] - flight.stopped_at_s + 15.0
        after = record([(link, vehicle.system_id)], ORIGIN, until)[0]
        assert len(after.t) > 50
        gap = np.linalg.norm(after.xyz - path.xyz[-1], axis=1)
        assert gap[-1] < 1.5, f"{gap[-1]:.2f} m from the final point at the end"
        moving = np.linalg.norm(after.velocity, axis=1)
        assert moving.max() > 1.0  # it did fly on, not hold where it was stopped
    finally:
        link.close()
