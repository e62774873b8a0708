"""Start every relay's mission together, on an explicit command (never automatically).

The plan assumes the relays set off together, so starting is all-or-nothing as far as it
can be, and the plan's clock starts only once every relay is in the air:

1. *check*: each autopilot's mission is downloaded and compared with the one built from the
   plan (or, with ``verify=False``, the uploader's :attr:`last_good` must be that mission);
   any difference and nothing is armed;
   then the vehicle parameters the flight depends on are read and, where the flight needs
   it, set (:func:`~prfi_ros.mission.params.prepare_vehicle`: climb/descent speeds...);
2. *ready*: wait, bounded (``ready_timeout_s``), until each vehicle reports a GPS fix, a
   good estimator and passing pre-arm checks (:mod:`~prfi_ros.mission.readiness`);
3. *arm* (unless ``arm=False``): ``MAV_CMD_COMPONENT_ARM_DISARM`` to every UAV, retried
   until ``ready_timeout_s`` while the autopilot refuses; if one still refuses, the ones
   already armed are disarmed, nothing starts, and the error carries the autopilot's own
   reason (its ``STATUSTEXT``);
4. *take off*: ``MAV_CMD_MISSION_START`` to every UAV: each climbs to the safe take-off
   height and holds there (the mission's ``hold_seq``);
5. *release*: once every UAV holds (``MISSION_CURRENT``, bounded by ``hold_timeout_s``),
   ``MISSION_SET_CURRENT`` to the item after the hold goes to each UAV at its mission's
   ``start_delay_s`` after the common release: plan time 0.

If a take-off or release fails, the UAVs not yet started are disarmed and
:class:`~prfi_ros.mission.errors.StartError` lists the ones that did start: they are
flying and need the operator.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from prfi_ros.mission.errors import MissionError, StartError
from prfi_ros.mission.items import MAV_CMD_COMPONENT_ARM_DISARM, MAV_CMD_MISSION_START, Mission
from prfi_ros.mission.params import prepare_vehicle
from prfi_ros.mission.readiness import wait_ready
from prfi_ros.mission.results import command_result_name
from prfi_ros.mission.uploader import MissionUploader

MAV_RESULT_ACCEPTED = 0
MAV_RESULT_IN_PROGRESS = 5
#: An autopilot answering MAV_RESULT_IN_PROGRESS extends a command's wait, but only up to
#: this many command timeouts in all: a vehicle stuck "in progress" does not hang the start.
IN_PROGRESS_TIMEOUTS = 10


@dataclass
class StartReport:
    """When each UAV was released (s after the common release, plan time 0) and confirmed
    it; ``holding_s``: when each held at its safe height (s after the take-off command)."""

    scheduled_s: dict[int, float] = field(default_factory=dict)
    sent_at_s: dict[int, float] = field(default_factory=dict)
    acked_at_s: dict[int, float] = field(default_factory=dict)
    armed: list[int] = field(default_factory=list)
    holding_s: dict[int, float] = field(default_factory=dict)
    #: Timed mode: the UAVs whose take-off stalled near the ground (the timed mode flies
    #: them up to their hold itself).
    stalled: list[int] = field(default_factory=list)
    release_monotonic: float | None = None

    @property
    def lateness_s(self) -> float:
        """Largest delay of a start command past its scheduled time (s)."""
        return max(
            (self.sent_at_s[u] - self.scheduled_s.get(u, 0.0) for u in self.sent_at_s),
            default=0.0,
        )


def _uav(uploader: MissionUploader, mission: Mission) -> int:
    return uploader.uav if uploader.uav is not None else mission.uav


def _send(uploader: MissionUploader, command: int, params: Sequence[float], attempt: int) -> None:
    padded = list(params) + [0.0] * (7 - len(params))
    uploader.link.mav.command_long_send(
        uploader.target_system, uploader.target_component, command, attempt, *padded
    )


def _is_ack(uploader: MissionUploader, command: int) -> Callable[[Any], bool]:
    def accept(msg: Any) -> bool:
        return uploader.link.addressed_to_us(msg, uploader.target_system) and msg.command == command

    return accept


def command_long(
    uploader: MissionUploader,
    command: int,
    params: Sequence[float],
    *,
    timeout_s: float,
    retries: int,
) -> int | None:
    """Send ``COMMAND_LONG`` to ``uploader``'s vehicle and wait (``timeout_s`` per try, up
    to ``retries`` more tries; ``MAV_RESULT_IN_PROGRESS`` extends it, bounded) for its final
    ``COMMAND_ACK``: the ``MAV_RESULT``, or ``None`` without one."""
    limit = time.monotonic() + timeout_s * IN_PROGRESS_TIMEOUTS
    for attempt in range(retries + 1):
        _send(uploader, command, params, attempt)
        deadline = time.monotonic() + timeout_s
        while True:
            msg = uploader.link.recv(["COMMAND_ACK"], deadline, _is_ack(uploader, command))
            if msg is None:
                break
            if msg.result == MAV_RESULT_IN_PROGRESS:
                if time.monotonic() >= limit:
                    return None
                deadline = min(time.monotonic() + timeout_s, limit)
                continue
            return int(msg.result)
        if time.monotonic() >= limit:
            break
    return None


def _disarm(uploaders: Sequence[MissionUploader], timeout_s: float) -> list[int]:
    """Disarm each; return the indices that may still be armed."""
    left = []
    for i, up in enumerate(uploaders):
        result = command_long(
            up, MAV_CMD_COMPONENT_ARM_DISARM, [0.0], timeout_s=timeout_s, retries=2
        )
        if result != MAV_RESULT_ACCEPTED:
            left.append(i)
    return left


def start_missions(
    uploaders: Sequence[MissionUploader],
    missions: Sequence[Mission],
    *,
    arm: bool = True,
    verify: bool = True,
    command_timeout_s: float = 1.5,
    retries: int = 3,
    on_status: Callable[[int, str], None] | None = None,
    ready_timeout_s: float = 60.0,
    hold_timeout_s: float = 60.0,
    release: bool = True,
    timed: bool = False,
) -> StartReport:
    """Check, arm, take off and release all missions together; ``uploaders[i]`` flies
    ``missions[i]``. Waits: ``ready_timeout_s`` for every vehicle to be ready to arm,
    ``hold_timeout_s`` for every one to hold at its safe take-off height. With
    ``release=False`` it returns once all hold (the timed mode releases them itself;
    ``timed`` sets the vehicle parameters for it)."""
    if len(uploaders) != len(missions):
        raise StartError("uav", f"{len(uploaders)} autopilots for {len(missions)} missions")
    links = {id(up.link): up.link for up in uploaders}
    with contextlib.ExitStack() as held:
        for key in sorted(links):
            held.enter_context(links[key].lock)
        return _start_locked(
            uploaders,
            missions,
            arm,
            verify,
            command_timeout_s,
            retries,
            on_status,
            ready_timeout_s,
            hold_timeout_s,
            release,
            timed,
        )


def _start_locked(
    uploaders: Sequence[MissionUploader],
    missions: Sequence[Mission],
    arm: bool,
    verify: bool,
    command_timeout_s: float,
    retries: int,
    on_status: Callable[[int, str], None] | None,
    ready_timeout_s: float,
    hold_timeout_s: float,
    release: bool = True,
    timed: bool = False,
) -> StartReport:
    say = on_status or (lambda uav, text: None)
    pairs = list(zip(uploaders, missions, strict=True))
    report = StartReport()
    # 1. check
    for up, mission in pairs:
        uav = _uav(up, mission)
        try:
            up.connect()
            if verify:
                mismatches = up.verify(mission)
                if mismatches:
                    raise StartError(
                        f"uav{uav}",
                        f"UAV {uav} holds a different mission ({mismatches[0]}); upload the "
                        "plan's missions first. Nothing was armed or started.",
                    )
            elif up.last_good is None or up.last_good.fingerprint != mission.fingerprint:
                raise StartError(
                    f"uav{uav}",
                    f"UAV {uav} has no verified upload of this mission; upload it first. "
                    "Nothing was armed or started.",
                )
        except StartError:
            raise
        except MissionError as exc:
            raise StartError(
                f"uav{uav}", f"cannot check UAV {uav}: {exc.message}. Nothing was armed."
            ) from exc
        say(uav, "mission verified")
    # 2. the parameters the flight depends on (ArduPilot, PX4)
    for up, mission in pairs:
        uav = _uav(up, mission)
        kind = up.autopilot.autopilot if up.autopilot is not None else 0
        try:
            checks = prepare_vehicle(up.link, up.target_system, kind, mission, timed=timed)
        except StartError:
            raise
        except MissionError as exc:
            raise StartError(
                f"uav{uav}",
                f"cannot read or set UAV {uav}'s flight parameters: {exc.message}. "
                "Nothing was armed.",
            ) from exc
        if checks:
            say(uav, "parameters: " + "; ".join(c.describe() for c in checks))
    # 3. ready, 4. arm
    if arm:
        deadline = time.monotonic() + ready_timeout_s
        states = wait_ready([(up.link, up.target_system) for up, _ in pairs], ready_timeout_s)
        for i, (up, mission) in enumerate(pairs):
            uav = _uav(up, mission)
            state = states[i]
            if state.seen:
                say(uav, "ready" if state.ready else f"not ready: {state.missing()}")
            # A vehicle that reports its readiness is retried while it refuses (PX4 refuses
            # for a while after its checks pass); one that reports nothing is asked once.
            until = deadline if state.seen else time.monotonic()
            result, reason = _arm(up, until, command_timeout_s, retries)
            if result != MAV_RESULT_ACCEPTED:
                still = _disarm([u for u, _ in pairs[:i]], command_timeout_s)
                armed = [_uav(*pairs[j]) for j in still]
                why = "no answer" if result is None else command_result_name(result)
                if result is None:
                    why = up.link.with_signing_hint(why)
                if reason:
                    why += f": the autopilot says {reason}"
                elif state.seen and not state.ready:
                    why += f"; not ready after {ready_timeout_s:g} s: {state.missing()}"
                raise StartError(
                    f"uav{uav}",
                    f"UAV {uav} refused to arm ({why}); nothing was started"
                    + (f"; still armed: {armed}" if armed else "; the others were disarmed"),
                    armed=armed,
                )
            report.armed.append(uav)
            say(uav, "armed")
    # 4. take off (to the hold) together, or start on schedule without a hold
    timed_by_hold = all(m.hold_seq is not None for _, m in pairs)
    delays = {i: (0.0 if timed_by_hold else m.start_delay_s) for i, (_, m) in enumerate(pairs)}
    started = StartReport()
    started.scheduled_s = {_uav(*pairs[i]): d for i, d in delays.items()}
    failure = _start_all(pairs, started, delays, command_timeout_s, retries, say)
    if failure is None and timed_by_hold:
        take_over = timed and not release
        failure = _wait_holding(pairs, report, hold_timeout_s, say, take_over)
        if failure is None and release:
            failure = release_from_hold(pairs, report, command_timeout_s, retries, say)
    elif failure is None:
        report.scheduled_s, report.sent_at_s = started.scheduled_s, started.sent_at_s
        report.acked_at_s = started.acked_at_s
    if failure is not None:
        i, what = failure
        uav = _uav(*pairs[i])
        flying = sorted(started.acked_at_s)
        pending = [up for up, m in pairs if _uav(up, m) not in started.acked_at_s]
        still = _disarm(pending, command_timeout_s) if arm else []
        names = ", ".join(f"UAV {u}" for u in flying) or "none"
        raise StartError(
            f"uav{uav}",
            f"UAV {uav} {what}. Started and flying: {names} (take control of them); the "
            "others were not started" + (" and were disarmed" if arm and not still else ""),
            started=flying,
            armed=[pending[j].uav for j in still],
        )
    return report


def _start_all(
    pairs: list[tuple[MissionUploader, Mission]],
    report: StartReport,
    delays: dict[int, float],
    timeout_s: float,
    retries: int,
    say: Callable[[int, str], None],
) -> tuple[int, str] | None:
    """Send MISSION_START to each UAV at its delay; ``(index, what failed)`` of a failure.

    Several UAVs may share one link (one radio, several system ids): ACKs are read per
    link and handed to the UAV whose system sent them.
    """
    t0 = time.monotonic()
    due = {i: t0 + delays[i] for i in range(len(pairs))}
    tries: dict[int, int] = {}
    deadline: dict[int, float] = {}
    limit: dict[int, float] = {}  # IN_PROGRESS extends a wait only up to this
    while due or deadline:
        now = time.monotonic()
        for i in [i for i, at in due.items() if at <= now]:
            del due[i]
            up, mission = pairs[i]
            _send(up, MAV_CMD_MISSION_START, [0.0, 0.0], 0)
            report.sent_at_s[_uav(up, mission)] = time.monotonic() - t0
            tries[i], deadline[i] = 1, time.monotonic() + timeout_s
            limit[i] = time.monotonic() + timeout_s * IN_PROGRESS_TIMEOUTS
        links = {id(pairs[i][0].link): pairs[i][0].link for i in deadline}
        for link in links.values():
            waiting = {pairs[i][0].target_system: i for i in deadline if pairs[i][0].link is link}

            def accept(msg: Any, link: Any = link, waiting: dict[int, int] = waiting) -> bool:
                return (
                    msg.command == MAV_CMD_MISSION_START
                    and msg.get_srcSystem() in waiting
                    and link.addressed_to_us(msg, msg.get_srcSystem())
                )

            msg = link.recv(["COMMAND_ACK"], time.monotonic() + 0.002, accept)
            if msg is None:
                continue
            i = waiting[msg.get_srcSystem()]
            up, mission = pairs[i]
            if msg.result == MAV_RESULT_IN_PROGRESS:
                deadline[i] = min(time.monotonic() + timeout_s, limit[i])
            elif msg.result == MAV_RESULT_ACCEPTED:
                del deadline[i]
                uav = _uav(up, mission)
                report.acked_at_s[uav] = time.monotonic() - t0
                say(uav, f"mission started at +{report.sent_at_s[uav]:.3f} s")
            else:
                return i, _refused("did not start its mission", int(msg.result), up)
        for i in [i for i, at in deadline.items() if time.monotonic() > at]:
            if tries[i] > retries:
                why = pairs[i][0].link.with_signing_hint("no answer")
                return i, f"did not start its mission ({why})"
            _send(pairs[i][0], MAV_CMD_MISSION_START, [0.0, 0.0], tries[i])
            tries[i] += 1
            deadline[i] = time.monotonic() + timeout_s
        if due and not deadline:
            time.sleep(max(0.0, min(min(due.values()) - time.monotonic(), 0.05)))
    return None


def _refused(what: str, result: int, up: MissionUploader, since: float | None = None) -> str:
    """``what (MAV_RESULT_...: the autopilot says ...)`` with its latest STATUSTEXTs."""
    texts = up.link.texts_since(up.target_system, since if since is not None else 0.0)
    why = command_result_name(result)
    if texts:
        why += ": the autopilot says " + " / ".join(dict.fromkeys(texts[-3:]))
    return f"{what} ({why})"


def _arm(
    up: MissionUploader, deadline: float, timeout_s: float, retries: int
) -> tuple[int | None, str]:
    """Arm, retrying once a second while refused until ``deadline``: (result, reason)."""
    since = time.monotonic()
    while True:
        result = command_long(
            up, MAV_CMD_COMPONENT_ARM_DISARM, [1.0], timeout_s=timeout_s, retries=retries
        )
        if result == MAV_RESULT_ACCEPTED or result is None or time.monotonic() >= deadline:
            break
        up.link.recv(["HEARTBEAT"], min(deadline, time.monotonic() + 1.0), lambda m: False)
    texts = up.link.texts_since(up.target_system, since)
    return result, " / ".join(dict.fromkeys(texts[-3:]))


def _mission_current(pairs: list[tuple[MissionUploader, Mission]]) -> Callable[[Any], bool]:
    systems = {up.target_system for up, _ in pairs}

    def accept(msg: Any) -> bool:
        return msg.get_srcSystem() in systems

    return accept


#: A take-off still this far below its safe height (fraction) this long (s) after the
#: take-off command has stalled: the vehicle is sent on to its hold item (once). Seen on PX4
#: SITL in 2 of 7 starts: "Takeoff detected", then its take-off setpoint stays at the ground.
TAKEOFF_STALL_S = 15.0
TAKEOFF_STALL_FRACTION = 0.5


def _wait_holding(
    pairs: list[tuple[MissionUploader, Mission]],
    report: StartReport,
    timeout_s: float,
    say: Callable[[int, str], None],
    take_over: bool = False,
) -> tuple[int, str] | None:
    """Wait until every UAV's current item is its hold (it reached the safe height). A
    take-off that stalls below the safe height is sent on to the hold item once; that
    UAV then counts as holding only once it is near the safe height. With ``take_over``
    (the timed mode) it is listed in ``report.stalled`` instead, for the caller to fly up
    (PX4 SITL's stalled take-off did not climb for the hold item either)."""
    t0 = time.monotonic()
    deadline = t0 + timeout_s
    waiting = {i for i in range(len(pairs))}
    links = {id(up.link): up.link for up, _ in pairs}
    last: dict[int, int] = {}
    height: dict[int, float] = {}  # above home (m), from GLOBAL_POSITION_INT
    resent: set[int] = set()
    while waiting and time.monotonic() < deadline:
        for link in links.values():
            mine = [i for i in waiting if pairs[i][0].link is link]
            if not mine:
                continue
            msg = link.recv(
                ["MISSION_CURRENT", "GLOBAL_POSITION_INT"],
                min(deadline, time.monotonic() + 0.05),
                _mission_current([pairs[i] for i in mine]),
            )
            if msg is None:
                continue
            for i in mine:
                up, mission = pairs[i]
                if msg.get_srcSystem() != up.target_system:
                    continue
                if msg.get_type() == "GLOBAL_POSITION_INT":
                    height[i] = msg.relative_alt / 1000.0
                    continue
                last[i] = int(msg.seq)
                high = height.get(i, np.inf) >= mission.takeoff_alt_m - 0.5
                if msg.seq == mission.hold_seq and (i not in resent or high):
                    waiting.discard(i)
                    uav = _uav(up, mission)
                    report.holding_s[uav] = time.monotonic() - t0
                    say(uav, f"holding at {mission.takeoff_alt_m:.1f} m")
        for i in sorted(waiting - resent):
            up, mission = pairs[i]
            low = height.get(i, np.inf) < TAKEOFF_STALL_FRACTION * mission.takeoff_alt_m
            before = last.get(i, 0) < (mission.hold_seq or 0)
            if not (time.monotonic() - t0 > TAKEOFF_STALL_S and low and before):
                continue
            uav = _uav(up, mission)
            stalled = f"take-off stalled at {height.get(i, 0.0):.1f} m after {TAKEOFF_STALL_S:g} s"
            if take_over:
                waiting.discard(i)
                report.stalled.append(uav)
                say(uav, f"{stalled}: the timed mode flies it up to its hold")
            else:
                resent.add(i)
                up.link.mav.mission_set_current_send(
                    up.target_system, up.target_component, int(mission.hold_seq or 0)
                )
                say(uav, f"{stalled}: sent on to its hold (item #{mission.hold_seq})")
    if waiting:
        i = min(waiting)
        up, mission = pairs[i]
        seen = f"its current item is #{last[i]}" if i in last else "no MISSION_CURRENT heard"
        if i in height:
            seen += f", {height[i]:.1f} m above home"
        texts = up.link.texts_since(up.target_system, t0)
        if texts:
            seen += "; the autopilot says " + " / ".join(dict.fromkeys(texts[-3:]))
        return i, (
            f"did not reach its hold (item #{mission.hold_seq}) at the safe take-off "
            f"height within {timeout_s:g} s ({seen})"
        )
    return None


def release_from_hold(
    pairs: list[tuple[MissionUploader, Mission]],
    report: StartReport,
    timeout_s: float,
    retries: int,
    say: Callable[[int, str], None],
    cancel: threading.Event | None = None,
) -> tuple[int, str] | None:
    """Release relays holding at their missions' hold: MISSION_SET_CURRENT to the item
    after the hold, each UAV at its ``start_delay_s`` (s) after the common release (now,
    recorded in ``report``); confirmed by MISSION_CURRENT moving past the hold, resent up
    to ``retries`` times, every ``min(timeout_s, 0.3)`` s. ``None`` when every relay left
    its hold, else ``(index in pairs, reason)`` of the first that did not. Once ``cancel``
    is set nothing more is sent (a later command owns the relays)."""
    cancel = cancel or threading.Event()  # never set: nothing cancels it
    t0 = time.monotonic()
    report.release_monotonic = t0
    report.scheduled_s = {_uav(up, m): m.start_delay_s for up, m in pairs}
    due = {i: t0 + m.start_delay_s for i, (_, m) in enumerate(pairs)}
    tries: dict[int, int] = {}
    resend: dict[int, float] = {}
    while due or resend:
        if cancel.is_set():
            return None
        now = time.monotonic()
        for i in [i for i, at in due.items() if at <= now]:
            del due[i]
            up, mission = pairs[i]
            _set_current(up, mission)
            report.sent_at_s[_uav(up, mission)] = time.monotonic() - t0
            tries[i], resend[i] = 1, time.monotonic() + min(timeout_s, 0.3)
        for i in list(resend):
            up, mission = pairs[i]
            msg = up.link.recv(
                ["MISSION_CURRENT"],
                time.monotonic() + 0.002,
                lambda m, up=up: m.get_srcSystem() == up.target_system,
            )
            if msg is not None and mission.hold_seq is not None and msg.seq > mission.hold_seq:
                del resend[i]
                uav = _uav(up, mission)
                report.acked_at_s[uav] = time.monotonic() - t0
                say(uav, f"released at +{report.sent_at_s[uav]:.3f} s")
            elif time.monotonic() > resend[i]:
                if tries[i] > retries:
                    return i, "did not leave its hold (MISSION_SET_CURRENT not taken)"
                _set_current(up, mission)
                tries[i] += 1
                resend[i] = time.monotonic() + min(timeout_s, 0.3)
        if due and not resend:
            cancel.wait(max(0.0, min(min(due.values()) - time.monotonic(), 0.05)))
    return None


def _set_current(up: MissionUploader, mission: Mission) -> None:
    seq = int(mission.hold_seq or 0) + 1
    up.link.mav.mission_set_current_send(up.target_system, up.target_component, seq)
