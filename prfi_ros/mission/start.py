"""Start every relay's mission together, on an explicit command (never automatically).

The plan assumes the relays set off together, so starting is all-or-nothing as far as it
can be:

1. *check*: each autopilot's mission is downloaded and compared with the one built from the
   plan (or, with ``verify=False``, the uploader's :attr:`last_good` must be that mission);
   any difference and nothing is armed;
2. *arm* (unless ``arm=False``): ``MAV_CMD_COMPONENT_ARM_DISARM`` to every UAV; if one
   refuses, the ones already armed are disarmed and nothing starts;
3. *start*: ``MAV_CMD_MISSION_START`` to each UAV at its mission's ``start_delay_s`` after
   the common start time (0 for a UAV that moves at once), then wait for every ACK.

If a start is refused or unanswered, the UAVs not yet started are disarmed and
:class:`~prfi_ros.mission.errors.StartError` lists the ones that did start: they are
flying and need the operator.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from prfi_ros.mission.errors import MissionError, StartError
from prfi_ros.mission.items import MAV_CMD_COMPONENT_ARM_DISARM, MAV_CMD_MISSION_START, Mission
from prfi_ros.mission.results import command_result_name
from prfi_ros.mission.uploader import MissionUploader

MAV_RESULT_ACCEPTED = 0
MAV_RESULT_IN_PROGRESS = 5
#: An autopilot answering MAV_RESULT_IN_PROGRESS extends a command's wait, but only up to
#: this many command timeouts in all: a vehicle stuck "in progress" does not hang the start.
IN_PROGRESS_TIMEOUTS = 10


@dataclass
class StartReport:
    """When each UAV's start went out (s after the common start) and what it answered."""

    scheduled_s: dict[int, float] = field(default_factory=dict)
    sent_at_s: dict[int, float] = field(default_factory=dict)
    acked_at_s: dict[int, float] = field(default_factory=dict)
    armed: list[int] = field(default_factory=list)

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


def _command(
    uploader: MissionUploader,
    command: int,
    params: Sequence[float],
    *,
    timeout_s: float,
    retries: int,
) -> int | None:
    """Send ``COMMAND_LONG`` and wait for its final ACK: the ``MAV_RESULT``, or ``None``."""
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
        result = _command(up, MAV_CMD_COMPONENT_ARM_DISARM, [0.0], timeout_s=timeout_s, retries=2)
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
) -> StartReport:
    """Check, arm and start all missions together; ``uploaders[i]`` flies ``missions[i]``."""
    if len(uploaders) != len(missions):
        raise StartError("uav", f"{len(uploaders)} autopilots for {len(missions)} missions")
    links = {id(up.link): up.link for up in uploaders}
    with contextlib.ExitStack() as held:
        for key in sorted(links):
            held.enter_context(links[key].lock)
        return _start_locked(
            uploaders, missions, arm, verify, command_timeout_s, retries, on_status
        )


def _start_locked(
    uploaders: Sequence[MissionUploader],
    missions: Sequence[Mission],
    arm: bool,
    verify: bool,
    command_timeout_s: float,
    retries: int,
    on_status: Callable[[int, str], None] | None,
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
    # 2. arm
    if arm:
        for i, (up, mission) in enumerate(pairs):
            uav = _uav(up, mission)
            result = _command(
                up,
                MAV_CMD_COMPONENT_ARM_DISARM,
                [1.0],
                timeout_s=command_timeout_s,
                retries=retries,
            )
            if result != MAV_RESULT_ACCEPTED:
                still = _disarm([u for u, _ in pairs[:i]], command_timeout_s)
                armed = [_uav(*pairs[j]) for j in still]
                why = "no answer" if result is None else command_result_name(result)
                raise StartError(
                    f"uav{uav}",
                    f"UAV {uav} refused to arm ({why}); nothing was started"
                    + (f"; still armed: {armed}" if armed else "; the others were disarmed"),
                    armed=armed,
                )
            report.armed.append(uav)
            say(uav, "armed")
    # 3. start, each at its delay after the common start; ACKs are collected as they come
    report.scheduled_s = {_uav(up, m): m.start_delay_s for up, m in pairs}
    failure = _start_all(pairs, report, command_timeout_s, retries, say)
    if failure is not None:
        i, result = failure
        uav = _uav(*pairs[i])
        started = sorted(report.acked_at_s)
        pending = [up for up, m in pairs if _uav(up, m) not in report.acked_at_s]
        still = _disarm(pending, command_timeout_s) if arm else []
        why = "no answer" if result is None else command_result_name(result)
        flying = ", ".join(f"UAV {u}" for u in started) or "none"
        raise StartError(
            f"uav{uav}",
            f"UAV {uav} did not start its mission ({why}). Started and flying: {flying} "
            "(take control of them); the others were not started"
            + (" and were disarmed" if arm and not still else ""),
            started=started,
            armed=[pending[j].uav for j in still],
        )
    return report


def _start_all(
    pairs: list[tuple[MissionUploader, Mission]],
    report: StartReport,
    timeout_s: float,
    retries: int,
    say: Callable[[int, str], None],
) -> tuple[int, int | None] | None:
    """Send MISSION_START to each UAV at its delay; ``(index, result)`` of a failure.

    Several UAVs may share one link (one radio, several system ids): ACKs are read per
    link and handed to the UAV whose system sent them.
    """
    t0 = time.monotonic()
    due = {i: t0 + m.start_delay_s for i, (_, m) in enumerate(pairs)}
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
                return i, int(msg.result)
        for i in [i for i, at in deadline.items() if time.monotonic() > at]:
            if tries[i] > retries:
                return i, None
            _send(pairs[i][0], MAV_CMD_MISSION_START, [0.0, 0.0], tries[i])
            tries[i] += 1
            deadline[i] = time.monotonic() + timeout_s
        if due and not deadline:
            time.sleep(max(0.0, min(min(due.values()) - time.monotonic(), 0.05)))
    return None
