"""Mission files: QGC WPL 110 (``.waypoints``) and QGroundControl ``.plan`` JSON.

Both store latitude and longitude as float degrees, so they use the float twins of the
``*_INT`` frames (``MAV_FRAME_GLOBAL_RELATIVE_ALT`` = 3 for 6), as QGroundControl and
Mission Planner write them. ``.waypoints`` rows are ``seq current frame command p1 p2 p3 p4
lat lon alt autocontinue``, tab-separated. Row 0 is always the home position: QGroundControl
and Mission Planner keep row 0 as the planned home and load the mission from row 1, for
either autopilot. For ArduPilot row 0 is the mission's own home placeholder; a PX4 mission
(which has no home item) gets a home row (the take-off point on the ground) and its items
from row 1. A ``.plan`` file keeps the home in ``plannedHomePosition`` instead
(QGroundControl adds it when it uploads to ArduPilot), and NaN params are written as
``null``.

Numbers are written as the plan gives them, not as float32 noise: altitudes to the
millimetre, latitude and longitude to 1e-7 degree (what MAVLink carries), params as the
shortest decimal that reads back to the float32 the autopilot receives (``4.2``, not
``4.199999809265137``).

An export owns the names ``uav<k>.waypoints`` and ``uav<k>.plan`` in its folder: files of
those names for UAVs that are not in the exported plan (left by an earlier, larger plan)
are removed, so a folder never mixes two plans' missions.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from prfi_ros.mission.errors import MissionConfigError
from prfi_ros.mission.geodesy import DEG_E7, amsl_of
from prfi_ros.mission.items import (
    FLOAT_FRAME_OF,
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_NAV_WAYPOINT,
    MAV_FRAME_GLOBAL,
    POSITION_COMMANDS,
    Mission,
    MissionItem,
    item_from_message,
)
from prfi_ros.mission.profiles import get_profile

WPL_HEADER = "QGC WPL 110"
#: ``MAV_TYPE_QUADROTOR``, the vehicle type written in ``.plan`` files.
QGC_VEHICLE_QUADROTOR = 2
#: ``AltitudeMode`` "relative to launch" in ``.plan`` files.
QGC_ALTITUDE_RELATIVE = 1
#: Files an export owns in its folder: ``uav<k>.waypoints`` and ``uav<k>.plan``.
MISSION_FILE_NAME = re.compile(r"uav([1-9][0-9]*)\.(waypoints|plan)")


def param_value(value: float) -> float:
    """A float32 param as the shortest decimal that reads back to it (NaN stays NaN).

    >>> param_value(4.199999809265137), param_value(2.5079727172851562)
    (4.2, 2.5079727)
    """
    value = float(value)
    return value if math.isnan(value) else float(str(np.float32(value)))


def metres(value: float) -> float:
    """A length or altitude (m) to the millimetre.

    >>> metres(2.2727272510528564)
    2.273
    """
    return round(float(value), 3)


def degrees(value_e7: int) -> float:
    """Degrees x 1e7 (MAVLink's int32) as degrees: exact to 1e-7 degree."""
    return round(int(value_e7) / DEG_E7, 7)


def _text(value: float) -> str:
    """Shortest text of ``value`` (``nan`` for NaN, no trailing ``.0``)."""
    if math.isnan(value):
        return "nan"
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def home_item(mission: Mission) -> MissionItem:
    """The planned home: the mission's own placeholder (ArduPilot), else the take-off point
    on the ground (``MAV_FRAME_GLOBAL``, altitude above mean sea level)."""
    profile = get_profile(mission.profile)
    if profile.home_placeholder:
        return mission.items[0]
    first = next((it for it in mission.items if it.command in POSITION_COMMANDS), None)
    return MissionItem(
        seq=0,
        frame=MAV_FRAME_GLOBAL,
        command=MAV_CMD_NAV_WAYPOINT,
        x=first.x if first is not None else 0,
        y=first.y if first is not None else 0,
        z=amsl_of(mission.ground_z_m, mission.origin),
    )


def _row(seq: int, it: MissionItem, z: float) -> str:
    lat, lon = (
        (f"{degrees(it.x):.7f}", f"{degrees(it.y):.7f}")
        if it.is_global
        else (_text(it.x), _text(it.y))
    )
    return "\t".join(
        [
            str(seq),
            str(it.current),
            str(FLOAT_FRAME_OF.get(it.frame, it.frame)),
            str(it.command),
            *(_text(param_value(p)) for p in it.params),
            lat,
            lon,
            _text(metres(z)),
            str(it.autocontinue),
        ]
    )


def waypoints_text(mission: Mission) -> str:
    """The mission as QGC WPL 110 text: row 0 the home, the flown items from row 1."""
    profile = get_profile(mission.profile)
    home = home_item(mission)
    # The home row keeps the float32-free AMSL altitude of the origin's datum.
    lines = [WPL_HEADER, _row(0, home, amsl_of(mission.ground_z_m, mission.origin))]
    for seq, it in enumerate(mission.items[profile.first_mission_seq :], start=1):
        lines.append(_row(seq, it, it.z))
    return "\n".join(lines) + "\n"


def qgc_plan(mission: Mission) -> dict[str, Any]:
    """The mission as a QGroundControl ``.plan`` document (a JSON-ready dict)."""
    profile = get_profile(mission.profile)
    items = mission.items[profile.first_mission_seq :]
    home = home_item(mission)
    home_position = [
        degrees(home.x),
        degrees(home.y),
        metres(amsl_of(mission.ground_z_m, mission.origin)),
    ]
    plan_items = []
    for jump_id, it in enumerate(items, start=1):
        entry: dict[str, Any] = {
            "autoContinue": bool(it.autocontinue),
            "command": it.command,
            "doJumpId": jump_id,
            "frame": FLOAT_FRAME_OF.get(it.frame, it.frame),
            "params": [
                *(None if math.isnan(p) else param_value(p) for p in it.params),
                degrees(it.x) if it.is_global else it.x,
                degrees(it.y) if it.is_global else it.y,
                metres(it.z),
            ],
            "type": "SimpleItem",
        }
        if it.command in POSITION_COMMANDS:
            entry.update(
                {
                    "AMSLAltAboveTerrain": None,
                    "Altitude": metres(it.z),
                    "AltitudeMode": QGC_ALTITUDE_RELATIVE,
                }
            )
        plan_items.append(entry)
    speeds = [
        param_value(it.param2)
        for it in items
        if it.command == MAV_CMD_DO_CHANGE_SPEED and it.param2 > 0
    ]
    return {
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": max(speeds, default=5.0),
            "firmwareType": profile.qgc_firmware_type,
            "globalPlanAltitudeMode": QGC_ALTITUDE_RELATIVE,
            "hoverSpeed": max(speeds, default=5.0),
            "items": plan_items,
            "plannedHomePosition": home_position,
            "vehicleType": QGC_VEHICLE_QUADROTOR,
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }


def mission_summary(mission: Mission) -> dict[str, Any]:
    """What an operator needs to start this mission in step with the others.

    Times to the millisecond, speeds to the mm/s, positions to the millimetre.
    """
    return {
        "uav": mission.uav,
        "autopilot": mission.profile,
        "items": mission.count,
        "fingerprint": mission.fingerprint,
        "start_delay_s": round(mission.start_delay_s, 3),
        "takeoff_climb_speed_mps": round(mission.takeoff_speed_mps, 3),
        "end_time_s": round(mission.end_time_s, 3),
        "takeoff_enu_m": [metres(v) for v in mission.start_enu],
    }


@dataclass(frozen=True)
class ExportedFiles:
    """What :func:`export_missions` did: the files it wrote and the stale ones it removed."""

    written: tuple[Path, ...]
    removed: tuple[Path, ...] = ()


def stale_mission_files(out_dir: str | Path, uavs: Sequence[int]) -> list[Path]:
    """``uav<k>.waypoints`` / ``uav<k>.plan`` in ``out_dir`` of UAVs not in ``uavs``, sorted."""
    out = Path(out_dir)
    if not out.is_dir():
        return []
    keep = {int(k) for k in uavs}
    stale = []
    for path in out.iterdir():
        match = MISSION_FILE_NAME.fullmatch(path.name)
        if match and int(match.group(1)) not in keep:
            stale.append(path)
    return sorted(stale, key=lambda p: (int(MISSION_FILE_NAME.fullmatch(p.name).group(1)), p.name))


def export_missions(missions: Sequence[Mission], out_dir: str | Path) -> ExportedFiles:
    """Write ``uav<k>.waypoints`` and ``uav<k>.plan`` per mission, plus ``missions.json``.

    Mission files of other UAVs in ``out_dir`` (an earlier plan's ``uav3.*`` when this plan
    has two relays) are removed first; one that cannot be removed (a folder of that name,
    no permission) fails the export before anything is written, naming it.
    ``missions.json`` lists each UAV's start delay, take-off climb speed and fingerprint.
    """
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise MissionConfigError("out", f"cannot create {out}: {exc.strerror or exc}") from exc
    stale = stale_mission_files(out, [m.uav for m in missions])
    for path in stale:
        if path.is_dir() and not path.is_symlink():
            raise MissionConfigError(
                "out",
                f"{path} is a folder named like a mission file of a UAV not in this plan; "
                "move it away (nothing was written)",
            )
    removed: list[Path] = []
    for path in stale:
        try:
            path.unlink()
        except OSError as exc:
            raise MissionConfigError(
                "out",
                f"cannot remove {path}, a mission file of an earlier plan "
                f"({exc.strerror or exc}); nothing was written",
            ) from exc
        removed.append(path)
    written: list[Path] = []
    for mission in missions:
        stem = out / f"uav{mission.uav}"
        written.append(_write(stem.with_suffix(".waypoints"), waypoints_text(mission)))
        written.append(
            _write(stem.with_suffix(".plan"), json.dumps(qgc_plan(mission), indent=4) + "\n")
        )
    summary = {"missions": [mission_summary(m) for m in missions]}
    written.append(_write(out / "missions.json", json.dumps(summary, indent=2) + "\n"))
    return ExportedFiles(tuple(written), tuple(removed))


def read_qgc_waypoints(path: str | Path) -> tuple[MissionItem, tuple[MissionItem, ...]]:
    """Read a ``.waypoints`` file as QGroundControl and Mission Planner do.

    Returns the home (row 0) and the mission items (rows 1 on), numbered from 0 as the
    ground station uploads them to PX4 (for ArduPilot it puts the home at seq 0 first).
    """
    rows = load_waypoints(path)
    if not rows:
        raise MissionConfigError("waypoints", f"{path} has no rows (row 0 must be the home)")
    return rows[0], tuple(it.with_seq(i) for i, it in enumerate(rows[1:]))


def load_waypoints(path: str | Path) -> tuple[MissionItem, ...]:
    """Read a ``.waypoints`` file with pymavlink's ``MAVWPLoader`` (as MAVProxy would)."""
    from prfi_ros.mission._mavlink import mavwp

    loader = mavwp.MAVWPLoader()
    try:
        loader.load(str(path))
    except (OSError, mavwp.MAVWPError, ValueError) as exc:
        raise MissionConfigError("waypoints", f"cannot load {path}: {exc}") from exc
    return tuple(item_from_message(loader.wp(i)) for i in range(loader.count()))


def _write(path: Path, text: str) -> Path:
    try:
        path.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise MissionConfigError("out", f"cannot write {path}: {exc.strerror or exc}") from exc
    return path
