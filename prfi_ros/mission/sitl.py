"""Real autopilots on loopback for tests and benchmarks: ArduCopter and PX4 SITL vehicles.

The SITL builds live outside the project (a folder with ``run-copter`` and ``run-px4``, see
its README); callers pass that folder. Vehicle n of ArduCopter listens on TCP
127.0.0.1:(5760 + 10 n) (system n + 1); vehicle n of PX4 sends to UDP 127.0.0.1:(14540 + n)
and binds 127.0.0.1:(14580 + n) (system n + 1). :func:`free_instance` picks an instance
whose ports are free, so concurrent runs do not collide. :func:`fly` uploads the plan's
missions, starts them (take-off, hold, synchronised release) and records the flight.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from prfi_ros.mission.builder import MissionOptions, build_missions
from prfi_ros.mission.errors import MissionError, MissionRejectedError
from prfi_ros.mission.geodesy import Origin, enu_to_global
from prfi_ros.mission.items import Mission
from prfi_ros.mission.link import MavLink
from prfi_ros.mission.plan_file import PlanDocument
from prfi_ros.mission.readiness import wait_ready
from prfi_ros.mission.start import StartReport, start_missions
from prfi_ros.mission.telemetry import Recording, record
from prfi_ros.mission.timed import TimedOptions, fly_timed
from prfi_ros.mission.uploader import MissionUploader

SCRIPTS = {"ardupilot": "run-copter", "px4": "run-px4"}


@dataclass
class SitlVehicle:
    """One running SITL vehicle."""

    autopilot: str
    instance: int
    pid: int
    connection: str
    system_id: int
    workdir: Path

    def stop(self, timeout_s: float = 10.0) -> None:
        """Stop it (SIGTERM, then SIGKILL after ``timeout_s``); idempotent."""
        with contextlib.suppress(ProcessLookupError):
            os.kill(self.pid, signal.SIGTERM)
            deadline = time.monotonic() + timeout_s
            while time.monotonic() < deadline:
                os.kill(self.pid, 0)
                time.sleep(0.1)
            os.kill(self.pid, signal.SIGKILL)


def _ports(autopilot: str, n: int) -> list[tuple[int, int]]:
    """(socket type, port) a vehicle of instance ``n`` uses."""
    if autopilot == "ardupilot":
        return [(socket.SOCK_STREAM, 5760 + 10 * n + k) for k in (0, 2)]
    return [(socket.SOCK_DGRAM, 14540 + n), (socket.SOCK_DGRAM, 14580 + n)]


def _free(kind: int, port: int) -> bool:
    with socket.socket(socket.AF_INET, kind) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def free_instance(autopilot: str, candidates: Iterable[int], taken: Iterable[int] = ()) -> int:
    """The first instance number of ``candidates`` (not in ``taken``) whose ports are free.

    PX4 instances must be 0..9: from 10 on, PX4 sends to 14549 whatever the instance."""
    skip = set(taken)
    for n in candidates:
        if n not in skip and all(_free(kind, port) for kind, port in _ports(autopilot, n)):
            return n
    raise RuntimeError(f"no free {autopilot} SITL instance among the candidates")


def start_vehicle(
    sitl_dir: Path, autopilot: str, instance: int, home: tuple[float, float, float], workdir: Path
) -> SitlVehicle:
    """Start one vehicle at ``home`` (lat, lon deg, alt m AMSL) with its files in ``workdir``."""
    script = Path(sitl_dir) / SCRIPTS[autopilot]
    where = f"{home[0]:.8f},{home[1]:.8f}" + (f",{home[2]:.2f}" if autopilot == "ardupilot" else "")
    out = subprocess.run(
        [str(script), str(instance), where, str(workdir)],
        capture_output=True,
        text=True,
        timeout=30,
        check=True,
    ).stdout.split()
    pid = int(out[out.index("pid") + 1])
    if autopilot == "ardupilot":
        connection = f"tcp:127.0.0.1:{5760 + 10 * instance}"
    else:
        connection = f"udpin:127.0.0.1:{14540 + instance}"
    return SitlVehicle(autopilot, instance, pid, connection, instance + 1, Path(workdir))


def open_link(vehicle: SitlVehicle, timeout_s: float = 60.0) -> MavLink:
    """A MAVLink connection to ``vehicle`` on which it has sent a heartbeat.

    ArduCopter's TCP port serves one client and listens only once the vehicle is up: the
    connection is retried (a fresh one every 10 s without a heartbeat) until ``timeout_s``.
    """
    deadline = time.monotonic() + timeout_s
    while True:
        link = None
        try:
            link = MavLink(vehicle.connection, field=f"sitl{vehicle.instance}")
            link.heartbeat()
            link.wait_autopilot(vehicle.system_id, min(10.0, max(deadline - time.monotonic(), 1.0)))
            return link
        except MissionError:
            if link is not None:
                link.close()
            if time.monotonic() > deadline:
                raise
            time.sleep(0.5)


def upload_when_ready(up: MissionUploader, mission: Mission, timeout_s: float = 60.0) -> None:
    """Upload ``mission``, retried every 0.5 s while the vehicle refuses it: just booted,
    ArduCopter answers MISSION_COUNT with MAV_MISSION_NO_SPACE for a few seconds (its
    mission storage is not set up yet)."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            up.upload(mission)
            return
        except MissionRejectedError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.5)


def home_of(plan: PlanDocument, origin: Origin, ground_z_m: float = 0.0) -> list[tuple]:
    """Each relay's take-off point (lat, lon, alt AMSL) from its plan's first waypoint."""
    out = []
    for traj in plan.trajectories:
        x, y, _ = traj.xyz[0]
        lat, lon, _ = enu_to_global([x], [y], [ground_z_m], origin, ground_z_m)
        out.append((int(lat[0]) / 1e7, int(lon[0]) / 1e7, origin.alt_m))
    return out


@dataclass
class Flight:
    """A flown plan: missions, start report, recordings (t = 0 at the release)."""

    missions: list[Mission]
    start: StartReport
    recordings: list[Recording]
    start_command_to_release_s: float
    #: Timed mode: per relay the velocities sent, rows ``(t s, v east, north, up m/s)``,
    #: and how far its clock fell behind real time during the flight (s).
    commands: list[np.ndarray] = field(default_factory=list)
    clock_lag_s: list[float] = field(default_factory=list)
    vehicle_t: list[np.ndarray] = field(default_factory=list)
    #: Timed mode: per relay each sample's time on the plan's clock the flight followed
    #: (:class:`~prfi_ros.mission.timed.PlanClock`).
    plan_t: list[np.ndarray] = field(default_factory=list)


def fly(
    links: Sequence[MavLink],
    systems: Sequence[int],
    plan: PlanDocument,
    origin: Origin,
    autopilot: str,
    *,
    options: MissionOptions | None = None,
    after_end_s: float = 5.0,
    ready_timeout_s: float = 90.0,
    on_status: Callable[[int, str], None] | None = None,
    timed: bool = False,
    timed_options: TimedOptions | None = None,
) -> Flight:
    """Upload, start and record: the plan's missions on ``links`` (relay k on ``links[k]``);
    ``timed``: the timed mode (:func:`~prfi_ros.mission.timed.fly_timed`) instead of the
    missions alone (``timed_options``: its settings; the speed limit is the plan's)."""
    missions = build_missions(plan, origin, autopilot, options=options or MissionOptions())
    uploaders = [
        MissionUploader(link, system, uav=k)
        for k, (link, system) in enumerate(zip(links, systems, strict=True), start=1)
    ]
    # A vehicle that has just booted refuses missions (ArduCopter: NO_SPACE) and arming:
    # wait (bounded) until every one is ready, as an operator would, then upload.
    for up in uploaders:  # a vehicle still booting sends no heartbeat yet
        up.connect(timeout_s=ready_timeout_s)
    wait_ready(list(zip(links, systems, strict=True)), ready_timeout_s)
    for up, mission in zip(uploaders, missions, strict=True):
        up.upload(mission)
    commanded = time.monotonic()
    if timed:
        flown = fly_timed(
            uploaders,
            missions,
            plan.trajectories,
            options=replace(
                timed_options or TimedOptions(),
                after_end_s=after_end_s,
                speed_limit_mps=plan.extra.get("v_max_mps"),
            ),
            on_status=on_status,
            ready_timeout_s=ready_timeout_s,
        )
        return Flight(
            missions,
            flown.start,
            flown.recordings,
            flown.release_monotonic - commanded,
            flown.commands,
            flown.clock_lag_s,
            flown.vehicle_t,
            flown.plan_t,
        )
    report = start_missions(
        uploaders, missions, ready_timeout_s=ready_timeout_s, on_status=on_status
    )
    t0 = report.release_monotonic or time.monotonic()
    end = t0 + max(m.end_time_s for m in missions) + after_end_s
    recordings = record(list(zip(links, systems, strict=True)), origin, end, t0=t0)
    return Flight(missions, report, recordings, t0 - commanded)
