"""Read PLAN.json (what ``prfi plan --json`` prints) into per-UAV trajectories.

The reader is tolerant of extra keys and strict about the ones it uses: a missing or
malformed value raises :class:`~prfi_ros.mission.errors.PlanFileError` naming its JSON path.
Trajectories are in the scene's local ENU frame: x east, y north, z up (metres, z above the
take-off ground), t in seconds from the common start. ``trajectories[0]`` is UAV 1, the relay
nearest the base station. ``origin`` ``{"lat", "lon", "alt"}`` (deg, deg, m AMSL), when
present, ties that frame to WGS-84 (:attr:`PlanDocument.origin`).

>>> doc = parse_plan({"status": "SUCCESS", "error_code": 0, "message": "",
...     "trajectories": [[{"t": 0, "x": 0, "y": 0, "z": 0}, {"t": 4, "x": 0, "y": 0, "z": 10}]]})
>>> doc.trajectories[0].uav, doc.trajectories[0].duration_s
(1, 4.0)
>>> parse_plan({"error_code": 0, "status": "SUCCESS", "trajectories": [[{"t": 0, "x": 0}]]})
Traceback (most recent call last):
    ...
prfi_ros.mission.errors.PlanFileError: INVALID_ARGUMENT (trajectories[0][0].y): missing key 'y'
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from prfi_ros.mission.errors import MissionConfigError, PlanFileError, PlanNonFiniteError
from prfi_ros.mission.geodesy import Origin, origin_from_mapping


@dataclass(frozen=True)
class Trajectory:
    """One UAV's planned trajectory: waypoints ``xyz[i]`` (m, ENU) reached at ``t[i]`` (s).

    Between waypoints the UAV moves in a straight line at constant speed (the paper's linear
    interpolation); before ``t[0]`` and after ``t[-1]`` it stays at the end points.
    """

    uav: int
    t: np.ndarray
    xyz: np.ndarray

    @property
    def duration_s(self) -> float:
        """Time of the last waypoint (s)."""
        return float(self.t[-1])

    def position_at(self, times: np.ndarray | float) -> np.ndarray:
        """Planned positions (m) at ``times`` (s), shape ``(len(times), 3)``."""
        times = np.atleast_1d(np.asarray(times, dtype=float))
        return np.stack([np.interp(times, self.t, self.xyz[:, k]) for k in range(3)], axis=1)


@dataclass(frozen=True)
class PlanDocument:
    """The parts of PLAN.json the mission library uses, plus whatever else it held."""

    status: str
    error_code: int
    message: str
    trajectories: tuple[Trajectory, ...]
    ue_rate_bps: float | None = None
    planning_time_s: float | None = None
    connection_time_s: float | None = None
    #: WGS-84 position of the plan's ENU origin, if the plan's scene has one
    origin: Origin | None = None
    extra: dict[str, Any] = field(default_factory=dict, repr=False)


_KNOWN_KEYS = {
    "status",
    "error_code",
    "message",
    "trajectories",
    "ue_rate_bps",
    "planning_time_s",
    "connection_time_s",
    "origin",
}


def read_plan(path: str | Path) -> PlanDocument:
    """Read and check the PLAN.json file at ``path``."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise PlanFileError("plan", f"cannot read {path}: {exc.strerror or exc}") from exc
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise PlanFileError(
            "plan", f"{path} is not JSON: {exc.msg} at line {exc.lineno} column {exc.colno}"
        ) from exc
    return parse_plan(data)


def parse_plan(data: Any) -> PlanDocument:
    """Check a decoded PLAN.json object and return its trajectories.

    Raises :class:`PlanFileError` if the plan reports a failure (``error_code`` not 0): there
    is nothing to fly.
    """
    if not isinstance(data, dict):
        raise PlanFileError("plan", f"expected a JSON object, got {_kind(data)}")
    error_code = _require(data, "error_code", "error_code")
    if isinstance(error_code, bool) or not isinstance(error_code, int):
        raise PlanFileError("error_code", f"expected an integer, got {_kind(error_code)}")
    status = _require(data, "status", "status")
    if not isinstance(status, str):
        raise PlanFileError("status", f"expected a string, got {_kind(status)}")
    message = data.get("message") or ""
    if not isinstance(message, str):
        raise PlanFileError("message", f"expected a string, got {_kind(message)}")
    if error_code != 0:
        detail = f": {message}" if message else ""
        raise PlanFileError(
            "error_code",
            f"the plan failed (status {status}, error_code {error_code}){detail}; "
            "there is no trajectory to fly",
        )
    raw = _require(data, "trajectories", "trajectories")
    if not isinstance(raw, list) or not raw:
        raise PlanFileError(
            "trajectories", f"expected a non-empty list of per-UAV lists, got {_kind(raw)}"
        )
    trajectories = tuple(
        _parse_trajectory(item, k + 1, f"trajectories[{k}]") for k, item in enumerate(raw)
    )
    return PlanDocument(
        status=status,
        error_code=error_code,
        message=message,
        trajectories=trajectories,
        ue_rate_bps=_optional_number(data, "ue_rate_bps"),
        planning_time_s=_optional_number(data, "planning_time_s"),
        connection_time_s=_optional_number(data, "connection_time_s"),
        origin=_origin(data.get("origin")),
        extra={k: v for k, v in data.items() if k not in _KNOWN_KEYS},
    )


def _origin(raw: Any) -> Origin | None:
    if raw is None:
        return None
    try:
        return origin_from_mapping(raw, "origin")
    except MissionConfigError as err:
        raise PlanFileError(err.field, err.message) from None


def trajectory_from_arrays(uav: int, t: Any, xyz: Any) -> Trajectory:
    """Build a checked :class:`Trajectory` from arrays (times in s, positions in m)."""
    t_arr = np.asarray(t, dtype=float)
    xyz_arr = np.asarray(xyz, dtype=float)
    where = f"trajectories[{uav - 1}]"
    if t_arr.ndim != 1 or xyz_arr.shape != (t_arr.size, 3):
        raise PlanFileError(
            where,
            f"expected t of shape (N,) and xyz of shape (N, 3), got {t_arr.shape} "
            f"and {xyz_arr.shape}",
        )
    if t_arr.size == 0:
        raise PlanFileError(where, "a trajectory needs at least one waypoint")
    bad = np.flatnonzero(~np.isfinite(t_arr) | ~np.all(np.isfinite(xyz_arr), axis=1))
    if bad.size:
        raise PlanNonFiniteError(f"{where}[{bad[0]}]", "waypoint has a NaN or infinite value")
    _check_times(t_arr, where)
    t_arr.setflags(write=False)
    xyz_arr.setflags(write=False)
    return Trajectory(uav=uav, t=t_arr, xyz=xyz_arr)


def _parse_trajectory(raw: Any, uav: int, where: str) -> Trajectory:
    if not isinstance(raw, list) or not raw:
        raise PlanFileError(where, f"expected a non-empty list of waypoints, got {_kind(raw)}")
    values = np.empty((len(raw), 4))
    for i, wp in enumerate(raw):
        if not isinstance(wp, dict):
            raise PlanFileError(f"{where}[{i}]", f"expected an object, got {_kind(wp)}")
        for j, key in enumerate("txyz"):
            values[i, j] = _number(wp, key, f"{where}[{i}].{key}")
    return trajectory_from_arrays(uav, values[:, 0], values[:, 1:])


def _check_times(t: np.ndarray, where: str) -> None:
    if t[0] < 0:
        raise PlanFileError(f"{where}[0].t", f"time {t[0]:g} s is negative")
    steps = np.diff(t)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise PlanFileError(
            f"{where}[{i}].t",
            f"times must increase strictly: {t[i]:g} s follows {t[i - 1]:g} s",
        )


def _require(data: dict[str, Any], key: str, where: str) -> Any:
    if key not in data:
        raise PlanFileError(where, f"missing key {key!r}")
    return data[key]


def _number(data: dict[str, Any], key: str, where: str) -> float:
    value = _require(data, key, where)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise PlanFileError(where, f"expected a number, got {_kind(value)}")
    if not math.isfinite(value):
        raise PlanNonFiniteError(where, f"value {value} is not finite")
    return float(value)


def _optional_number(data: dict[str, Any], key: str) -> float | None:
    if data.get(key) is None:
        return None
    return _number(data, key, key)


def _kind(value: Any) -> str:
    if value is None:
        return "null"
    return {dict: "an object", list: "a list", str: "a string", bool: "a boolean"}.get(
        type(value), type(value).__name__
    )
