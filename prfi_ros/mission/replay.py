"""Fly a mission on paper: a point mass at the commanded speeds and hold times.

The model reads only the mission items (plus the take-off position, start delay and climb
speed the :class:`~prfi_ros.mission.items.Mission` records): it moves in straight lines at
the last DO_CHANGE_SPEED ground speed, stops for each waypoint's hold, climbs at the
take-off speed, and stays at the final loiter. Accelerations and acceptance radii are
ignored, so the replay shows what the mission *commands*; tests compare it with the plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from prfi_ros.mission.errors import MissionConfigError
from prfi_ros.mission.geodesy import global_to_enu
from prfi_ros.mission.items import (
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_NAV_LOITER_UNLIM,
    MAV_CMD_NAV_TAKEOFF,
    MAV_CMD_NAV_WAYPOINT,
    Mission,
    command_name,
)
from prfi_ros.mission.plan_file import Trajectory
from prfi_ros.mission.profiles import get_profile


@dataclass(frozen=True)
class Track:
    """A piecewise-linear path: at ``t[i]`` (s) the UAV is at ``xyz[i]`` (m, ENU).

    Before ``t[0]`` and after ``t[-1]`` it stays at the end points.
    """

    t: np.ndarray
    xyz: np.ndarray

    def position_at(self, times: np.ndarray | float) -> np.ndarray:
        """Positions (m) at ``times`` (s), shape ``(len(times), 3)``."""
        times = np.atleast_1d(np.asarray(times, dtype=float))
        return np.stack([np.interp(times, self.t, self.xyz[:, k]) for k in range(3)], axis=1)


def replay_mission(mission: Mission) -> Track:
    """The point-mass flight of ``mission`` from its start (time 0 = the start command)."""
    profile = get_profile(mission.profile)
    items = mission.items[profile.first_mission_seq :]
    globals_ = [it for it in items if it.command != MAV_CMD_DO_CHANGE_SPEED]
    lat = [it.x for it in globals_]
    lon = [it.y for it in globals_]
    alt = [it.z for it in globals_]
    x, y, z = global_to_enu(lat, lon, alt, mission.origin, mission.ground_z_m)
    targets = iter(np.stack([x, y, z], axis=1))
    now = float(mission.start_delay_s)
    here = np.asarray(mission.start_enu, dtype=float)
    times, points = [now], [here]
    speed = math.nan

    def move(target: np.ndarray, velocity: float, item_seq: int) -> None:
        nonlocal now, here
        dist = float(np.linalg.norm(target - here))
        if dist > 0:
            if not velocity > 0:
                raise MissionConfigError(
                    f"items[{item_seq}]", "a leg starts before any DO_CHANGE_SPEED sets a speed"
                )
            now += dist / velocity
        here = target
        times.append(now)
        points.append(here)

    for item in items:
        if item.command == MAV_CMD_DO_CHANGE_SPEED:
            if item.param2 > 0:
                speed = float(item.param2)
            continue
        target = next(targets)
        if item.command == MAV_CMD_NAV_TAKEOFF:
            move(target, mission.takeoff_speed_mps, item.seq)
        elif item.command == MAV_CMD_NAV_WAYPOINT:
            move(target, speed, item.seq)
            if item.param1 > 0:
                now += float(item.param1)
                times.append(now)
                points.append(here)
        elif item.command == MAV_CMD_NAV_LOITER_UNLIM:
            move(target, speed, item.seq)
            break
        else:
            raise MissionConfigError(
                f"items[{item.seq}]", f"replay does not model {command_name(item.command)}"
            )
    return Track(np.asarray(times), np.asarray(points))


def max_deviation(
    plan: Trajectory | Track, track: Track, until_s: float | None = None
) -> tuple[float, float]:
    """Largest distance (m) between two paths over time, and the time (s) it occurs.

    Both are piecewise linear, so the distance is largest at a breakpoint of one of them:
    checking those is exact. ``until_s`` bounds the comparison (default: both ended).
    """
    times = np.union1d(plan.t, track.t)
    if until_s is not None:
        times = np.append(times[times <= until_s], until_s)
    gap = np.linalg.norm(plan.position_at(times) - track.position_at(times), axis=1)
    worst = int(np.argmax(gap))
    return float(gap[worst]), float(times[worst])
