"""Timed flight: stream each relay's planned position and velocity, so it keeps the clock.

A mission has no clock: a vehicle that falls behind (accelerating, passing a corner) stays
behind. Measured on ArduCopter SITL with the corner-waypoint missions: the demo plan's UE
served 2.5 s late and relays up to 9 m behind the plan. The timed mode instead sends every
relay, ``rate_hz`` times a second, the velocity that brings it to where the plan is *now*
(the plan's velocity plus a correction, capped at the speed limit:
:func:`velocity_command`; ``SET_POSITION_TARGET_LOCAL_NED``, velocity only), in
ArduCopter's GUIDED or PX4's OFFBOARD mode.

1. :func:`~prfi_ros.mission.start.start_missions` with ``release=False``: check, parameters,
   readiness, arm, take-off to the safe height with the uploaded missions, hold (each
   vehicle's mission stays on board as the fallback);
2. every relay is sent its hold point for ``settle_s`` and switched to GUIDED / OFFBOARD
   (a refusal: the autopilot's STATUSTEXT reason, every relay put back on its mission's hold);
3. the release (plan time 0) is common; then the path of each relay
   (:func:`~prfi_ros.mission.flight_path.flight_path`) is streamed until it ends plus
   ``after_end_s``, while ``GLOBAL_POSITION_INT`` is recorded;
4. at the end each relay is handed back to its mission's final ``NAV_LOITER_UNLIM`` (AUTO):
   it holds the final relay position.

Link loss: a relay whose position reports stop for ``link_loss_s`` is put back on its
mission (AUTO, ``MISSION_SET_CURRENT`` to the next corner, ``DO_CHANGE_SPEED`` to the
leg's horizontal speed), sent again every second until it reports again or the flight
ends; once its reports are back for ``RESUME_S`` it is switched to the streamed mode again
(a link that was only busy: seen on a loaded machine). If the link is down for good,
the vehicle's own failsafe acts (ArduCopter GUIDED holds the last target; PX4 OFFBOARD
without setpoints for ``COM_OF_LOSS_T`` runs ``COM_OBL_RC_ACT``).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from prfi_ros.mission.errors import MissionError, StartError
from prfi_ros.mission.flight_path import fastest_mps, flight_path, velocity_at
from prfi_ros.mission.geodesy import global_to_enu
from prfi_ros.mission.items import (
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_NAV_LOITER_UNLIM,
    MAV_CMD_NAV_WAYPOINT,
    Mission,
)
from prfi_ros.mission.params import ParamCheck, restore_params, set_flight_params
from prfi_ros.mission.plan_file import Trajectory
from prfi_ros.mission.replay import item_positions
from prfi_ros.mission.response import sitl_control, sitl_response
from prfi_ros.mission.start import MAV_RESULT_ACCEPTED, StartReport, command_long, start_missions
from prfi_ros.mission.telemetry import (
    Recording,
    position_row,
    recording_from_rows,
    request_position,
)
from prfi_ros.mission.uploader import MissionUploader

#: A relay that fell back to its mission is streamed again once its reports are back this
#: long (s).
RESUME_S = 1.0
#: Where between the target speed and the limit the push's guard is (fraction), the time
#: constant of the flown speed's mean it acts on (s), and how close below the limit (m/s) a
#: single flown sample acts at once.
GUARD_FRACTION = 0.25
GUARD_MEAN_S = 0.3
GUARD_SAMPLE_MPS = 0.03
#: The guard also acts this long (s) before the plan's vertical speed changes by more than
#: this (m/s).
CORNER_AHEAD_S = 0.5
CORNER_VZ_MPS = 0.05
#: A plan with a speed reserve is flown no faster than the plan itself this long (s) either
#: side of a change of its velocity by more than this (m/s, 3-D) that the command will see.
CORNER_S = 0.5
CORNER_MPS = 0.05
#: Plan time that means "hold the start" (before any lead).
HOLD = -1e9
MAV_CMD_DO_SET_MODE = 176
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_FRAME_LOCAL_NED = 1
#: SET_POSITION_TARGET type mask: use the velocity only; ignore position, acceleration, yaw
#: and yaw rate.
VELOCITY_MASK = 1 | 2 | 4 | 64 | 128 | 256 | 1024 | 2048
#: The same with the acceleration as a feed-forward (PX4 adds it to its velocity loop's).
VELOCITY_ACCEL_MASK = 1 | 2 | 4 | 1024 | 2048
#: (custom mode params 2, 3) per autopilot: the streamed mode and the mission mode.
MODES = {
    3: {"timed": (4.0, 0.0), "mission": (3.0, 0.0), "timed_name": "GUIDED"},
    12: {"timed": (6.0, 0.0), "mission": (4.0, 4.0), "timed_name": "OFFBOARD"},
}


@dataclass(frozen=True)
class TimedOptions:
    """Timed-mode settings: setpoint and telemetry rate (Hz), the hold-point settling before
    the mode switch, streaming after the path ends, silence that counts as link loss (s),
    the position gain (1/s) and the speed cap (m/s; default: each relay's fastest leg),
    commanded ``speed_margin_mps`` below it (the vehicles overshoot a commanded speed by a
    few cm/s: measured on ArduCopter SITL, 2.55 m/s flown for 2.50 commanded; ``None``: the
    autopilot's SITL calibration), its adaptation rate (1/s) and upper bound (m/s, default
    the limit: never above it).

    ``push_per_s``: where the adapted cap would go above the limit (a vehicle flying slower
    than its velocity setpoint), the velocity sent stays at the limit and the excess, times
    this gain, is sent as a horizontal acceleration feed-forward instead (1/s; at most
    ``push_high_mps`` above the limit; ``None``: the calibration's, PX4 3.0, ArduCopter 0:
    off, and off for a plan with a speed reserve, below). ``flight_params``: vehicle
    parameters set for the timed flight and restored at its end (``None``: the
    calibration's; PX4 SITL: its horizontal velocity-loop gains).
    ``ahead_s``: follow the plan this far ahead of its clock (s; ``None``: the calibration's,
    PX4 0.8, ArduCopter 0, and 0 for a plan with a speed reserve): a vehicle that flies a
    leg planned at the speed limit ``speed_margin_mps`` slower falls behind along it;
    starting the leg that much ahead splits that lag around the plan instead of only
    behind it.

    A plan with a speed reserve (its fastest leg at least the calibration's
    ``reserve_margin_mps`` below the limit: PX4 0.15, ArduCopter 0.03 m/s; planned with
    ``PlanRequest.speed_reserve_mps``) is flown that far below the limit instead, on time
    (no ``ahead_s``), without the push, and no faster than the plan itself within
    :data:`CORNER_S` of a corner; ``speed_margin_mps`` given sets both margins.

    ``vehicle_clock``: the plan's clock is the vehicles' own (each one's boot clock from
    the release; the slowest of them, :class:`PlanClock`), not ours: a simulator short of
    CPU slows its vehicle's physics and clock together (PX4 SIH fell 5.4 s behind real time
    in one flight), and a plan followed on our clock then runs away from it. On real
    vehicles both clocks are real time. ``False``: our clock (``time.monotonic()``).

    ``lead_s``: command the plan's velocity this far ahead (s, every axis; ``None``: the
    autopilot's fitted SITL response, :func:`control_settings`); ``smooth_s``: a first-order
    filter on that velocity (s, 0 = none); ``accel_ff_per_s``: send this times the commanded
    velocity as the acceleration feed-forward (1/s; ``None``: the autopilot's SITL
    calibration, PX4 its drag, ArduCopter 0)."""

    rate_hz: float = 20.0
    settle_s: float = 1.0
    after_end_s: float = 5.0
    link_loss_s: float = 2.5
    gain_per_s: float = 1.0
    speed_limit_mps: float | None = None
    speed_margin_mps: float | None = None
    cap_gain_per_s: float = 0.5
    cap_high_mps: float | None = None
    lead_s: float | None = None
    smooth_s: float = 0.0
    accel_ff_per_s: float | None = None
    push_per_s: float | None = None
    push_high_mps: float = 0.3
    flight_params: dict[str, float] | None = None
    ahead_s: float | None = None
    vehicle_clock: bool = True


@dataclass
class TimedReport:
    """What the timed flight did: the start up to the hold, the recordings (t = 0 at the
    release), when each relay fell back to its mission (s, plan time) and how late the
    setpoints went out at worst (s)."""

    start: StartReport
    recordings: list[Recording]
    release_monotonic: float
    fallbacks: dict[int, list[float]] = field(default_factory=dict)
    worst_send_lag_s: float = 0.0
    #: Per relay, every velocity sent after the release: rows ``(t s, v east, north, up m/s)``.
    commands: list[np.ndarray] = field(default_factory=list)
    #: Per relay, how far its clock fell behind ours during the flight (s): a simulator
    #: short of CPU stops its vehicle while the plan's clock runs on.
    clock_lag_s: list[float] = field(default_factory=list)
    #: Per relay, each recorded sample's time on the vehicle's own clock (s, 0 at the
    #: release): what the flight looks like to a vehicle whose simulator fell behind.
    vehicle_t: list[np.ndarray] = field(default_factory=list)
    #: Per relay, each recorded sample's time on the plan's clock the flight followed
    #: (s; :class:`PlanClock`; with ``vehicle_clock=False`` the same as the recordings').
    plan_t: list[np.ndarray] = field(default_factory=list)
    #: Rows ``(our time s, plan time s)`` of every control period, both 0 at the release.
    plan_clock: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))


def set_custom_mode(
    up: MissionUploader, main: float, sub: float, timeout_s: float = 1.5
) -> tuple[int | None, str]:
    """DO_SET_MODE to custom mode ``(main, sub)``: the MAV_RESULT (None: no answer) and the
    vehicle's last distinct STATUSTEXTs since the command, joined."""
    since = time.monotonic()
    result = command_long(
        up,
        MAV_CMD_DO_SET_MODE,
        [MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub],
        timeout_s=timeout_s,
        retries=2,
    )
    texts = up.link.texts_since(up.target_system, since)
    return result, " / ".join(dict.fromkeys(texts[-3:]))


def _set_mode(up: MissionUploader, which: str, timeout_s: float = 1.5) -> tuple[int | None, str]:
    kind = up.autopilot.autopilot if up.autopilot is not None else 0
    main, sub = MODES.get(kind, MODES[3])[which]
    return set_custom_mode(up, main, sub, timeout_s)


@dataclass(frozen=True)
class ControlSettings:
    """What the controller of one relay uses (s, s, 1/s, m/s, 1/s), and the vehicle
    parameters set for the flight."""

    lead_s: float = 0.0
    lead_z_s: float = 0.0
    accel_ff_per_s: float = 0.0
    speed_margin_mps: float = 0.03
    push_per_s: float = 0.0
    flight_params: dict[str, float] = field(default_factory=dict)
    ahead_s: float = 0.0
    reserve_margin_mps: float = 0.03


def control_settings(opts: TimedOptions, autopilot: int) -> ControlSettings:
    """The settings for a vehicle of ``autopilot`` (``MAV_AUTOPILOT``): the options' where
    given, else its SITL vehicle's calibration
    (:data:`~prfi_ros.mission.sitl_calibration.CALIBRATION`; the leads are the mean delays
    of its fitted response, :func:`~prfi_ros.mission.response.sitl_response`, with its
    feed-forward); other autopilots: no lead, feed-forward, push or parameters."""
    name = {3: "ardupilot", 12: "px4"}.get(autopilot)
    cal = sitl_control(name) if name is not None else {}
    ff = opts.accel_ff_per_s
    if ff is None:
        ff = float(cal.get("accel_ff_per_s", 0.0))
    if opts.lead_s is not None:
        lead, lead_z = opts.lead_s, opts.lead_s
    elif name is None:
        lead, lead_z = 0.0, 0.0
    else:
        model = sitl_response(name)
        lead, lead_z = model.lead_s(ff), model.lead_z_s
    margin = opts.speed_margin_mps
    push, ahead = opts.push_per_s, opts.ahead_s
    params = opts.flight_params
    return ControlSettings(
        lead,
        lead_z,
        ff,
        float(cal.get("speed_margin_mps", 0.03)) if margin is None else margin,
        float(cal.get("push_per_s", 0.0)) if push is None else push,
        dict(cal.get("flight_params", {})) if params is None else dict(params),
        float(cal.get("ahead_s", 0.0)) if ahead is None else ahead,
        float(cal.get("reserve_margin_mps", cal.get("speed_margin_mps", 0.03)))
        if margin is None
        else margin,
    )


def velocity_command(
    plan_xyz: np.ndarray,
    plan_velocity: np.ndarray,
    vehicle_xyz: np.ndarray | None,
    gain_per_s: float,
    limit_mps: float,
) -> np.ndarray:
    """The velocity (m/s, ENU) to command: the plan's velocity plus ``gain_per_s`` times the
    distance to where the plan is now, capped at ``limit_mps`` (3-D).

    >>> velocity_command(np.zeros(3), np.array([1.0, 0, 0]), np.array([-2.0, 0, 0]), 1.0, 2.5)
    array([2.5, 0. , 0. ])
    """
    v = np.asarray(plan_velocity, dtype=float).copy()
    if vehicle_xyz is not None:
        v += gain_per_s * (np.asarray(plan_xyz, dtype=float) - vehicle_xyz)
    speed = float(np.linalg.norm(v))
    if speed > limit_mps:
        v *= limit_mps / speed
    return v


def _send_velocity(
    up: MissionUploader, v: np.ndarray, boot_ms: int, accel: np.ndarray | None = None
) -> None:
    """``SET_POSITION_TARGET_LOCAL_NED``: velocity ``v`` (m/s, ENU) and, if given, the
    horizontal acceleration feed-forward ``accel`` (m/s², ENU; its vertical part is sent as
    0)."""
    a = np.zeros(3) if accel is None else np.asarray(accel, dtype=float)
    up.link.mav.set_position_target_local_ned_send(
        boot_ms & 0xFFFFFFFF,
        up.target_system,
        up.target_component,
        MAV_FRAME_LOCAL_NED,
        VELOCITY_MASK if accel is None else VELOCITY_ACCEL_MASK,
        0.0,
        0.0,
        0.0,
        float(v[1]),  # north
        float(v[0]),  # east
        float(-v[2]),  # down
        float(a[1]),
        float(a[0]),
        0.0,
        0.0,
        0.0,
    )


def _mission_points(mission: Mission) -> tuple[list[int], np.ndarray]:
    """Seq and ENU position (m) of each position item after the hold."""
    hold = mission.hold_seq or 0
    items = [
        it
        for it in mission.items[hold + 1 :]
        if it.command in (MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_LOITER_UNLIM)
    ]
    return [it.seq for it in items], item_positions(mission, items)


def _fall_back(up: MissionUploader, mission: Mission, path: Trajectory, t: float) -> None:
    """Put the relay back on its mission at the next corner after plan time ``t``."""
    seqs, points = _mission_points(mission)
    later = path.t[path.t > t]
    target = path.position_at(later[0] if later.size else path.t[-1])[0]
    seq = seqs[int(np.argmin(np.linalg.norm(points - target, axis=1)))]
    speed = float(np.hypot(*velocity_at(path, t)[0][:2]))
    if speed > 0:
        up.link.mav.command_long_send(
            up.target_system, up.target_component, MAV_CMD_DO_CHANGE_SPEED, 0, 1, speed, -1,
            0, 0, 0, 0,
        )  # fmt: skip
    up.link.mav.mission_set_current_send(up.target_system, up.target_component, seq)
    _send_mode(up, "mission")


def _send_mode(up: MissionUploader, which: str) -> None:
    """``MAV_CMD_DO_SET_MODE`` to the streamed or the mission mode, without waiting."""
    kind = up.autopilot.autopilot if up.autopilot is not None else 0
    main, sub = MODES.get(kind, MODES[3])[which]
    up.link.mav.command_long_send(
        up.target_system, up.target_component, MAV_CMD_DO_SET_MODE, 0,
        MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub, 0, 0, 0, 0,
    )  # fmt: skip


def _hand_back(up: MissionUploader, mission: Mission) -> None:
    """End: the mission's final loiter, in AUTO (the relay holds its final position)."""
    seqs, _ = _mission_points(mission)
    up.link.mav.mission_set_current_send(up.target_system, up.target_component, seqs[-1])
    _set_mode(up, "mission")


def fly_timed(
    uploaders: Sequence[MissionUploader],
    missions: Sequence[Mission],
    trajectories: Sequence[Trajectory],
    *,
    options: TimedOptions | None = None,
    on_status: Callable[[int, str], None] | None = None,
    ready_timeout_s: float = 60.0,
    hold_timeout_s: float = 60.0,
) -> TimedReport:
    """Fly ``trajectories[i]`` with ``uploaders[i]``'s vehicle on the plan's clock.

    ``missions[i]`` must be uploaded (it is checked, flies the take-off and hold, and is the
    fallback). Blocks until the last path ends plus ``options.after_end_s``: it is
    :func:`begin_timed` then :meth:`TimedFlight.run`.
    """
    flight = begin_timed(
        uploaders,
        missions,
        trajectories,
        options=options,
        on_status=on_status,
        ready_timeout_s=ready_timeout_s,
        hold_timeout_s=hold_timeout_s,
    )
    return flight.run()


def begin_timed(
    uploaders: Sequence[MissionUploader],
    missions: Sequence[Mission],
    trajectories: Sequence[Trajectory],
    *,
    options: TimedOptions | None = None,
    on_status: Callable[[int, str], None] | None = None,
    ready_timeout_s: float = 60.0,
    hold_timeout_s: float = 60.0,
) -> TimedFlight:
    """Steps 1 and 2 of the timed flight: every relay holding at its safe take-off height
    in GUIDED / OFFBOARD; :meth:`TimedFlight.run` (at once: PX4 leaves OFFBOARD without
    setpoints for ``COM_OF_LOSS_T``) releases and flies them. :class:`StartError` as
    :func:`~prfi_ros.mission.start.start_missions`, or if a relay refuses the mode."""
    opts = options or TimedOptions()
    say = on_status or (lambda uav, text: None)
    start = start_missions(
        uploaders,
        missions,
        on_status=on_status,
        ready_timeout_s=ready_timeout_s,
        hold_timeout_s=hold_timeout_s,
        release=False,
        timed=True,
    )
    paths = [
        flight_path(traj, m.takeoff_alt_m, m.ground_z_m)
        for traj, m in zip(trajectories, missions, strict=True)
    ]
    trio = list(zip(uploaders, missions, paths, strict=True))
    followers = [_Follower(up, m, p, opts) for up, m, p in trio]
    for f in followers:
        if not f.settings.flight_params:
            continue
        try:
            f.param_checks = set_flight_params(
                f.up.link,
                f.up.target_system,
                f.settings.flight_params,
                bytewise=f.px4,
                why="for the timed flight, restored after it",
            )
        except MissionError as exc:
            for back in followers:
                back.restore_params()
            raise StartError(
                f"uav{f.mission.uav}",
                f"cannot set UAV {f.mission.uav}'s timed-flight parameters ({exc.message}). "
                "Every relay is holding at its safe take-off height in its mission (AUTO): "
                "land them or start the missions.",
                started=[m.uav for m in missions],
            ) from exc
        say(f.mission.uav, "parameters: " + "; ".join(c.describe() for c in f.param_checks))
    for f in followers:
        request_position(f.up.link, f.up.target_system, opts.rate_hz)
    # Hold first (the plan's start, which is the hold point), then the streamed mode: the
    # autopilots need setpoints before they take it.
    settle = time.monotonic() + opts.settle_s
    while time.monotonic() < settle:
        _step(followers, HOLD, time.monotonic(), 0.0, time.monotonic() + 1.0 / opts.rate_hz)
    for k, f in enumerate(followers):
        f.command(HOLD)
        result, reason = _set_mode(f.up, "timed")
        if result != MAV_RESULT_ACCEPTED:
            for back in followers[: k + 1]:
                _set_mode(back.up, "mission")  # back to the hold in AUTO
            for back in followers:
                back.restore_params()
            why = "no answer" if result is None else f"MAV_RESULT {result}"
            raise StartError(
                f"uav{f.mission.uav}",
                f"UAV {f.mission.uav} refused {f.mode_name} mode ({why}"
                + (f": the autopilot says {reason}" if reason else "")
                + "). Every relay is holding at its safe take-off height in its mission "
                "(AUTO): land them or start the missions.",
                started=[m.uav for m in missions],
            )
        say(f.mission.uav, f"{f.mode_name} mode")
    if start.stalled:
        _climb_to_hold([f for f in followers if f.mission.uav in start.stalled], followers, say)
    return TimedFlight(start, followers, opts, say)


#: A stalled take-off flown up in the streamed mode must be this close to its hold point (m)
#: within this long (s).
CLIMB_TOLERANCE_M = 0.5
CLIMB_TIMEOUT_S = 30.0


def _climb_to_hold(
    stalled: list[_Follower], followers: list[_Follower], say: Callable[[int, str], None]
) -> None:
    """Stream every relay its hold point until the ``stalled`` ones are there (PX4 SITL's
    take-off once stayed on the ground in AUTO; a velocity setpoint in OFFBOARD lifts it);
    bounded by :data:`CLIMB_TIMEOUT_S`, else every relay back on its mission and
    :class:`StartError`."""
    rate = followers[0].opts.rate_hz
    deadline = time.monotonic() + CLIMB_TIMEOUT_S

    def off(f: _Follower) -> float:
        if f._where is None:
            return math.inf
        return float(np.linalg.norm(f._where[2] - f.path.position_at(0.0)[0]))

    while any(off(f) > CLIMB_TOLERANCE_M for f in stalled):
        if time.monotonic() > deadline:
            worst = max(stalled, key=off)
            for back in followers:
                _set_mode(back.up, "mission")
                back.restore_params()
            raise StartError(
                f"uav{worst.mission.uav}",
                f"UAV {worst.mission.uav}'s take-off stalled and it did not climb to its hold "
                f"in {worst.mode_name} mode either within {CLIMB_TIMEOUT_S:g} s "
                f"({off(worst):.1f} m from it). Every relay is back on its mission (AUTO): "
                "land them.",
                started=[f.mission.uav for f in followers],
            )
        _step(followers, HOLD, time.monotonic(), 0.0, time.monotonic() + 1.0 / rate)
    for f in stalled:
        say(f.mission.uav, f"at its hold ({off(f):.2f} m) in {f.mode_name} mode")


class TimedFlight:
    """A timed flight whose relays hold in GUIDED / OFFBOARD (from :func:`begin_timed`)."""

    def __init__(
        self,
        start: StartReport,
        followers: list[_Follower],
        opts: TimedOptions,
        say: Callable[[int, str], None],
    ) -> None:
        self.start, self.followers, self.opts, self.say = start, followers, opts, say
        #: Set from another thread to end the flight early: every relay is put back on its
        #: mission at the next corner (it flies on by itself) and :meth:`run` returns.
        self.stop = threading.Event()
        self.stopped_at_s: float | None = None

    @property
    def uavs(self) -> list[int]:
        """The relays flying, in order."""
        return [f.mission.uav for f in self.followers]

    def run(self) -> TimedReport:
        """Release every relay together and stream the plan until it ends plus
        ``after_end_s``; then each holds its final position in its mission (AUTO)."""
        opts, followers = self.opts, self.followers
        # The plan's clock: its t = 0 is lead_s from now, the vehicles are already told to
        # set off (a vehicle flies a command about that late).
        start = time.monotonic()
        t0 = start + max(f.control.lead_total_s for f in followers)
        end_s = max(float(f.path.t[-1]) for f in followers) + opts.after_end_s
        for f in followers:
            f.rows.clear()
            f.boot_s.clear()
            f.sent.clear()
            f.t0 = t0
            f.last_heard = start
        clock = PlanClock([f.clock for f in followers], t0, opts.link_loss_s)
        clock.start(start)
        steps: list[tuple[float, ...]] = []  # (our t, plan t, each relay's own clock)
        tick, worst_lag, t = start, 0.0, start - t0
        while not self.stop.is_set():
            now = time.monotonic()
            t = clock.at(now) if opts.vehicle_clock else now - t0
            if t >= end_s or now - t0 >= end_s + CLOCK_BEHIND_MAX_S:
                break
            own = [f.clock.now(now) for f in followers]
            steps.append((now - t0, t, *(np.nan if b is None else b for b in own)))
            worst_lag = max(worst_lag, now - tick)
            tick += 1.0 / opts.rate_hz
            _step(followers, t, now, t0, tick, self.say)
        if self.stop.is_set():
            self.stopped_at_s = t
            for f in followers:
                _fall_back(f.up, f.mission, f.path, max(self.stopped_at_s, 0.0))
                self.say(f.mission.uav, "timed flight stopped: back on its mission")
        else:
            for f in followers:
                _hand_back(f.up, f.mission)
        for f in followers:
            failed = f.restore_params()
            if failed:
                self.say(f.mission.uav, f"could not restore {', '.join(failed)} (no answer)")
        recordings = [f.recording() for f in followers]
        fallbacks = {f.mission.uav: f.fallbacks for f in followers if f.fallbacks}
        commands = [np.array(f.sent, dtype=float).reshape(-1, 4) for f in followers]
        seen = [np.array(f.boot_s).reshape(-1, 2) for f in followers]
        lags = [clock_lag(x) for x in seen]
        own = [vehicle_times(x, t0) for x in seen]
        table = np.array(steps, dtype=float).reshape(-1, 2 + len(followers))
        plan_t = [
            plan_times(x[:, 1], table[:, 2 + k], table[:, 1]) if opts.vehicle_clock else r.t
            for k, (x, r) in enumerate(zip(seen, recordings, strict=True))
        ]
        return TimedReport(
            self.start,
            recordings,
            t0,
            fallbacks,
            worst_lag,
            commands,
            lags,
            own,
            plan_t,
            table[:, :2].copy(),
        )


#: A vehicle whose stamps stop advancing for longer than this (s) has stopped its clock (a
#: stalled simulator): its clock is taken to stand at its last stamp plus this.
STALL_S = 0.25
#: The vehicle clock now is carried on from the least-delayed message of this long (s).
NOW_WINDOW_S = 1.0
#: A timed flight whose plan clock stands still (every relay silent) ends at the latest this
#: long (s, on our clock) after the plan would have ended.
CLOCK_BEHIND_MAX_S = 30.0


class VehicleClock:
    """Maps a vehicle's boot clock (s) onto ``time.monotonic()``: the offset is the smallest
    ``received - boot`` of the last ``window_s`` (the least-delayed message), so it follows
    a vehicle clock that drifts (a simulator falling behind real time)."""

    def __init__(self, window_s: float = 5.0) -> None:
        self.window_s = window_s
        self._seen: list[tuple[float, float]] = []  # (received, received - boot)
        self._last_boot = -np.inf
        #: When (``time.monotonic()``) the last message with a newer stamp came.
        self.last_received = -np.inf
        self._stamps = 0

    def sample_time(self, boot_s: float, received: float) -> float:
        """When (``time.monotonic()``) the vehicle took a sample stamped ``boot_s`` (a
        vehicle whose stamps do not advance: when it was received)."""
        if self._seen and boot_s <= self._last_boot:
            return received
        self._last_boot, self.last_received = boot_s, received
        self._stamps += 1
        self._seen.append((received, received - boot_s))
        while self._seen[0][0] < received - self.window_s:
            self._seen.pop(0)
        return boot_s + min(offset for _, offset in self._seen)

    def now(self, at: float) -> float | None:
        """The vehicle's boot clock (s) at our ``at`` (``time.monotonic()``): its last
        stamp carried on by our clock through the least-delayed offset of the last
        :data:`NOW_WINDOW_S` (after a stall the older offsets are out of date), but no
        further than :data:`STALL_S` past that stamp (a vehicle that stops stamping has
        stopped its clock); ``None`` until it has sent two different stamps (a vehicle
        whose stamps do not advance keeps no clock)."""
        if self._stamps < 2:
            return None
        offset = self._seen[-1][1]
        for received, earlier in reversed(self._seen):
            if received < at - NOW_WINDOW_S:
                break
            offset = min(offset, earlier)
        carried = at - offset
        return min(max(carried, self._last_boot), self._last_boot + STALL_S)


class PlanClock:
    """The plan's clock of a timed flight: the slowest relay's own clock since the release.

    :meth:`start` ties each relay's boot clock (:class:`VehicleClock`) to plan time at our
    ``t0`` (the release); :meth:`at` is then the least of the relays' clocks since then and
    of ours, never going back. A relay silent for longer than ``drop_s`` while another
    reports (a lost link) no longer holds the plan back, and is tied anew to the plan time
    when it reports again; when every relay is silent (their simulators stalled, or every
    link lost) the plan waits for them."""

    def __init__(self, clocks: Sequence[VehicleClock], t0: float, drop_s: float) -> None:
        self.clocks, self.t0, self.drop_s = list(clocks), float(t0), float(drop_s)
        self._base: list[float | None] = [None] * len(self.clocks)
        self.t = -np.inf

    def start(self, now: float) -> None:
        """Tie every relay heard so far to the plan's clock (its t = 0 is our ``t0``)."""
        for i, clock in enumerate(self.clocks):
            own = clock.now(now)
            self._base[i] = None if own is None else own - (now - self.t0)
        self.t = now - self.t0

    def at(self, now: float) -> float:
        """Plan time (s) at our ``now`` (``time.monotonic()``)."""
        live = [now - c.last_received <= self.drop_s for c in self.clocks]
        t = now - self.t0
        fresh = []
        for i, clock in enumerate(self.clocks):
            own = clock.now(now)
            if own is None or (not live[i] and any(live)):
                self._base[i] = None
            elif self._base[i] is None:
                fresh.append((i, own))
            else:
                t = min(t, own - self._base[i])
        self.t = max(self.t, t)
        for i, own in fresh:  # heard again: tied to the plan where it is now
            self._base[i] = own - self.t
        return self.t


#: A vehicle clock that falls this much behind ours at once (s) has stalled (its simulator).
JUMP_S = 0.3


def sample_times(received: np.ndarray, boot_s: np.ndarray, window_s: float = 5.0) -> np.ndarray:
    """Sample times on the receiver's clock (s) of messages received at ``received`` and
    stamped ``boot_s`` by the vehicle: boot time plus the smallest ``received - boot`` within
    ``window_s`` either side, not across a stall (where that offset jumps up by more than
    :data:`JUMP_S` and stays: the vehicle's clock stood still while ours ran on)."""
    offset = received - boot_s
    n = len(offset)
    starts = [0]
    for i in range(1, n):
        lo = max(starts[-1], int(np.searchsorted(received, received[i] - window_s)))
        hi = int(np.searchsorted(received, received[i] + window_s, side="right"))
        later = received[hi - 1] - received[i] >= 1.0  # enough after it to tell
        if lo < i and later and offset[i:hi].min() - offset[lo:i].min() > JUMP_S:
            starts.append(i)
    ends = [*starts[1:], n]
    out = np.empty_like(offset)
    for first, end in zip(starts, ends, strict=True):
        for i in range(first, end):
            lo = max(first, int(np.searchsorted(received, received[i] - window_s)))
            hi = min(end, int(np.searchsorted(received, received[i] + window_s, side="right")))
            out[i] = offset[lo:hi].min()
    return boot_s + out


def plan_times(boot_s: np.ndarray, own_s: np.ndarray, plan_s: np.ndarray) -> np.ndarray:
    """Plan time (s) of samples stamped ``boot_s`` by a vehicle, given its clock ``own_s``
    and the plan's ``plan_s`` at each control period (NaN: not heard yet): the plan time
    when the vehicle's clock read the stamp.

    >>> plan_times(np.array([10.5]), np.array([10.0, 11.0]), np.array([0.0, 0.8]))
    array([0.4])
    """
    keep = np.isfinite(own_s)
    if not keep.any():
        return np.full(len(boot_s), np.nan)
    own = np.maximum.accumulate(own_s[keep])
    return np.interp(boot_s, own, plan_s[keep])


def clock_lag(seen: np.ndarray, window_s: float = 3.0) -> float:
    """How far a vehicle's clock fell behind ours (s) between the first and last
    ``window_s`` of ``seen`` (rows ``(received, vehicle boot time)``, s)."""
    if len(seen) < 2:
        return 0.0
    offset = seen[:, 0] - seen[:, 1]
    first = offset[seen[:, 0] <= seen[0, 0] + window_s].min()
    last = offset[seen[:, 0] >= seen[-1, 0] - window_s].min()
    return float(last - first)


def vehicle_times(seen: np.ndarray, t0: float, window_s: float = 3.0) -> np.ndarray:
    """Each sample's time on the vehicle's clock (s), 0 at our ``t0`` as mapped by the
    least-delayed messages of the first ``window_s`` (rows ``(received, boot time)``)."""
    if len(seen) == 0:
        return np.zeros(0)
    offset = seen[:, 0] - seen[:, 1]
    first = offset[seen[:, 0] <= seen[0, 0] + window_s].min()
    return seen[:, 1] + first - t0


class Controller:
    """The timed mode's control law for one relay, without any link (so a simulation can
    run it: :func:`~prfi_ros.mission.replay.replay_timed`).

    ``velocity(t, dt, xyz, v)`` is the velocity (m/s, ENU) to command at plan time ``t``
    given where the relay is (``xyz`` m, ``v`` m/s; ``None``: not heard yet): the flown
    path's velocity ``lead_s`` ahead (the vehicle flies a command that late, see
    :mod:`~prfi_ros.mission.response`) plus ``gain_per_s`` times the distance to where the
    plan is now, at most ``cap`` (3-D). ``cap`` starts ``speed_margin_mps`` below the limit
    and adapts (``cap_gain_per_s``, between half the limit and ``cap_high_mps``) while the
    command is saturated, so the *flown* speed comes to the target, never above the limit.
    With ``push_per_s`` > 0 the cap may adapt up to ``push_high_mps`` above the limit; the
    velocity sent never exceeds the limit and :attr:`accel` (m/s², horizontal) carries the
    excess as an acceleration feed-forward: a
    vehicle whose velocity loop flies below its setpoint (PX4 SITL: 0.05-0.1 m/s in level
    flight) is pushed to the target speed, and its vertical command is limited to what
    the cap leaves beside the horizontal speed it flies. A mean flown speed (over
    :data:`GUARD_MEAN_S`) above :attr:`guard` (a quarter of the margin above the target),
    or one sample within :data:`GUARD_SAMPLE_MPS` of the limit, or a change of the planned
    vertical speed within :data:`CORNER_AHEAD_S`, takes the cap back to the target at once:
    no push near the limit or into a corner.
    """

    def __init__(
        self,
        path: Trajectory,
        limit_mps: float,
        opts: TimedOptions,
        lead_s: float = 0.0,
        lead_z_s: float | None = None,
        accel_ff_per_s: float = 0.0,
        *,
        speed_margin_mps: float = 0.03,
        push_per_s: float = 0.0,
        ahead_s: float = 0.0,
        reserve_margin_mps: float | None = None,
    ) -> None:
        self.path, self.opts, self.lead_s = path, opts, float(lead_s)
        self.lead_z_s = self.lead_s if lead_z_s is None else float(lead_z_s)
        self.accel_ff_per_s = float(accel_ff_per_s)
        self.push_per_s = float(push_per_s)
        self.limit = float(limit_mps)
        margin = opts.speed_margin_mps if opts.speed_margin_mps is not None else speed_margin_mps
        self.target = max(self.limit - margin, 0.5 * self.limit)
        self.ahead_s = float(opts.ahead_s if opts.ahead_s is not None else ahead_s)
        if opts.speed_margin_mps is None and reserve_margin_mps is not None:
            reserve_target = max(self.limit - reserve_margin_mps, 0.5 * self.limit)
        else:
            reserve_target = self.target
        #: Whether the plan keeps a speed reserve: its fastest leg no faster than the speed
        #: the vehicle is flown at with one (``reserve_margin_mps`` below the limit).
        self.reserved = fastest_mps(path) <= reserve_target
        if self.reserved:
            self.target = reserve_target
            # A plan the vehicle can fly at its own speed leaves no lag along a leg to split
            # and needs no push up to the limit: followed on time, not ahead, without the
            # push, unless asked for (PX4 SITL with a 0.15 m/s reserve: 0.8 s ahead flew
            # 2.0 m ahead of the plan, T_c 0.8 s early; with the push 2.49 m/s flown).
            if opts.ahead_s is None:
                self.ahead_s = 0.0
            if opts.push_per_s is None:
                self.push_per_s = 0.0
        #: With the push: a flown speed above this (m/s) brings the cap down to the
        #: target at once (a quarter of the margin above it).
        self.guard = self.target + GUARD_FRACTION * (self.limit - self.target)
        high = self.limit if opts.cap_high_mps is None else opts.cap_high_mps
        if self.push_per_s > 0:
            high = max(high, self.limit + opts.push_high_mps)
        self.cap_bounds = (0.5 * self.limit, max(high, self.target))
        #: The acceleration feed-forward (m/s², ENU, horizontal) that goes with the last
        #: command: ``accel_ff_per_s`` times it plus the push.
        self.accel = np.zeros(3)
        self.cap = self.target
        self._saturated_s = 0.0
        self._smoothed = np.zeros(3)
        self._mean_speed = 0.0

    def _corner_cap(self, at: float) -> float:
        """With a speed reserve: the plan's own speed (m/s, the faster side) where its
        velocity changes within :data:`CORNER_S` of plan time ``at`` (a corner, a climb
        that ends), else inf. A vehicle overshoots a command that turns: PX4 SITL flew
        2.52 m/s for 2.42 sent as its climb ended at a corner; so no catching up there."""
        times = at + np.linspace(-CORNER_S, CORNER_S, 11)
        times = times[times >= 0]
        if len(times) < 2:
            return math.inf
        vs = velocity_at(self.path, times)
        if float(np.max(np.linalg.norm(vs[:, None] - vs[None], axis=2))) <= CORNER_MPS:
            return math.inf
        return max(float(np.max(np.linalg.norm(vs, axis=1))), 0.5 * self.limit)

    @property
    def lead_total_s(self) -> float:
        """How long before plan time 0 the first command that moves goes out (s)."""
        return max(self.lead_s, self.lead_z_s) + self.opts.smooth_s + self.ahead_s

    def velocity(
        self, t: float, dt: float, xyz: np.ndarray | None, v: np.ndarray | None
    ) -> np.ndarray:
        """The command for plan time ``t`` (s; before ``-lead_s``: hold the start)."""
        t = t + self.ahead_s
        plan_xyz = self.path.position_at(max(t, 0.0))[0]
        smooth = self.opts.smooth_s
        plan_v = np.zeros(3)
        for axes, lead in ((slice(0, 2), self.lead_s), (slice(2, 3), self.lead_z_s)):
            if t + lead + smooth >= 0:
                plan_v[axes] = velocity_at(self.path, t + lead + smooth)[0][axes]
        if smooth > 0:  # a first-order filter: it never leaves the plan's velocities' hull
            self._smoothed += (plan_v - self._smoothed) * (1.0 - math.exp(-dt / smooth))
            plan_v = self._smoothed.copy()
        wanted = velocity_command(plan_xyz, plan_v, xyz, self.opts.gain_per_s, 1e9)
        corner_cap = math.inf
        if xyz is not None and v is not None:
            speed = float(np.linalg.norm(v))
            low, high = self.cap_bounds
            if float(np.linalg.norm(wanted)) <= self.cap:
                self._saturated_s = 0.0  # free: drift back to the target speed
                self.cap += (self.target - self.cap) * min(1.0, self.opts.cap_gain_per_s * dt)
            else:
                self._saturated_s += dt
                # Steer the flown speed only once it has settled near the cap (not while
                # accelerating from a hover or a corner: that would wind the cap up).
                if self._saturated_s > 1.0 and abs(speed - self.cap) < 0.6:
                    # With the push, too fast comes down four times as quickly as too slow
                    # goes up (the push acts at once; PX4 SITL flew 2.53 m/s for 2.50 sent).
                    fast = 4.0 if self.push_per_s > 0 and speed > self.target else 1.0
                    self.cap += fast * self.opts.cap_gain_per_s * (self.target - speed) * dt
            self._mean_speed += (speed - self._mean_speed) * min(1.0, dt / GUARD_MEAN_S)
            near = self._mean_speed > self.guard or speed > self.limit - GUARD_SAMPLE_MPS
            # A change of the planned climb or descent coming up (a corner): the vehicle's
            # horizontal speed jumps as it ends (PX4 SITL: 2.50-2.52 m/s as a 0.1 m/s
            # descent ended under the push).
            soon = t + self.lead_z_s + smooth + CORNER_AHEAD_S
            if soon >= 0:
                vz_soon = float(velocity_at(self.path, soon)[0][2])
                near = near or abs(vz_soon - float(plan_v[2])) > CORNER_VZ_MPS
            if self.reserved:
                corner_cap = self._corner_cap(t + self.lead_s + smooth)
                near = near or corner_cap < math.inf
            if (self.push_per_s > 0 or self.reserved) and near:
                # Flying near the limit: the push and any cap above the target go at once
                # (PX4 SITL flew 2.52 m/s for 2.50 sent as a descent ended under the push).
                # On the mean speed, not one sample (under load PX4 SIH's reported speed
                # jitters 0.05-0.1 m/s: a guard on single samples held it 0.1 m/s slow).
                self.cap = min(self.cap, self.target)
            self.cap = min(max(self.cap, low), high)
        cap = min(self.cap, self.limit, corner_cap)
        out = velocity_command(plan_xyz, plan_v, xyz, self.opts.gain_per_s, cap)
        if v is not None and self.push_per_s > 0:
            # The vertical command no faster than the limit leaves beside the horizontal
            # speed flown now: at a corner the vertical speed (quick to answer) must not add
            # to a horizontal one still coming down (PX4 SITL: 2.53 m/s flown at 2.42 sent).
            # The limit, not the cap: a cap brought down by the guard below the horizontal
            # speed flown zeroed the vertical command at once, and PX4's horizontal speed
            # then jumped (2.51 m/s).
            flown_h = float(np.hypot(v[0], v[1]))
            room = math.sqrt(max(self.limit**2 - flown_h**2, 0.0))
            out[2] = min(max(out[2], -room), room)
        self.accel = self.accel_ff_per_s * out
        self.accel[2] = 0.0
        excess = min(float(np.linalg.norm(wanted)), self.cap) - self.limit
        horizontal = float(np.hypot(out[0], out[1]))
        if self.push_per_s > 0 and excess > 0 and horizontal > 1e-6:
            self.accel[:2] += self.push_per_s * excess * out[:2] / horizontal
        return out


class _Follower:
    """One relay in the timed flight: its latest reported position and what to command."""

    def __init__(
        self, up: MissionUploader, mission: Mission, path: Trajectory, opts: TimedOptions
    ) -> None:
        self.up, self.mission, self.path, self.opts = up, mission, path, opts
        kind = up.autopilot.autopilot if up.autopilot is not None else 3
        got = self.settings = control_settings(opts, kind)
        limit = opts.speed_limit_mps or mission.speed_limit_mps
        self.control = Controller(
            path,
            limit,
            opts,
            got.lead_s,
            got.lead_z_s,
            got.accel_ff_per_s,
            speed_margin_mps=got.speed_margin_mps,
            push_per_s=got.push_per_s,
            ahead_s=got.ahead_s,
            reserve_margin_mps=got.reserve_margin_mps,
        )
        self.px4 = kind == 12
        #: The parameters set for the flight (restored at its end).
        self.param_checks: list[ParamCheck] = []
        self._last_command = time.monotonic()
        self.mode_name = str(MODES.get(kind, MODES[3])["timed_name"])
        self.rows: list[tuple[float, ...]] = []
        #: ``(received at, vehicle boot time s)`` of each row.
        self.boot_s: list[tuple[float, float]] = []
        self.clock = VehicleClock()
        self.sent: list[tuple[float, float, float, float]] = []
        self.t0: float | None = None
        self.last_heard = time.monotonic()
        self.last_fallback = -1e9
        self.fallbacks: list[float] = []
        #: On its mission after a fallback, and since when its reports are back.
        self.on_mission = False
        self.heard_again: float | None = None
        #: (our time, its boot time, xyz, v) of its last report
        self._where: tuple[float, float, np.ndarray, np.ndarray] | None = None

    def restore_params(self) -> list[str]:
        """Set the parameters changed for the flight back; the names that did not answer."""
        failed = restore_params(
            self.up.link, self.up.target_system, self.param_checks, bytewise=self.px4
        )
        self.param_checks = [c for c in self.param_checks if c.name in failed]
        return failed

    def heard(self, msg: object, t0: float) -> None:
        now = time.monotonic()
        self.last_heard = now
        if self.on_mission and self.heard_again is None:
            self.heard_again = now
        # When the vehicle measured it, not when it was read: on a busy computer messages
        # wait in the socket (seen: up to 0.7 s), and a late position looks like a lag.
        boot = float(msg.time_boot_ms) / 1000.0  # type: ignore[attr-defined]
        when = self.clock.sample_time(boot, now)
        row = position_row(msg, when - t0)
        self.rows.append(row)
        self.boot_s.append((now, boot))
        x, y, z = global_to_enu(
            [row[1]], [row[2]], [row[3]], self.mission.origin, self.mission.ground_z_m
        )
        xyz, v = np.array([x[0], y[0], z[0]]), np.array([row[5], row[4], -row[6]])
        self._where = (when, boot, xyz, v)

    def recording(self) -> Recording:
        """The flight as recorded, each sample at the time the vehicle took it (its boot
        clock mapped onto ours by the least-delayed messages within 5 s)."""
        rec = recording_from_rows(self.rows, self.mission.origin, self.mission.ground_z_m)
        seen = np.array(self.boot_s).reshape(-1, 2)
        if len(seen) == len(rec.t) > 1 and np.all(np.diff(seen[:, 1]) > 0) and self.t0 is not None:
            times = sample_times(seen[:, 0], seen[:, 1]) - self.t0
            rec = Recording(times, rec.xyz, rec.velocity)
        return rec

    def command(self, t: float) -> None:
        """Send the velocity for plan time ``t`` (before ``-lead_s``: hold the start)."""
        now = time.monotonic()
        dt, self._last_command = min(now - self._last_command, 0.2), now
        xyz = flown = None
        if self._where is not None:  # where it is now, from its last report
            when, boot, xyz, flown = self._where
            # How long it has flown since: on its own clock (which stops when its
            # simulator stalls), or on ours.
            own = self.clock.now(now) if self.opts.vehicle_clock else None
            since = now - when if own is None else own - boot
            xyz = xyz + flown * min(max(since, 0.0), 1.0)
        v = self.control.velocity(t, dt, xyz, flown)
        pushed = self.control.accel_ff_per_s or self.control.push_per_s
        _send_velocity(self.up, v, int(max(t, 0.0) * 1000), self.control.accel if pushed else None)
        if self.t0 is not None:
            self.sent.append((now - self.t0, float(v[0]), float(v[1]), float(v[2])))


def _step(
    followers: Sequence[_Follower],
    t: float,
    now: float,
    t0: float,
    until: float,
    say: Callable[[int, str], None] | None = None,
) -> None:
    """One control period: command every relay for plan time ``t``, fall back where the
    link is silent, then read position reports until ``until``."""
    for f in followers:
        f.command(t)
        silent = now - f.last_heard
        if t >= 0 and silent > f.opts.link_loss_s and now - f.last_fallback > 1.0:
            _fall_back(f.up, f.mission, f.path, t)
            f.last_fallback = now
            if not f.on_mission:
                f.fallbacks.append(t)
            f.on_mission, f.heard_again = True, None
            if say is not None:
                say(f.mission.uav, f"no position for {silent:.1f} s: back on its mission")
        elif f.on_mission and f.heard_again is not None and now - f.heard_again > RESUME_S:
            # Its reports are back (a busy link, not a lost one): streamed again, on time.
            _send_mode(f.up, "timed")
            f.on_mission, f.heard_again = False, None
            if say is not None:
                say(f.mission.uav, f"positions back: {f.mode_name} mode again")
    while time.monotonic() < until:
        for f in followers:
            msg = f.up.link.recv(
                ["GLOBAL_POSITION_INT"],
                min(until, time.monotonic() + 0.002),
                lambda m, s=f.up.target_system: m.get_srcSystem() == s,
            )
            if msg is not None:
                f.heard(msg, t0)
