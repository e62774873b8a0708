"""Turn planned trajectories into per-UAV missions that keep the plan's timing.

Each UAV's trajectory becomes the path it really flies after the synchronised release
(:func:`~prfi_ros.mission.flight_path.flight_path`: the plan raised to the safe take-off
height), cut at its corners (or resampled, ``resample_s`` > 0) into *stops* (a place reached
at one time and left at another: a wait is a stop with a hold) and the straight legs
between them. The mission is then

1. a home placeholder at seq 0 (ArduPilot only; the autopilot overwrites it);
2. ``NAV_TAKEOFF`` straight up from the take-off point to the safe take-off height;
3. ``NAV_LOITER_UNLIM`` there (``Mission.hold_seq``): the relay holds until the start
   releases every relay together (``MISSION_SET_CURRENT`` to the next item); plan time 0;
4. per leg, ``DO_CHANGE_SPEED`` (horizontal ground speed; on ArduPilot also the climb or
   descent speed, so the 3-D speed is the plan's) where it changes, and a ``NAV_WAYPOINT``
   at each corner whose hold time is the plan's wait there;
5. ``NAV_LOITER_UNLIM`` at the final relay position: the mission ends holding it, it does
   not return home.

A wait at the hold before the UAV first moves becomes the mission's ``start_delay_s``: that
UAV is released that much later. ArduCopter keeps only whole-second holds, so the ArduPilot
profile rounds each hold down and stretches the next leg by the remainder (a slightly lower
speed): arrival times stay those of the plan.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace

import numpy as np

from prfi_ros.mission.errors import MissionConfigError, PlanFileError
from prfi_ros.mission.flight_path import DEFAULT_TAKEOFF_ALT_M, flight_path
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
from prfi_ros.mission.resample import motion_changes, resample_trajectory

#: DO_CHANGE_SPEED param1: ground speed (horizontal), climb speed, descent speed.
SPEED_TYPE_GROUND = 1
SPEED_TYPE_CLIMB = 2
SPEED_TYPE_DESCENT = 3
#: Slowest climb or descent speed commanded (PX4 MPC_Z_V_AUTO_UP/DN minimum).
MIN_VERTICAL_SPEED_MPS = 0.5


@dataclass(frozen=True)
class MissionOptions:
    """How trajectories become missions (metres, seconds, metres per second).

    - ``resample_s``: uniform resampling interval; 0 (the default): corner waypoints only
      (where the plan's velocity changes). Waypoints a few metres apart make jerk-limited
      autopilots crawl (measured on ArduCopter SITL: about 1 m/s instead of 2.5).
    - ``acceptance_radius_m``: NAV_WAYPOINT param2 (PX4; ArduCopter ignores it and uses
      ``WPNAV_RADIUS``, so the ArduPilot profile sends 0).
    - ``takeoff_alt_m``: safe take-off height above the take-off ground: the relay takes
      off to it and holds there until the synchronised release; the plan is flown with its
      height raised to at least this (:func:`~prfi_ros.mission.flight_path.flight_path`).
      Use at least the autopilot's own minimum (PX4 ``MIS_TAKEOFF_ALT``).
    - ``climb_speed_mps`` / ``descent_speed_mps``: the vehicle's vertical speed limits for
      the flight (ArduCopter ``WPNAV_SPEED_UP/DN``, PX4 ``MPC_Z_V_AUTO_UP/DN``); default:
      the plan's fastest climb / descent (at least 0.5 m/s).
    - ``ground_z_m``: scene height of the take-off ground (relative altitudes count from it).
    - ``max_speed_mps``: a plan leg faster than this is refused.
    - ``vertical_step_m``: PX4 climbs straight up at one speed (``climb_speed_mps``): a
      slower vertical leg is cut into pieces this long or shorter, each ending in a hold.
    - ``speed_limit_mps``: fastest speed the mission may command to catch up with the plan
      (after the take-off, or a hold rounded down); default: the plan's fastest leg.
    - ``speed_tol_mps``: a speed change smaller than this emits no DO_CHANGE_SPEED.
    - ``position_tol_m``: samples closer than this are the same place (a wait).
    - ``min_hold_s``: shorter holds are dropped (the next leg absorbs them).
    - ``min_gap_fraction``: see :func:`~prfi_ros.mission.resample.resample_trajectory`.
    """

    resample_s: float = 0.0
    acceptance_radius_m: float = 1.0
    takeoff_alt_m: float = DEFAULT_TAKEOFF_ALT_M
    climb_speed_mps: float | None = None
    descent_speed_mps: float | None = None
    vertical_step_m: float = 0.5
    ground_z_m: float = 0.0
    max_speed_mps: float = 20.0
    speed_limit_mps: float | None = None
    speed_tol_mps: float = 0.01
    position_tol_m: float = 1e-3
    min_hold_s: float = 0.05
    min_gap_fraction: float = 0.25

    def __post_init__(self) -> None:
        if not (
            isinstance(self.resample_s, (int, float))
            and math.isfinite(self.resample_s)
            and self.resample_s >= 0
        ):
            raise MissionConfigError(
                "resample_s", f"{self.resample_s!r} must be >= 0 s (0 = corner waypoints only)"
            )
        for name in (
            "acceptance_radius_m",
            "vertical_step_m",
            "max_speed_mps",
            "speed_tol_mps",
            "position_tol_m",
            "min_hold_s",
        ):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise MissionConfigError(name, f"{value!r} must be a positive number")
        for name in ("speed_limit_mps", "climb_speed_mps", "descent_speed_mps"):
            value = getattr(self, name)
            if value is not None and not (
                isinstance(value, (int, float)) and math.isfinite(value) and value > 0
            ):
                raise MissionConfigError(name, f"{value!r} must be a positive number")
        if not (
            isinstance(self.takeoff_alt_m, (int, float))
            and math.isfinite(self.takeoff_alt_m)
            and self.takeoff_alt_m >= 1.0
        ):
            raise MissionConfigError(
                "takeoff_alt_m", f"{self.takeoff_alt_m!r} must be a height of at least 1 m"
            )
        for name in ("ground_z_m",):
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
    resample_s: float = 0.0,
    options: MissionOptions | None = None,
) -> list[Mission]:
    """One :class:`Mission` per UAV of ``plan``, in UAV order (UAV 1 first).

    ``resample_s`` overrides ``options.resample_s`` when options are not given. A plan made
    with a speed reserve (``speed_reserve_mps`` > 0: trajectories below its ``v_max_mps``)
    may catch up at up to its ``v_max_mps`` unless ``options.speed_limit_mps`` says otherwise.
    """
    trajectories = plan.trajectories if isinstance(plan, PlanDocument) else tuple(plan)
    if options is None:
        options = MissionOptions(resample_s=resample_s)
    if isinstance(plan, PlanDocument) and options.speed_limit_mps is None:
        reserve, limit = plan.extra.get("speed_reserve_mps"), plan.extra.get("v_max_mps")
        if reserve and limit:
            options = replace(options, speed_limit_mps=float(limit))
    profile = get_profile(autopilot)
    return [build_mission(traj, origin, profile, options) for traj in trajectories]


def build_mission(
    trajectory: Trajectory,
    origin: Origin,
    autopilot: str | AutopilotProfile,
    options: MissionOptions | None = None,
) -> Mission:
    """The mission that flies ``trajectory`` with the plan's timing.

    Plan time 0 is the synchronised release from the hold at the safe take-off height
    (:func:`~prfi_ros.mission.flight_path.flight_path`): the take-off and the hold come
    before it and are not timed.
    """
    options = options or MissionOptions()
    profile = get_profile(autopilot)
    if profile.position_frame not in profile.accepted_position_frames:
        raise MissionConfigError(
            "autopilot", f"profile {profile.name} does not accept its own position frame"
        )
    _check_speeds(
        _stops(trajectory.t, trajectory.xyz, options.position_tol_m),
        trajectory.uav,
        options.max_speed_mps,
    )
    path = flight_path(trajectory, options.takeoff_alt_m, options.ground_z_m)
    if options.resample_s > 0:
        times, points = resample_trajectory(
            path.t,
            path.xyz,
            options.resample_s,
            min_gap_fraction=options.min_gap_fraction,
            speed_tol_mps=options.speed_tol_mps,
        )
    else:  # corner waypoints only
        keep = motion_changes(path.t, path.xyz, options.speed_tol_mps)
        times, points = path.t[keep], path.xyz[keep]
    stops = _stops(times, points, options.position_tol_m)
    climb, descent = _vertical_speeds(stops, options)
    if not profile.vertical_speed_command:
        stops = _split_vertical_legs(stops, climb, descent, options)
    ground = np.asarray(trajectory.xyz[0], dtype=float)
    limit = options.speed_limit_mps or _fastest_leg(stops) or options.max_speed_mps
    writer = _ItemWriter(profile, origin, options)
    if profile.home_placeholder:
        writer.home(ground)
    hold_point = stops[0].xyz
    writer.takeoff(hold_point)
    hold_seq = writer.loiter(hold_point)
    # Fly the stops on the mission's own clock from the release (t = 0 at the hold): each
    # leg aims at the plan's arrival time (capped at the speed limit), each hold lasts until
    # the plan's departure time. DO_CHANGE_SPEED is horizontal on both autopilots; the
    # climb and descent rates are the vehicle's (set from the mission before the flight)
    # or, on ArduPilot, commanded per leg.
    now = stops[0].depart
    here = hold_point
    speeds = {SPEED_TYPE_GROUND: math.nan, SPEED_TYPE_CLIMB: climb, SPEED_TYPE_DESCENT: descent}
    if profile.vertical_speed_command:  # command them in the mission, whatever the vehicle has
        speeds[SPEED_TYPE_CLIMB] = speeds[SPEED_TYPE_DESCENT] = math.nan
    for i, stop in enumerate(stops):
        if i > 0:
            step = stop.xyz - here
            dist = float(np.linalg.norm(step))
            if dist > options.position_tol_m:
                wanted = dist / (stop.arrive - now) if stop.arrive > now else math.inf
                wanted = min(wanted, limit)
                now += _fly_leg(writer, speeds, step, wanted, options)
            here = stop.xyz
        if i == len(stops) - 1:
            writer.loiter(stop.xyz)
            break
        if i == 0:
            continue  # the wait at the hold before moving is the start delay
        hold = stop.depart - now
        hold = hold if hold >= options.min_hold_s else 0.0
        if profile.integer_hold:
            hold = float(math.floor(hold + 1e-6))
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
        start_enu=(float(ground[0]), float(ground[1]), float(ground[2])),
        start_delay_s=float(stops[0].depart),
        takeoff_speed_mps=float(climb),
        ground_z_m=float(options.ground_z_m),
        end_time_s=float(now),
        hold_seq=hold_seq,
        takeoff_alt_m=float(hold_point[2] - options.ground_z_m),
        climb_speed_mps=float(climb),
        descent_speed_mps=float(descent),
        speed_limit_mps=float(limit),
    )


def _fly_leg(
    writer: _ItemWriter,
    speeds: dict[int, float],
    step: np.ndarray,
    wanted: float,
    options: MissionOptions,
) -> float:
    """Command one straight leg ``step`` (m) at 3-D speed ``wanted``; return its duration (s).

    The vehicle flies the line with its horizontal speed at most the commanded ground speed
    and its vertical speed at most the climb (descent) speed, so the leg lasts the longer of
    the two. On ArduPilot both are commanded to give exactly ``wanted``; on PX4 only the
    horizontal one (the vertical limits are the vehicle's parameters).
    """
    dist = float(np.linalg.norm(step))
    horizontal = float(np.hypot(step[0], step[1]))
    vertical = float(step[2])
    tol = options.position_tol_m
    if horizontal > tol:
        ground = wanted * horizontal / dist
        if not abs(ground - speeds[SPEED_TYPE_GROUND]) <= options.speed_tol_mps:
            speeds[SPEED_TYPE_GROUND] = writer.change_speed(ground, SPEED_TYPE_GROUND)
    kind = SPEED_TYPE_CLIMB if vertical > 0 else SPEED_TYPE_DESCENT
    if abs(vertical) > tol and writer.profile.vertical_speed_command:
        rate = max(wanted * abs(vertical) / dist, MIN_VERTICAL_SPEED_MPS)
        if not abs(rate - speeds[kind]) <= options.speed_tol_mps:
            speeds[kind] = writer.change_speed(rate, kind)
    duration = 0.0
    if horizontal > tol:
        duration = horizontal / speeds[SPEED_TYPE_GROUND]
    if abs(vertical) > tol:
        duration = max(duration, abs(vertical) / speeds[kind])
    return duration


def _split_vertical_legs(
    stops: list[_Stop], climb: float, descent: float, options: MissionOptions
) -> list[_Stop]:
    """Cut each straight-up (or down) leg slower than the vehicle's one vertical speed into
    pieces: PX4 flies them at that speed and holds at each end, so it is never more than
    ``options.vertical_step_m`` ahead of the plan."""
    out = [stops[0]]
    for a, b, _ in _legs(stops):
        step = b.xyz - a.xyz
        vertical = abs(float(step[2]))
        if float(np.hypot(step[0], step[1])) <= options.position_tol_m and vertical > 0:
            rate = vertical / (b.arrive - a.depart)
            fast = climb if step[2] > 0 else descent
            ahead = vertical * max(0.0, 1.0 - rate / fast)
            n = math.ceil(ahead / options.vertical_step_m)
            for k in range(1, n):
                s = k / n
                at = a.depart + s * (b.arrive - a.depart)
                out.append(_Stop(a.xyz + s * step, at, at))
        out.append(b)
    return out


def _vertical_speeds(stops: list[_Stop], options: MissionOptions) -> tuple[float, float]:
    """Climb and descent speeds (m/s) the vehicle needs: the plan's fastest, at least
    :data:`MIN_VERTICAL_SPEED_MPS` (and ``options.climb_speed_mps`` etc. when given)."""
    up = down = MIN_VERTICAL_SPEED_MPS
    for a, b, _ in _legs(stops):
        rate = float(b.xyz[2] - a.xyz[2]) / (b.arrive - a.depart)
        up, down = max(up, rate), max(down, -rate)
    return options.climb_speed_mps or up, options.descent_speed_mps or down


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

    def change_speed(self, speed: float, kind: int = SPEED_TYPE_GROUND) -> float:
        """Command ``speed`` m/s of ``kind`` (ground, climb, descent); return it as it
        travels (float32)."""
        self._add(
            None,
            frame=self.profile.command_frame,
            command=MAV_CMD_DO_CHANGE_SPEED,
            param1=kind,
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

    def loiter(self, xyz: np.ndarray) -> int:
        """Add a NAV_LOITER_UNLIM (hold here until told otherwise); return its seq."""
        self._add(
            xyz,
            frame=self.profile.position_frame,
            command=MAV_CMD_NAV_LOITER_UNLIM,
            param4=self.profile.yaw_param,
        )
        return len(self._rows) - 1
