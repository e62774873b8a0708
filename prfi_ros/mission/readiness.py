"""Is a vehicle ready to arm? GPS fix, estimator, pre-arm checks, from its own telemetry.

Both autopilots report what they know: ``GPS_RAW_INT.fix_type`` (3 = 3-D fix), the pre-arm
bit of ``SYS_STATUS`` (``MAV_SYS_STATUS_PREARM_CHECK``: present and healthy once the checks
pass) and, on ArduPilot, ``EKF_STATUS_REPORT`` flags. :func:`wait_ready` waits, bounded, until
every signal the vehicle sends says ready; a vehicle that sends none of them (a stand-in, a
minimal autopilot) is left to the arming command to decide. Why a vehicle is not ready is in
its own words: the ``STATUSTEXT`` lines it sent meanwhile ("Arm: EKF attitude is bad").
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from prfi_ros.mission.link import MavLink
from prfi_ros.mission.telemetry import request_messages

MAV_SYS_STATUS_PREARM_CHECK = 0x10000000
GPS_FIX_3D = 3
#: EKF_STATUS_REPORT flags a flight needs: attitude, horizontal velocity, vertical velocity,
#: absolute horizontal and vertical position.
EKF_NEEDED = 1 | 2 | 4 | 16 | 32
EKF_CONST_POS_MODE = 128
EKF_UNINITIALIZED = 1024
READINESS_MESSAGES = ["GPS_RAW_INT", "SYS_STATUS", "EKF_STATUS_REPORT"]


@dataclass
class Readiness:
    """What the vehicle last said: ``None`` = it never said."""

    gps_fix: int | None = None
    prearm_ok: bool | None = None
    ekf_ok: bool | None = None
    texts: list[str] = field(default_factory=list)

    @property
    def seen(self) -> bool:
        """True if the vehicle sent any readiness telemetry."""
        return any(v is not None for v in (self.gps_fix, self.prearm_ok, self.ekf_ok))

    @property
    def ready(self) -> bool:
        """True if every signal the vehicle sends says ready."""
        return (
            (self.gps_fix is None or self.gps_fix >= GPS_FIX_3D)
            and self.prearm_ok is not False
            and self.ekf_ok is not False
        )

    def missing(self) -> str:
        """What is not ready yet, in words (with the vehicle's last messages)."""
        parts = []
        if self.gps_fix is not None and self.gps_fix < GPS_FIX_3D:
            parts.append(f"GPS fix type {self.gps_fix} (needs 3-D, 3)")
        if self.ekf_ok is False:
            parts.append("EKF position estimate not ready")
        if self.prearm_ok is False:
            parts.append("pre-arm checks failing")
        if self.texts:
            parts.append("the autopilot says: " + " / ".join(dict.fromkeys(self.texts[-3:])))
        return "; ".join(parts) or "no reason given"

    def update(self, msg: Any) -> None:
        """Take one telemetry message into account."""
        kind = msg.get_type()
        if kind == "GPS_RAW_INT":
            self.gps_fix = int(msg.fix_type)
        elif kind == "SYS_STATUS":
            if msg.onboard_control_sensors_present & MAV_SYS_STATUS_PREARM_CHECK:
                self.prearm_ok = bool(
                    msg.onboard_control_sensors_health & MAV_SYS_STATUS_PREARM_CHECK
                )
        elif kind == "EKF_STATUS_REPORT":
            flags = int(msg.flags)
            self.ekf_ok = flags & EKF_NEEDED == EKF_NEEDED and not flags & (
                EKF_CONST_POS_MODE | EKF_UNINITIALIZED
            )


#: Without any readiness telemetry within this long, the vehicle's readiness is "not known".
READY_GRACE_S = 1.5
#: Messages the readiness wait asks for (ArduPilot streams only what a GCS asks for):
#: SYS_STATUS, GPS_RAW_INT, MISSION_CURRENT, GLOBAL_POSITION_INT, EKF_STATUS_REPORT.
STREAMS = (1, 24, 42, 33, 193)


def request_streams(link: MavLink, system: int, rate_hz: float = 4.0) -> None:
    """Ask ``system`` to send the readiness and progress messages at ``rate_hz``."""
    request_messages(link, system, dict.fromkeys(STREAMS, rate_hz))


def wait_ready(
    vehicles: Sequence[tuple[MavLink, int]], timeout_s: float, *, grace_s: float = READY_GRACE_S
) -> list[Readiness]:
    """Wait up to ``timeout_s`` until every ``(link, system)`` is ready; what each said.

    A vehicle that sends no readiness telemetry within ``grace_s`` is "not known"
    (:attr:`Readiness.seen` False): the caller lets the arming command decide.
    """
    states = [Readiness() for _ in vehicles]
    start = time.monotonic()
    deadline = start + timeout_s
    for link, system in vehicles:
        request_streams(link, system)
    heard: list[set[str]] = [set() for _ in vehicles]

    def done(i: int) -> bool:
        state = states[i]
        late = time.monotonic() - start > grace_s
        if not state.seen:
            return late
        return state.ready and ("SYS_STATUS" in heard[i] or late)

    while time.monotonic() < deadline and not all(done(i) for i in range(len(vehicles))):
        for i, (link, system) in enumerate(vehicles):
            if done(i):
                continue
            msg = link.recv(
                READINESS_MESSAGES,
                min(deadline, time.monotonic() + 0.05),
                lambda m, system=system: m.get_srcSystem() == system,
            )
            if msg is not None:
                states[i].update(msg)
                heard[i].add(msg.get_type())
    for state, (link, system) in zip(states, vehicles, strict=True):
        state.texts = link.texts_since(system, start)
    return states
