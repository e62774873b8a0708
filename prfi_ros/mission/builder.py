"""Turn planned trajectories into per-UAV missions that keep the plan's timing.

For each UAV the trajectory is resampled (:mod:`~prfi_ros.mission.resample`) and cut into
*stops* (a place reached at one time and left at another: a wait is a stop with a hold) and
the straight legs between them. The mission is then

1. a home placeholder at seq 0 (ArduPilot only; the autopilot overwrites it);
2. ``NAV_TAKEOFF`` over the take-off point to the altitude the plan has when it leaves the
   take-off column (``takeoff_radius_m`` horizontally; at least ``min_takeoff_alt_m``);
3. per leg, ``DO_CHANGE_SPEED`` (ground speed, only where the speed changes) and a
   ``NAV_WAYPOINT`` whose hold time is the plan's wait there;
4. ``NAV_LOITER_UNLIM`` at the final relay position: the mission ends holding it, it does
   not return home.

A wait at the take-off point before the UAV first moves becomes the mission's
``start_delay_s``: the start command starts that UAV's mission that much later.
ArduCopter keeps only whole-second holds, so the ArduPilot profile rounds each hold down
and stretches the next leg by the remainder (a slightly lower speed): arrival times stay
those of the plan.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from prfi_ros.mission.errors import MissionConfigError, PlanFileError
from prfi_ros.mission.geodesy import Origin, amsl_of, enu_to_global
from prfi_ros.mission.items import (
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_NAV_LOITER_UNLIM,
    MAV_CMD_NAV_TAKEOFF,
    MAV_CMD_NAV_WAYPOINT,
    MAX_MISSION_ITEMS,
    Mission,
    MissionItem,
    float32,
)
from prfi_ros.mission.plan_file import PlanDocument, Trajectory
from prfi_ros.mission.profiles import AutopilotProfile, get_profile
from prfi_ros.mission.resample import resample_trajectory

#: DO_CHANGE_SPEED param1: ground speed.
SPEED_TYPE_GROUND = 1


@dataclass(frozen=True)
class MissionOptions:
    """How trajectories become missions (metres, seconds, metres per second).

    - ``resample_s``: uniform resampling interval.
    - ``acceptance_radius_m``: NAV_WAYPOINT param2 (PX4; ArduCopter ignores it and uses
      ``WPNAV_RADIUS``, so the ArduPilot profile sends 0).
    - ``takeoff_radius_m``: the take-off climbs straight up while the plan stays within this
      horizontal distance of the take-off point.
    - ``min_takeoff_alt_m``: lowest take-off altitude above the take-off ground.
    - ``ground_z_m``: scene height of the take-off ground (relative altitudes count from it).
    - ``max_speed_mps``: a plan leg faster than this is refused.
    - ``speed_limit_mps``: fastest speed the mission may command to catch up with the plan
      (after the take-off, or a hold rounded down); default: the plan's fastest leg.
    - ``speed_tol_mps``: a speed change smaller than this emits no DO_CHANGE_SPEED.
    - ``position_tol_m``: samples closer than this are the same place (a wait).
    - ``min_hold_s``: shorter holds are dropped (the next leg absorbs them).
    - ``min_gap_fraction``: see :func:`~prfi_ros.mission.resample.resample_trajectory`.
    """

    resample_s: float = 1.0
    acceptance_radius_m: float = 1.0
    takeoff_radius_m: float = 1.0
    min_takeoff_alt_m: float = 1.0
    ground_z_m: float = 0.0
    max_speed_mps: float = 20.0
    speed_limit_mps: float | None = None
    speed_tol_mps: float = 0.01
    position_tol_m: float = 1e-3
    min_hold_s: float = 0.05
    min_gap_fraction: float = 0.25

    def __post_init__(self) -> None:
        for name in (
            "resample_s",
            "acceptance_radius_m",
            "takeoff_radius_m",
            "max_speed_mps",
            "speed_tol_mps",
            "position_tol_m",
            "min_hold_s",
        ):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise MissionConfigError(name, f"{value!r} must be a positive number")
        limit = self.speed_limit_mps
        if limit is not None and not (
            isinstance(limit, (int, float)) and math.isfinite(limit) and limit > 0
        ):
            raise MissionConfigError("speed_limit_mps", f"{limit!r} must be a positive number")
        for name in ("min_takeoff_alt_m", "ground_z_m"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise MissionConfigError(name, f"{value!r} must be a finite number")


@dataclass
class _Stop:
    """A place (m) reached at ``arrive`` and left at ``depart`` (s)."""

    xyz: np.ndarray
    arrive: float
    depart: float


def build_missions(
    plan: PlanDocument | Sequence[Trajectory],
    origin: Origin,
    autopilot: str | AutopilotProfile,
    resample_s: float = 1.0,
    options: MissionOptions | None = None,
) -> list[Mission]:
    """One :class:`Mission` per UAV of ``plan``, in UAV order (UAV 1 first).

    ``resample_s`` overrides ``options.resample_s`` when options are not given.
    """
    trajectories = plan.trajectories if isinstance(plan, PlanDocument) else tuple(plan)
    if options is None:
        options = MissionOptions(resample_s=resample_s)
    profile = get_profile(autopilot)
    return [build_mission(traj, origin, profile, options) for traj in trajectories]


def build_mission(
    trajectory: Trajectory,
    origin: Origin,
    autopilot: str | AutopilotProfile,
    options: MissionOptions | None = None,
) -> Mission:
    """The mission that flies ``trajectory`` with the plan's timing."""
    options = options or MissionOptions()
    profile = get_profile(autopilot)
    if profile.position_frame not in profile.accepted_position_frames:
        raise MissionConfigError(
            "autopilot", f"profile {profile.name} does not accept its own position frame"
        )
    times, points = resample_trajectory(
        trajectory.t,
        trajectory.xyz,
        options.resample_s,
        min_gap_fraction=options.min_gap_fraction,
        speed_tol_mps=options.speed_tol_mps,
    )
    stops = _stops(times, points, options.position_tol_m)
    _check_speeds(stops, trajectory.uav, options.max_speed_mps)
    start = stops[0].xyz.copy()
    limit = options.speed_limit_mps or _fastest_leg(stops) or options.max_speed_mps
    takeoff, rest = _takeoff(stops, options)
    climb = abs(float(takeoff.xyz[2] - start[2]))
    climb_s = max(takeoff.arrive - stops[0].depart, climb / limit)
    takeoff_speed = climb / climb_s if climb_s > 0 else 0.0
    writer = _ItemWriter(profile, origin, options)
    if profile.home_placeholder:
        writer.home(start)
    writer.takeoff(takeoff.xyz)
    # Fly the stops on the mission's own clock: each leg aims at the plan's arrival time
    # (capped at the speed limit), each hold lasts until the plan's departure time.
    now = stops[0].depart + climb_s
    here = takeoff.xyz
    speed = math.nan
    route = [takeoff, *rest]
    for i, stop in enumerate(route):
        if i > 0:
            dist = float(np.linalg.norm(stop.xyz - here))
            if dist > options.position_tol_m:
                wanted = dist / (stop.arrive - now) if stop.arrive > now else math.inf
                wanted = min(wanted, limit)
                if not abs(wanted - speed) <= options.speed_tol_mps:
                    speed = writer.change_speed(wanted)
                now += dist / speed
            here = stop.xyz
        if i == len(route) - 1:
            writer.loiter(stop.xyz)
            break
        hold = stop.depart - now
        hold = hold if hold >= options.min_hold_s else 0.0
        if profile.integer_hold:
            hold = float(math.floor(hold + 1e-6))
        if i > 0 or hold > 0:  # the take-off item itself reaches the first stop
            now += writer.waypoint(stop.xyz, hold)
    items = writer.finish()
    if len(items) > MAX_MISSION_ITEMS:
        raise PlanFileError(
            f"trajectories[{trajectory.uav - 1}]",
            f"UAV {trajectory.uav}'s mission would have {len(items)} items, more than the "
            f"{MAX_MISSION_ITEMS} a MAVLink mission can hold; resample less often "
            f"(resample_s {options.resample_s:g} s)",
        )
    return Mission(
        uav=trajectory.uav,
        profile=profile.name,
        items=items,
        origin=origin,
        start_enu=(float(start[0]), float(start[1]), float(start[2])),
        start_delay_s=float(stops[0].depart),
        takeoff_speed_mps=float(takeoff_speed),
        ground_z_m=float(options.ground_z_m),
        end_time_s=float(now),
    )


def _stops(times: np.ndarray, points: np.ndarray, tol: float) -> list[_Stop]:
    """Group consecutive samples at the same place into stops."""
    moved = np.linalg.norm(np.diff(points, axis=0), axis=1) > tol
    starts = np.concatenate(([0], np.flatnonzero(moved) + 1))
    ends = np.concatenate((starts[1:] - 1, [len(times) - 1]))
    return [
        _Stop(points[s].copy(), float(times[s]), float(times[e]))
        for s, e in zip(starts, ends, strict=True)
    ]


def _legs(stops: list[_Stop]) -> Iterator[tuple[_Stop, _Stop, float]]:
    """Each leg of the plan: the stop it leaves, the stop it reaches and its speed (m/s)."""
    for a, b in itertools.pairwise(stops):
        yield a, b, float(np.linalg.norm(b.xyz - a.xyz)) / (b.arrive - a.depart)


def _check_speeds(stops: list[_Stop], uav: int, max_speed: float) -> None:
    for a, b, speed in _legs(stops):
        if speed > max_speed:
            raise PlanFileError(
                f"trajectories[{uav - 1}]",
                f"UAV {uav} would fly {speed:.2f} m/s between t = {a.depart:g} s and "
                f"{b.arrive:g} s, above max_speed_mps = {max_speed:g}",
            )


def _takeoff(stops: list[_Stop], options: MissionOptions) -> tuple[_Stop, list[_Stop]]:
    """The take-off stop (above the start, reached at the plan's time) and the stops after."""
    first = stops[0]
    floor_z = options.ground_z_m + options.min_takeoff_alt_m
    if len(stops) == 1:
        top = first.xyz.copy()
        top[2] = max(top[2], floor_z)
        return _Stop(top, first.depart, first.depart), []
    nxt = stops[1]
    horizontal = float(np.linalg.norm(nxt.xyz[:2] - first.xyz[:2]))
    if horizontal < options.takeoff_radius_m:
        # The plan's first leg climbs (nearly) straight up: take off to its end.
        top = first.xyz.copy()
        top[2] = max(nxt.xyz[2], floor_z)
        takeoff = _Stop(top, nxt.arrive, nxt.depart)
        rest = stops[2:]
    else:
        # Take off to the altitude the plan has on leaving the take-off column.
        s = options.takeoff_radius_m / horizontal
        at = first.depart + s * (nxt.arrive - first.depart)
        top = first.xyz.copy()
        top[2] = max(first.xyz[2] + s * (nxt.xyz[2] - first.xyz[2]), floor_z)
        takeoff = _Stop(top, at, at)
        rest = stops[1:]
    return takeoff, rest


def _fastest_leg(stops: list[_Stop]) -> float:
    """Highest speed (m/s) of the plan's legs (0 if it never moves)."""
    return max((speed for _, _, speed in _legs(stops)), default=0.0)


class _ItemWriter:
    """Collects profile-conformant items; :meth:`finish` numbers them from 0 and converts
    every position to WGS-84 in one vectorized call."""

    def __init__(self, profile: AutopilotProfile, origin: Origin, options: MissionOptions):
        self.profile = profile
        self.origin = origin
        self.options = options
        self._rows: list[tuple[dict[str, float], np.ndarray | None]] = []
        acc = options.acceptance_radius_m
        self.acceptance = acc if profile.acceptance_radius else 0.0

    def finish(self) -> tuple[MissionItem, ...]:
        """The items, numbered from 0."""
        where = [i for i, (_, xyz) in enumerate(self._rows) if xyz is not None]
        xyz = np.array([self._rows[i][1] for i in where]).reshape(-1, 3)
        lat, lon, rel = enu_to_global(
            xyz[:, 0], xyz[:, 1], xyz[:, 2], self.origin, self.options.ground_z_m
        )
        position = {i: (int(lat[j]), int(lon[j]), float(rel[j])) for j, i in enumerate(where)}
        items = []
        for seq, (fields, _) in enumerate(self._rows):
            if seq in position:
                x, y, z = position[seq]
                fields = {"x": x, "y": y, "z": z, **fields}
            items.append(MissionItem(seq=seq, **fields))
        return tuple(items)

    def _add(self, xyz: np.ndarray | None, **fields: float) -> None:
        self._rows.append((fields, None if xyz is None else np.asarray(xyz, dtype=float)))

    def home(self, xyz: np.ndarray) -> None:
        """ArduPilot's home placeholder: the take-off point at the ground's altitude."""
        self._add(
            xyz,
            frame=self.profile.home_frame,
            command=MAV_CMD_NAV_WAYPOINT,
            z=amsl_of(self.options.ground_z_m, self.origin),
        )

    def takeoff(self, xyz: np.ndarray) -> None:
        self._add(
            xyz,
            frame=self.profile.position_frame,
            command=MAV_CMD_NAV_TAKEOFF,
            param4=self.profile.yaw_param,
        )

    def change_speed(self, speed: float) -> float:
        """Command ``speed`` m/s; return it as it travels (float32)."""
        self._add(
            None,
            frame=self.profile.command_frame,
            command=MAV_CMD_DO_CHANGE_SPEED,
            param1=SPEED_TYPE_GROUND,
            param2=speed,
            param3=-1.0,
        )
        return float32(speed)

    def waypoint(self, xyz: np.ndarray, hold_s: float) -> float:
        """Add a waypoint holding ``hold_s``; return the hold as it travels (float32)."""
        self._add(
            xyz,
            frame=self.profile.position_frame,
            command=MAV_CMD_NAV_WAYPOINT,
            param1=hold_s,
            param2=self.acceptance,
            param4=self.profile.yaw_param,
        )
        return float32(hold_s)

    def loiter(self, xyz: np.ndarray) -> None:
        self._add(
            xyz,
            frame=self.profile.position_frame,
            command=MAV_CMD_NAV_LOITER_UNLIM,
            param4=self.profile.yaw_param,
        )
