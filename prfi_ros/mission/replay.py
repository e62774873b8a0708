"""Fly a mission on paper: a point mass at the commanded speeds and hold times.

The model reads only the mission items (plus the start delay and vertical speed limits the
:class:`~prfi_ros.mission.items.Mission` records) and starts at the release from the hold
(plan time 0; the take-off before it is not timed). Each leg is a straight line flown with
the horizontal speed at most the last DO_CHANGE_SPEED ground speed and the vertical speed at
most the climb or descent speed (DO_CHANGE_SPEED types 2/3, else the mission's limits), as
ArduCopter and PX4 fly it: the leg lasts the longer of the two. It stops for each
waypoint's hold and stays at the final loiter. Accelerations and acceptance radii are
ignored (calibrated against SITL recordings in docs/MISSION.md), so the replay shows what
the mission *commands*; tests compare it with the plan.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from prfi_ros.mission.errors import MissionConfigError
from prfi_ros.mission.flight_path import fastest_mps
from prfi_ros.mission.geodesy import global_to_enu
from prfi_ros.mission.items import (
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_NAV_LOITER_UNLIM,
    MAV_CMD_NAV_WAYPOINT,
    Mission,
    MissionItem,
    command_name,
)
from prfi_ros.mission.plan_file import Trajectory
from prfi_ros.mission.profiles import get_profile
from prfi_ros.mission.response import VehicleResponse
from prfi_ros.mission.telemetry import Recording

if TYPE_CHECKING:
    from prfi_ros.mission.timed import TimedOptions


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


def item_positions(mission: Mission, items: Sequence[MissionItem]) -> np.ndarray:
    """ENU positions (m, shape ``(len(items), 3)``) of position items of ``mission``."""
    x, y, z = global_to_enu(
        [it.x for it in items],
        [it.y for it in items],
        [it.z for it in items],
        mission.origin,
        mission.ground_z_m,
    )
    return np.stack([x, y, z], axis=1).reshape(-1, 3)


def replay_mission(mission: Mission) -> Track:
    """The point-mass flight of ``mission`` from the release (time 0) on."""
    profile = get_profile(mission.profile)
    items = mission.items[profile.first_mission_seq :]
    hold = mission.hold_seq
    if hold is None:
        raise MissionConfigError("hold_seq", "the mission has no hold to be released from")
    flown = [it for it in mission.items[hold:] if it.command != MAV_CMD_DO_CHANGE_SPEED]
    targets = iter(item_positions(mission, flown))
    here = next(targets)  # the hold point
    now = float(mission.start_delay_s)
    times, points = [now], [here]
    speeds = {1: math.nan, 2: mission.climb_speed_mps, 3: mission.descent_speed_mps}

    def move(target: np.ndarray, item_seq: int) -> None:
        nonlocal now, here
        step = target - here
        horizontal, vertical = float(np.hypot(step[0], step[1])), float(step[2])
        duration = 0.0
        for dist, speed in (
            (horizontal, speeds[1]),
            (abs(vertical), speeds[2 if vertical > 0 else 3]),
        ):
            if dist > 1e-3:
                if not speed > 0:
                    raise MissionConfigError(
                        f"items[{item_seq}]", "a leg starts before any DO_CHANGE_SPEED sets a speed"
                    )
                duration = max(duration, dist / speed)
        now += duration
        here = target
        times.append(now)
        points.append(here)

    for item in items[hold - profile.first_mission_seq + 1 :]:
        if item.command == MAV_CMD_DO_CHANGE_SPEED:
            if item.param2 > 0 and int(item.param1) in (0, 1, 2, 3):
                speeds[max(1, int(item.param1))] = float(item.param2)
            continue
        target = next(targets)
        if item.command == MAV_CMD_NAV_WAYPOINT:
            move(target, item.seq)
            if item.param1 > 0:
                now += float(item.param1)
                times.append(now)
                points.append(here)
        elif item.command == MAV_CMD_NAV_LOITER_UNLIM:
            move(target, item.seq)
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


@dataclass(frozen=True)
class TimedReplay(Recording):
    """A simulated timed flight: ``t`` (s, plan time), ``xyz`` (m), ``velocity`` (m/s) at
    the controller's rate, as a :class:`~prfi_ros.mission.telemetry.Recording`, and the
    velocities commanded then (m/s)."""

    commands: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))


def replay_timed(
    path: Trajectory,
    response: VehicleResponse,
    options: TimedOptions | None = None,
    *,
    limit_mps: float | None = None,
    after_end_s: float = 3.0,
    report_age_s: float = 0.05,
    accel_ff_per_s: float = 0.0,
    push_per_s: float = 0.0,
    speed_margin_mps: float | None = None,
    reserve_margin_mps: float | None = None,
) -> TimedReplay:
    """The timed mode's controller (:class:`~prfi_ros.mission.timed.Controller`) flying
    ``path`` with a vehicle that answers as ``response`` (fitted to SITL:
    :func:`~prfi_ros.mission.response.sitl_response`).

    The vehicle holds the path's start until the streaming begins (``lead_s`` before plan
    time 0), its position reports reach the controller ``report_age_s`` late, and the
    controller extrapolates them by the reported velocity as the real one does. Options
    left ``None`` (``lead_s``, ``accel_ff_per_s``, ``push_per_s``, ``speed_margin_mps``) are
    taken as the real flight takes them: the feed-forward ``accel_ff_per_s``, the push
    ``push_per_s`` and margins given here (as the autopilot's calibration gives them; a
    path at least ``reserve_margin_mps`` below ``limit_mps`` is flown as a plan with a speed
    reserve) and the mean delays of ``response`` with that feed-forward.
    """
    from prfi_ros.mission.timed import Controller, TimedOptions

    opts = options or TimedOptions()
    limit = limit_mps or fastest_mps(path)
    ff = accel_ff_per_s if opts.accel_ff_per_s is None else opts.accel_ff_per_s
    push = push_per_s if opts.push_per_s is None else opts.push_per_s
    margin = 0.03 if speed_margin_mps is None else speed_margin_mps
    leads = (
        (response.lead_s(ff), response.lead_z_s)
        if opts.lead_s is None
        else (opts.lead_s, opts.lead_s)
    )
    control = Controller(
        path,
        limit,
        opts,
        *leads,
        ff,
        speed_margin_mps=margin,
        push_per_s=push,
        reserve_margin_mps=reserve_margin_mps,
    )
    lead = control.lead_total_s
    period, dt = 1.0 / opts.rate_hz, 0.01
    steps = round(period / dt)
    lag = round(response.delay_s / dt)
    age = round(report_age_s / dt)
    t = -lead - 0.5
    end = float(path.t[-1]) + after_end_s
    x, v, s = path.xyz[0].astype(float).copy(), np.zeros(3), np.zeros(2)
    history: list[tuple[np.ndarray, np.ndarray]] = [(x.copy(), v.copy())] * (age + 1)
    # Commands (velocity, acceleration feed-forward) on their way to the controller.
    pending = [(np.zeros(3), np.zeros(3))] * (lag + 1)
    rows_t, rows_x, rows_v, rows_u = [], [], [], []
    while t <= end:
        seen_x, seen_v = history[-1 - age]
        u = control.velocity(t, period, seen_x + seen_v * report_age_s, seen_v)
        rows_t.append(t), rows_x.append(x.copy()), rows_v.append(v.copy()), rows_u.append(u)
        for _ in range(steps):
            pending.append((u, control.accel.copy()))
            command, accel = pending.pop(0)
            v_next, s = response.step(v, s, command, dt, accel=accel)
            x = x + 0.5 * (v + v_next) * dt
            v = v_next
            history.append((x.copy(), v.copy()))
            if len(history) > age + 2:
                history.pop(0)
        t += period
    return TimedReplay(np.array(rows_t), np.array(rows_x), np.array(rows_v), np.array(rows_u))
