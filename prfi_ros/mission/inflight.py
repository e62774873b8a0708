"""Relays already in the air: switch them to new missions together, hold, or return.

- :func:`switch_missions`: after new missions were uploaded and verified on relays that
  are flying, ``MISSION_SET_CURRENT`` to the item after each mission's hold goes to every
  relay at its ``start_delay_s`` after one common moment (the start's own release,
  :mod:`~prfi_ros.mission.start`), confirmed by ``MISSION_CURRENT``. The new missions were
  built from a plan that starts where the relays are, so the take-off and the hold at its
  start point are skipped and the relays fly on from where they are without landing. A
  relay whose new plan waits before it moves (``start_delay_s`` > 0) is switched at the
  same moment to the hold at its start point (where it is) and released from there on
  time by a background thread, so the switch itself never waits for it. A later switch,
  hold or return of that relay cancels the pending release first: it would otherwise set
  the old mission's item on whatever mission the relay then flies (seen: a relay sent
  straight through a building after two switches during the take-off).
  ArduPilot and PX4 both take ``MISSION_SET_CURRENT`` in a running mission (PX4 while in
  mission mode).
- :func:`hold_position` / :func:`return_home`: a mode change (``MAV_CMD_DO_SET_MODE``)
  to the autopilot's position hold (ArduCopter LOITER, PX4 AUTO.LOITER) or its return
  (ArduCopter RTL, PX4 AUTO.RTL), acknowledged by the autopilot.
"""

from __future__ import annotations

import dataclasses
import threading
import time
import weakref
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from prfi_ros.mission.errors import StartError
from prfi_ros.mission.items import Mission
from prfi_ros.mission.results import command_result_name
from prfi_ros.mission.start import StartReport, release_from_hold
from prfi_ros.mission.timed import set_custom_mode
from prfi_ros.mission.uploader import MissionUploader

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
#: (custom main mode, sub mode) of the position hold and of the return, per MAV_AUTOPILOT.
MODES: dict[int, dict[str, tuple[float, float]]] = {
    MAV_AUTOPILOT_ARDUPILOTMEGA: {"hold": (5.0, 0.0), "return": (6.0, 0.0)},  # LOITER, RTL
    MAV_AUTOPILOT_PX4: {"hold": (4.0, 3.0), "return": (4.0, 5.0)},  # AUTO.LOITER, AUTO.RTL
}
MODE_NAMES = {"hold": "position hold", "return": "return to launch"}
#: A start delay shorter than this is no delay (s).
DELAY_EPS_S = 0.05


@dataclass
class SwitchReport:
    """When each relay (by UAV number) was sent its switch and when it confirmed it, s
    after the common moment (``switch_monotonic``, ``time.monotonic()``)."""

    switch_monotonic: float = 0.0
    sent_at_s: dict[int, float] = field(default_factory=dict)
    acked_at_s: dict[int, float] = field(default_factory=dict)
    #: Relays switched to the hold at their start point, released this much later (s).
    deferred_s: dict[int, float] = field(default_factory=dict)

    @property
    def spread_s(self) -> float:
        """Largest difference between the relays' confirmations, s."""
        times = list(self.acked_at_s.values())
        return max(times) - min(times) if times else 0.0


#: Pending deferred releases: each uploader's background release (cancel event, thread).
_PENDING: weakref.WeakKeyDictionary[MissionUploader, tuple[threading.Event, threading.Thread]] = (
    weakref.WeakKeyDictionary()
)
_PENDING_LOCK = threading.Lock()
#: How long (s) a cancel waits for the cancelled release's thread to end.
CANCEL_JOIN_S = 0.5


def cancel_deferred_release(uploaders: Sequence[MissionUploader]) -> None:
    """Cancel the background release still pending on any of ``uploaders`` and wait
    (bounded) until its thread has ended, so it sends nothing after this returns."""
    with _PENDING_LOCK:
        pending = [_PENDING.pop(up) for up in uploaders if up in _PENDING]
    for event, thread in pending:
        event.set()
        if thread is not threading.current_thread():
            thread.join(CANCEL_JOIN_S)


def _defer_release(
    later: list[tuple[MissionUploader, Mission]],
    timeout_s: float,
    retries: int,
    say: Callable[[int, str], None],
) -> None:
    """Release ``later``'s relays at their delays on a background thread, cancellable."""
    cancel = threading.Event()

    def run() -> None:
        release_from_hold(later, StartReport(), timeout_s, retries, say, cancel)
        with _PENDING_LOCK:
            for up, _ in later:
                if up in _PENDING and _PENDING[up][0] is cancel:
                    del _PENDING[up]

    thread = threading.Thread(target=run, name="deferred-release", daemon=True)
    with _PENDING_LOCK:
        for up, _ in later:
            _PENDING[up] = (cancel, thread)
    thread.start()


def switch_missions(
    uploaders: Sequence[MissionUploader],
    missions: Sequence[Mission],
    *,
    timeout_s: float = 1.0,
    retries: int = 3,
    on_status: Callable[[int, str], None] | None = None,
) -> SwitchReport:
    """Switch every flying relay to its (uploaded, verified) new mission at one moment.

    :class:`~prfi_ros.mission.errors.StartError` names the relay that did not take it;
    ``started`` then lists the relays that did switch.
    """
    say = on_status or (lambda _uav, _text: None)
    pairs = list(zip(uploaders, missions, strict=True))
    cancel_deferred_release(uploaders)
    waits = {i for i, (_, m) in enumerate(pairs) if m.start_delay_s > DELAY_EPS_S and m.hold_seq}
    later = [pairs[i] for i in sorted(waits)]
    # All at once: the item after the hold, or (a relay that waits first) the hold itself,
    # which MISSION_SET_CURRENT to (hold_seq - 1) + 1 gives, confirmed by seq >= hold_seq.
    now = [
        (
            up,
            dataclasses.replace(m, start_delay_s=0.0, hold_seq=int(m.hold_seq or 0) - (i in waits)),
        )
        for i, (up, m) in enumerate(pairs)
    ]
    start_report = StartReport()
    failed = release_from_hold(now, start_report, timeout_s, retries, say)
    report = SwitchReport(
        start_report.release_monotonic or time.monotonic(),
        dict(start_report.sent_at_s),
        dict(start_report.acked_at_s),
        {m.uav: m.start_delay_s for _, m in later},
    )
    if failed is None and later:
        _defer_release(later, timeout_s, retries, say)
    if failed is not None:
        index, reason = failed
        _, mission = pairs[index]
        raise StartError(
            f"uav{mission.uav}", f"UAV {mission.uav} {reason}", started=sorted(report.acked_at_s)
        )
    return report


def _set_mode(up: MissionUploader, which: str, timeout_s: float) -> str | None:
    """Change ``up``'s vehicle to its ``which`` mode; None if accepted, else the reason."""
    kind = up.autopilot.autopilot if up.autopilot is not None else MAV_AUTOPILOT_ARDUPILOTMEGA
    main, sub = MODES.get(kind, MODES[MAV_AUTOPILOT_ARDUPILOTMEGA])[which]
    result, texts = set_custom_mode(up, main, sub, timeout_s)
    if result == 0:
        return None
    why = "no answer" if result is None else command_result_name(result)
    return f"{MODE_NAMES[which]} refused ({why})" + (f": {texts}" if texts else "")


def hold_position(up: MissionUploader, timeout_s: float = 1.5) -> str | None:
    """The relay holds where it is; None when the autopilot took it, else the reason."""
    cancel_deferred_release([up])
    return _set_mode(up, "hold", timeout_s)


def return_home(up: MissionUploader, timeout_s: float = 1.5) -> str | None:
    """The relay returns to its launch point; None when the autopilot took it, else why."""
    cancel_deferred_release([up])
    return _set_mode(up, "return", timeout_s)
