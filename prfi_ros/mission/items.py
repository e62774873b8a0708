"""Mission items as plain values, and the per-UAV :class:`Mission` they form.

A :class:`MissionItem` has exactly the fields of MAVLink's ``MISSION_ITEM_INT``: in global
frames ``x``/``y`` are latitude/longitude in degrees x 1e7 and ``z`` is metres.
"""

from __future__ import annotations

import hashlib
import math
import struct
from dataclasses import dataclass, replace
from typing import Any

from prfi_ros.mission.geodesy import DEG_E7, Origin

# MAVLink numbers this library uses (common.xml); named here so the pure parts need no
# pymavlink import.
MAV_FRAME_GLOBAL = 0
MAV_FRAME_MISSION = 2
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_FRAME_GLOBAL_INT = 5
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
MAV_FRAME_GLOBAL_TERRAIN_ALT = 10
MAV_FRAME_GLOBAL_TERRAIN_ALT_INT = 11

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LOITER_UNLIM = 17
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_CMD_MISSION_START = 300
MAV_CMD_COMPONENT_ARM_DISARM = 400

#: Frames whose x/y are latitude/longitude.
GLOBAL_FRAMES = frozenset({0, 3, 5, 6, 10, 11})
#: Each ``*_INT`` frame and its float twin name the same frame (QGC and Mission Planner files
#: use the float names).
FLOAT_FRAME_OF = {5: 0, 6: 3, 11: 10}
#: Commands whose x/y/z are a position.
POSITION_COMMANDS = frozenset({MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_LOITER_UNLIM, MAV_CMD_NAV_TAKEOFF})

COMMAND_NAMES = {
    MAV_CMD_NAV_WAYPOINT: "NAV_WAYPOINT",
    MAV_CMD_NAV_LOITER_UNLIM: "NAV_LOITER_UNLIM",
    MAV_CMD_NAV_TAKEOFF: "NAV_TAKEOFF",
    MAV_CMD_DO_CHANGE_SPEED: "DO_CHANGE_SPEED",
}
FRAME_NAMES = {
    0: "MAV_FRAME_GLOBAL",
    1: "MAV_FRAME_LOCAL_NED",
    2: "MAV_FRAME_MISSION",
    3: "MAV_FRAME_GLOBAL_RELATIVE_ALT",
    4: "MAV_FRAME_LOCAL_ENU",
    5: "MAV_FRAME_GLOBAL_INT",
    6: "MAV_FRAME_GLOBAL_RELATIVE_ALT_INT",
    10: "MAV_FRAME_GLOBAL_TERRAIN_ALT",
    11: "MAV_FRAME_GLOBAL_TERRAIN_ALT_INT",
}


def command_name(command: int) -> str:
    """Short name of a ``MAV_CMD`` (``MAV_CMD_<n>`` if not one this library writes)."""
    return COMMAND_NAMES.get(int(command), f"MAV_CMD_{int(command)}")


def frame_name(frame: int) -> str:
    """Name of a ``MAV_FRAME`` value."""
    return FRAME_NAMES.get(int(frame), f"MAV_FRAME_{int(frame)}")


def same_frame(a: int, b: int) -> bool:
    """True if frames ``a`` and ``b`` are equal or an ``*_INT`` frame and its float twin."""
    return FLOAT_FRAME_OF.get(a, a) == FLOAT_FRAME_OF.get(b, b)


def float32(value: float) -> float:
    """Round to float32, as the value travels in MAVLink."""
    return struct.unpack("<f", struct.pack("<f", float(value)))[0]


@dataclass(frozen=True)
class MissionItem:
    """One ``MISSION_ITEM_INT``: params are float32 values, ``x``/``y`` int32, ``z`` float32."""

    seq: int
    frame: int
    command: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    current: int = 0
    autocontinue: int = 1
    mission_type: int = 0

    def __post_init__(self) -> None:
        for name in ("param1", "param2", "param3", "param4", "z"):
            object.__setattr__(self, name, float32(getattr(self, name)))
        for name in ("seq", "frame", "command", "x", "y", "current", "autocontinue"):
            object.__setattr__(self, name, int(getattr(self, name)))

    @property
    def params(self) -> tuple[float, float, float, float]:
        """``(param1, param2, param3, param4)``."""
        return (self.param1, self.param2, self.param3, self.param4)

    @property
    def is_global(self) -> bool:
        """True if ``x``/``y`` are latitude/longitude x 1e7."""
        return self.frame in GLOBAL_FRAMES

    @property
    def lat_deg(self) -> float:
        """Latitude (deg) of a global-frame item."""
        return self.x / DEG_E7

    @property
    def lon_deg(self) -> float:
        """Longitude (deg) of a global-frame item."""
        return self.y / DEG_E7

    def with_seq(self, seq: int) -> MissionItem:
        """A copy numbered ``seq``."""
        return replace(self, seq=seq)

    def describe(self) -> str:
        """One line for messages: ``#3 NAV_WAYPOINT frame 6 (47.3977420, 8.5455940, 20.0 m)``."""
        text = f"#{self.seq} {command_name(self.command)} frame {self.frame}"
        if self.command in POSITION_COMMANDS:
            if self.is_global:
                text += f" ({self.lat_deg:.7f}, {self.lon_deg:.7f}, {self.z:.2f} m)"
            else:
                text += f" ({self.x}, {self.y}, {self.z:.2f})"
        elif self.command == MAV_CMD_DO_CHANGE_SPEED:
            text += f" ({self.param2:.3f} m/s)"
        return text

    def to_tuple(self) -> tuple[Any, ...]:
        """All fields, in ``MISSION_ITEM_INT`` order after the target ids."""
        return (
            self.seq,
            self.frame,
            self.command,
            self.current,
            self.autocontinue,
            self.param1,
            self.param2,
            self.param3,
            self.param4,
            self.x,
            self.y,
            self.z,
            self.mission_type,
        )


#: Most items a MAVLink mission can hold (MISSION_COUNT.count is a uint16).
MAX_MISSION_ITEMS = 65535


@dataclass(frozen=True)
class Mission:
    """Everything needed to upload, file, start and replay one UAV's mission.

    ``items`` are numbered from 0 with no gaps. ``start_delay_s`` is when, after the common
    start command, this UAV must start its mission (the plan keeps it on the ground until
    then). ``start_enu`` is its take-off position on the ground (m), ``takeoff_speed_mps``
    the take-off climb speed. ``hold_seq`` is the ``NAV_LOITER_UNLIM`` where the relay holds
    at ``takeoff_alt_m`` (m above the take-off ground) until released; plan time 0 is the
    release. ``climb_speed_mps`` / ``descent_speed_mps`` are the vertical speed limits the
    flight assumes (set on the vehicle before the flight), ``speed_limit_mps`` the fastest
    3-D speed it commands.
    """

    uav: int
    profile: str
    items: tuple[MissionItem, ...]
    origin: Origin
    start_enu: tuple[float, float, float]
    start_delay_s: float = 0.0
    takeoff_speed_mps: float = 0.0
    ground_z_m: float = 0.0
    end_time_s: float = 0.0
    hold_seq: int | None = None
    takeoff_alt_m: float = 0.0
    climb_speed_mps: float = 0.0
    descent_speed_mps: float = 0.0
    speed_limit_mps: float = 0.0

    @property
    def count(self) -> int:
        """Number of items."""
        return len(self.items)

    @property
    def fingerprint(self) -> str:
        """Short SHA-256 of the items: equal fingerprints mean identical missions."""
        digest = hashlib.sha256()
        for item in self.items:
            digest.update(repr(_canonical(item.to_tuple())).encode())
        return digest.hexdigest()[:16]


def _canonical(values: tuple[Any, ...]) -> tuple[Any, ...]:
    return tuple("nan" if isinstance(v, float) and math.isnan(v) else v for v in values)


def item_from_message(msg: Any) -> MissionItem:
    """A :class:`MissionItem` from a pymavlink ``MISSION_ITEM_INT`` or float ``MISSION_ITEM``.

    Float items (the legacy message, and what ``mavwp.MAVWPLoader`` reads from files) carry
    latitude/longitude in degrees in global frames; they become degrees x 1e7.
    """
    x, y = msg.x, msg.y
    if msg.get_type() == "MISSION_ITEM" and msg.frame in GLOBAL_FRAMES:
        x, y = x * DEG_E7, y * DEG_E7
    return MissionItem(
        seq=msg.seq,
        frame=msg.frame,
        command=msg.command,
        param1=msg.param1,
        param2=msg.param2,
        param3=msg.param3,
        param4=msg.param4,
        x=round(x),
        y=round(y),
        z=msg.z,
        current=msg.current,
        autocontinue=msg.autocontinue,
        mission_type=getattr(msg, "mission_type", 0),
    )
