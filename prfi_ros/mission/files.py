"""Mission files: QGC WPL 110 (``.waypoints``) and QGroundControl ``.plan`` JSON.

Both store latitude and longitude as float degrees, so they use the float twins of the
``*_INT`` frames (``MAV_FRAME_GLOBAL_RELATIVE_ALT`` = 3 for 6), as QGroundControl and
Mission Planner write them. ``.waypoints`` rows are ``seq current frame command p1 p2 p3 p4
lat lon alt autocontinue``, tab-separated; ArduPilot's home placeholder is row 0. A
``.plan`` file keeps the home in ``plannedHomePosition`` instead (QGroundControl adds it when
it uploads to ArduPilot), and NaN params are written as ``null``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from prfi_ros.mission.errors import MissionConfigError
from prfi_ros.mission.geodesy import DEG_E7, amsl_of
from prfi_ros.mission.items import (
    FLOAT_FRAME_OF,
    MAV_CMD_DO_CHANGE_SPEED,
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


def _number(value: float) -> str:
    """Shortest text that reads back to the same float (``nan`` for NaN)."""
    if math.isnan(value):
        return "nan"
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def waypoints_text(mission: Mission) -> str:
    """The mission as QGC WPL 110 text."""
    lines = [WPL_HEADER]
    for it in mission.items:
        lat, lon = (
            (f"{it.x / DEG_E7:.8f}", f"{it.y / DEG_E7:.8f}")
            if it.is_global
            else (
                _number(it.x),
                _number(it.y),
            )
        )
        row = [
            str(it.seq),
            str(it.current),
            str(FLOAT_FRAME_OF.get(it.frame, it.frame)),
            str(it.command),
            *(_number(p) for p in it.params),
            lat,
            lon,
            _number(it.z),
            str(it.autocontinue),
        ]
        lines.append("\t".join(row))
    return "\n".join(lines) + "\n"


def qgc_plan(mission: Mission) -> dict[str, Any]:
    """The mission as a QGroundControl ``.plan`` document (a JSON-ready dict)."""
    profile = get_profile(mission.profile)
    items = mission.items[profile.first_mission_seq :]
    first_position = next((it for it in mission.items if it.command in POSITION_COMMANDS), None)
    home_item = mission.items[0] if profile.home_placeholder else first_position
    home = [0.0, 0.0, amsl_of(mission.ground_z_m, mission.origin)]
    if home_item is not None:
        home[:2] = [home_item.lat_deg, home_item.lon_deg]
    plan_items = []
    for jump_id, it in enumerate(items, start=1):
        entry: dict[str, Any] = {
            "autoContinue": bool(it.autocontinue),
            "command": it.command,
            "doJumpId": jump_id,
            "frame": FLOAT_FRAME_OF.get(it.frame, it.frame),
            "params": [
                *(None if math.isnan(p) else p for p in it.params),
                it.lat_deg if it.is_global else it.x,
                it.lon_deg if it.is_global else it.y,
                it.z,
            ],
            "type": "SimpleItem",
        }
        if it.command in POSITION_COMMANDS:
            entry.update(
                {
                    "AMSLAltAboveTerrain": None,
                    "Altitude": it.z,
                    "AltitudeMode": QGC_ALTITUDE_RELATIVE,
                }
            )
        plan_items.append(entry)
    speeds = [it.param2 for it in items if it.command == MAV_CMD_DO_CHANGE_SPEED and it.param2 > 0]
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
            "plannedHomePosition": home,
            "vehicleType": QGC_VEHICLE_QUADROTOR,
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }


def mission_summary(mission: Mission) -> dict[str, Any]:
    """What an operator needs to start this mission in step with the others."""
    return {
        "uav": mission.uav,
        "autopilot": mission.profile,
        "items": mission.count,
        "fingerprint": mission.fingerprint,
        "start_delay_s": mission.start_delay_s,
        "takeoff_climb_speed_mps": mission.takeoff_speed_mps,
        "end_time_s": mission.end_time_s,
        "takeoff_enu_m": list(mission.start_enu),
    }


def export_missions(missions: Sequence[Mission], out_dir: str | Path) -> list[Path]:
    """Write ``uav<k>.waypoints`` and ``uav<k>.plan`` per mission, plus ``missions.json``.

    Returns the paths written. ``missions.json`` lists each UAV's start delay, take-off climb
    speed and item fingerprint.
    """
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise MissionConfigError("out", f"cannot create {out}: {exc.strerror or exc}") from exc
    written: list[Path] = []
    for mission in missions:
        stem = out / f"uav{mission.uav}"
        written.append(_write(stem.with_suffix(".waypoints"), waypoints_text(mission)))
        written.append(
            _write(stem.with_suffix(".plan"), json.dumps(qgc_plan(mission), indent=4) + "\n")
        )
    summary = {"missions": [mission_summary(m) for m in missions]}
    written.append(_write(out / "missions.json", json.dumps(summary, indent=2) + "\n"))
    return written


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
