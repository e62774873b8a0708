"""What each vehicle last said over MAVLink: heartbeat, position, mission progress, texts.

:class:`TelemetryMonitor` hooks into one :class:`~prfi_ros.mission.link.MavLink` (a
pymavlink message hook) and keeps a :class:`VehicleState` per autopilot system heard, from
HEARTBEAT, GLOBAL_POSITION_INT, MISSION_CURRENT, MISSION_ITEM_REACHED, STATUSTEXT,
SYS_STATUS and GPS_RAW_INT. The hook sees every message parsed on the link, whoever reads
it: an upload or a start holding the link, or a
:class:`~prfi_ros.mission.link_reader.LinkReader` while the link is idle. A vehicle whose
heartbeat has been silent for longer than a timeout is *lost* (:func:`link_state`).

>>> mode_name(3, 4), mode_name(12, (4 << 16) | (4 << 24)), mode_name(0, 7)
('GUIDED', 'AUTO.MISSION', 'mode 7')
"""

from __future__ import annotations

import copy
import math
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from prfi_ros.geodetic import GeoPoint
from prfi_ros.mission.geodesy import global_to_enu
from prfi_ros.mission.link import MAV_AUTOPILOT_INVALID, MAV_TYPE_GCS, MavLink
from prfi_ros.mission.sim_flavours import FLAVOURS

LINK_NONE, LINK_OK, LINK_LOST = 0, 1, 2
MAV_MODE_FLAG_SAFETY_ARMED = 128
#: GLOBAL_POSITION_INT.hdg when the heading is not known.
HEADING_UNKNOWN = 65535
MESSAGES = frozenset(
    {
        "HEARTBEAT",
        "GLOBAL_POSITION_INT",
        "MISSION_CURRENT",
        "MISSION_ITEM_REACHED",
        "STATUSTEXT",
        "SYS_STATUS",
        "GPS_RAW_INT",
    }
)
_NAMED = {flavour.mav_autopilot: flavour for flavour in FLAVOURS.values()}


def mode_name(autopilot: int, custom_mode: int) -> str:
    """The flight mode's name (ArduCopter and PX4 numbers), else ``mode N``."""
    flavour = _NAMED.get(int(autopilot))
    name = flavour.mode_name(int(custom_mode)) if flavour is not None else None
    return name or f"mode {int(custom_mode)}"


@dataclass
class VehicleState:
    """One autopilot's latest telemetry (``None`` / -1 / NaN: not heard). Times are
    ``time.monotonic()`` s; positions degrees x 1e7 and metres, velocities m/s NED."""

    system: int
    heartbeat_at: float | None = None
    autopilot: int = 0
    vehicle_type: int = 0
    armed: bool = False
    custom_mode: int = 0
    mode: str = ""
    system_status: int = 0
    position_at: float | None = None
    lat_e7: int = 0
    lon_e7: int = 0
    alt_m: float = math.nan  # AMSL
    relative_alt_m: float = math.nan  # above home
    velocity_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
    heading_deg: float | None = None
    mission_current: int = -1
    mission_total: int = -1
    last_reached: int = -1
    gps_fix: int = -1
    battery_remaining: float = -1.0  # 0..1
    battery_voltage_v: float = math.nan
    statustext: str = ""
    statustext_severity: int = 0
    statustext_at: float | None = None

    def heartbeat_age(self, now: float | None = None) -> float:
        """Seconds since the last heartbeat (-1: never heard)."""
        if self.heartbeat_at is None:
            return -1.0
        return (time.monotonic() if now is None else now) - self.heartbeat_at

    def link_state(self, timeout_s: float, now: float | None = None) -> int:
        """:data:`LINK_NONE` (never heard), :data:`LINK_OK` or :data:`LINK_LOST` (no
        heartbeat for more than ``timeout_s``)."""
        age = self.heartbeat_age(now)
        if age < 0:
            return LINK_NONE
        return LINK_LOST if age > timeout_s else LINK_OK

    def position_enu(self, origin: GeoPoint, ground_z_m: float = 0.0) -> np.ndarray | None:
        """Position (m) in the ENU frame of ``origin``, height = height above home +
        ``ground_z_m`` (as mission altitudes count); ``None`` before any position."""
        if self.position_at is None:
            return None
        x, y, z = global_to_enu(
            [self.lat_e7], [self.lon_e7], [self.relative_alt_m], origin, ground_z_m
        )
        return np.array([float(x[0]), float(y[0]), float(z[0])])

    def velocity_enu(self) -> np.ndarray:
        """Velocity (m/s, ENU)."""
        north, east, down = self.velocity_ned
        return np.array([east, north, -down])

    def update(self, msg: Any, now: float) -> bool:
        """Take one message from this system into account; False if it was not one of
        :data:`MESSAGES` (or a heartbeat not from an autopilot)."""
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            if msg.type == MAV_TYPE_GCS or msg.autopilot == MAV_AUTOPILOT_INVALID:
                return False
            self.heartbeat_at = now
            self.autopilot, self.vehicle_type = int(msg.autopilot), int(msg.type)
            self.armed = bool(msg.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)
            self.custom_mode = int(msg.custom_mode)
            self.mode = mode_name(self.autopilot, self.custom_mode)
            self.system_status = int(msg.system_status)
        elif kind == "GLOBAL_POSITION_INT":
            self.position_at = now
            self.lat_e7, self.lon_e7 = int(msg.lat), int(msg.lon)
            self.alt_m, self.relative_alt_m = msg.alt / 1000.0, msg.relative_alt / 1000.0
            self.velocity_ned = (msg.vx / 100.0, msg.vy / 100.0, msg.vz / 100.0)
            self.heading_deg = None if msg.hdg == HEADING_UNKNOWN else msg.hdg / 100.0
        elif kind == "MISSION_CURRENT":
            self.mission_current = int(msg.seq)
            self.mission_total = int(getattr(msg, "total", 0) or -1)
        elif kind == "MISSION_ITEM_REACHED":
            self.last_reached = int(msg.seq)
        elif kind == "STATUSTEXT":
            self.statustext = str(msg.text).rstrip("\x00")
            self.statustext_severity, self.statustext_at = int(msg.severity), now
        elif kind == "SYS_STATUS":
            if msg.battery_remaining >= 0:
                self.battery_remaining = msg.battery_remaining / 100.0
            if msg.voltage_battery not in (0, 65535):
                self.battery_voltage_v = msg.voltage_battery / 1000.0
        elif kind == "GPS_RAW_INT":
            self.gps_fix = int(msg.fix_type)
        else:
            return False
        return True


class TelemetryMonitor:
    """:class:`VehicleState` of each autopilot heard on ``link`` (only ``systems`` if
    given), kept from a message hook (see the module doc). ``on_message(system, kind,
    state)`` is called after each message taken, with a copy of the state, on the thread
    that read it."""

    def __init__(
        self,
        link: MavLink,
        systems: Iterable[int] | None = None,
        on_message: Callable[[int, str, VehicleState], None] | None = None,
    ) -> None:
        self.link = link
        self.systems = None if systems is None else frozenset(int(s) for s in systems)
        self.on_message = on_message
        self._states: dict[int, VehicleState] = {}
        self._lock = threading.Lock()
        self._hook = self._heard  # keep one bound method to remove it again
        link.conn.message_hooks.append(self._hook)

    def _heard(self, _conn: Any, msg: Any) -> None:
        kind = msg.get_type()
        if kind not in MESSAGES:
            return
        system = int(msg.get_srcSystem())
        if self.systems is not None and system not in self.systems:
            return
        with self._lock:
            state = self._states.get(system)
            if state is None:
                if kind != "HEARTBEAT" and self.systems is None:
                    return  # a vehicle is known from its first heartbeat
                state = self._states[system] = VehicleState(system)
            if not state.update(msg, time.monotonic()):
                return
            seen = copy.copy(state)
        if self.on_message is not None:
            self.on_message(system, kind, seen)

    def state(self, system: int) -> VehicleState:
        """A copy of what ``system`` last said (an empty state if nothing)."""
        with self._lock:
            state = self._states.get(int(system))
            return copy.copy(state) if state is not None else VehicleState(int(system))

    def close(self) -> None:
        """Remove the hook (idempotent)."""
        hooks = self.link.conn.message_hooks
        if self._hook in hooks:
            hooks.remove(self._hook)
