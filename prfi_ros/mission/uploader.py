"""Upload a mission to one autopilot over MAVLink, download it back and compare.

Upload (MAVLink mission protocol, ``mission_type`` MISSION): we send ``MISSION_COUNT``; the
autopilot asks for each item with ``MISSION_REQUEST_INT`` (PX4, MAVSDK) or the legacy
``MISSION_REQUEST`` (ArduPilot) and we answer both with ``MISSION_ITEM_INT``; it ends with
``MISSION_ACK``. Whoever waits resends: with no request ``count_timeout_s`` after the count
we resend the count (at most ``max_retries`` times, then :class:`MissionTimeoutError`);
after an item the autopilot is the one waiting, and it re-requests what it did not get. We
never resend items on our own: a duplicate item resets MAVSDK's re-request timer and
ArduPilot answers it with ``INVALID_SEQUENCE``, so resending can only stall a transfer. If
the autopilot stays silent ``request_timeout_s`` after an item (it gave up: MAVSDK after
five requests, ArduPilot after 8 s), the transfer is restarted from the count, up to
``transfer_attempts`` in all. A repeated or out-of-order request is a re-request and is
answered (more than ``max_requests_per_item`` for one item is a
:class:`MissionProtocolError`). An ACK ``MAV_MISSION_INVALID_SEQUENCE``
mid-transfer is ArduPilot noting a duplicate item and is not fatal; any other error ACK ends
the transfer with :class:`MissionRejectedError`.

After an accepted upload the mission is downloaded (``MISSION_REQUEST_LIST``,
``MISSION_COUNT``, ``MISSION_REQUEST_INT`` per item, our ``MISSION_ACK``) and compared with
what was sent; a difference raises :class:`MissionVerifyError`. If the final ACK is lost
but the download matches, the upload counts as done (the report says so).

A failed upload never touches :attr:`MissionUploader.last_good`, the last mission this
uploader verified on the autopilot: the error message says the autopilot may now hold a
partial mission and that the upload can be retried. ArduPilot writes each item as it
arrives, so a transfer that fails after its first item leaves it a mix of the old and the
new mission: on ArduPilot the last good mission is then uploaded again (verified), and the
error says whether that worked (``restore_last_good``).
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

from prfi_ros.mission.compare import Mismatch, compare_items
from prfi_ros.mission.errors import (
    MissionConfigError,
    MissionError,
    MissionProtocolError,
    MissionRejectedError,
    MissionTimeoutError,
    MissionVerifyError,
)
from prfi_ros.mission.items import Mission, MissionItem, item_from_message
from prfi_ros.mission.link import Heartbeat, MavLink
from prfi_ros.mission.profiles import MAV_AUTOPILOT_GENERIC, get_profile
from prfi_ros.mission.results import (
    MAV_MISSION_ACCEPTED,
    MAV_MISSION_INVALID_SEQUENCE,
    explain_mission_result,
    mission_result_name,
)

MAV_MISSION_TYPE_MISSION = 0
MAV_COMP_ID_AUTOPILOT1 = 1
MAV_AUTOPILOT_ARDUPILOTMEGA = 3


class _Stalled(Exception):
    """The autopilot went quiet mid-upload; the transfer may be restarted."""


@dataclass(frozen=True)
class ProtocolSettings:
    """Timeouts (s) and retry bounds of the mission protocol.

    - ``count_timeout_s``: wait for the reply to MISSION_COUNT or MISSION_REQUEST_LIST
      before resending it (at most ``max_retries`` times).
    - ``item_timeout_s``: download: wait for an item before requesting it again (at most
      ``max_retries`` times).
    - ``request_timeout_s``: upload: the autopilot re-requests lost items itself (PX4 and
      MAVSDK every 0.25-0.5 s, ArduPilot every 1 s); this much silence after an item means
      the transfer stalled, and it is restarted from MISSION_COUNT, at most
      ``transfer_attempts`` times in all.
    - ``max_requests_per_item``: more requests than this for one item is a protocol error.
    - ``heartbeat_timeout_s``: wait for the autopilot's heartbeat.
    - ``restore_last_good``: after a failed transfer on ArduPilot (which writes each item
      as it arrives), upload the last verified mission again.
    """

    count_timeout_s: float = 1.5
    item_timeout_s: float = 0.25
    request_timeout_s: float = 2.5
    max_retries: int = 5
    transfer_attempts: int = 3
    max_requests_per_item: int = 12
    heartbeat_timeout_s: float = 5.0
    restore_last_good: bool = True

    def __post_init__(self) -> None:
        for name in (
            "count_timeout_s",
            "item_timeout_s",
            "request_timeout_s",
            "heartbeat_timeout_s",
        ):
            if not getattr(self, name) > 0:
                raise MissionConfigError(name, f"{getattr(self, name)!r} must be positive")
        if not (isinstance(self.transfer_attempts, int) and self.transfer_attempts >= 1):
            raise MissionConfigError(
                "transfer_attempts", f"{self.transfer_attempts!r} must be an integer >= 1"
            )
        for name in ("max_retries", "max_requests_per_item"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 0):
                raise MissionConfigError(name, f"{getattr(self, name)!r} must be an integer >= 0")


@dataclass(frozen=True)
class UploadStatus:
    """A progress event: ``state`` is connecting, uploading, verifying, done or failed."""

    uav: int | None
    state: str
    message: str
    sent: int = 0
    total: int = 0


@dataclass
class UploadReport:
    """How an upload went (counts are of resends and re-requests, a measure of link loss)."""

    uav: int | None
    system: int
    items: int
    fingerprint: str
    duration_s: float = 0.0
    count_resends: int = 0
    restarts: int = 0
    rerequests: int = 0
    legacy_requests: int = 0
    invalid_sequence_acks: int = 0
    final_ack: bool = False
    verified: bool = False
    notes: list[str] = field(default_factory=list)


class MissionUploader:
    """Uploads missions to one autopilot (``target_system``) and remembers the last good one.

    ``link`` is a connection string (see :mod:`prfi_ros.mission.link`) or an open
    :class:`~prfi_ros.mission.link.MavLink`. ``target_system`` ``None`` means the first
    autopilot heard. ``on_status`` receives :class:`UploadStatus` events.
    """

    def __init__(
        self,
        link: str | MavLink,
        target_system: int | None = None,
        target_component: int = MAV_COMP_ID_AUTOPILOT1,
        *,
        uav: int | None = None,
        settings: ProtocolSettings | None = None,
        on_status: Callable[[UploadStatus], None] | None = None,
    ) -> None:
        if target_system is not None and not 1 <= int(target_system) <= 255:
            raise MissionConfigError(
                self._field(uav, "system_id"), f"system id {target_system} is not in 1..255"
            )
        self.uav = uav
        self.settings = settings or ProtocolSettings()
        self.link = (
            link
            if isinstance(link, MavLink)
            else MavLink(link, field=self._field(uav, "connection"))
        )
        self.target_system = target_system
        self.target_component = target_component
        self.on_status = on_status
        self.autopilot: Heartbeat | None = None
        self.last_good: Mission | None = None
        self.last_error: MissionError | None = None
        self._count_sent = self._transfer_started = False

    @staticmethod
    def _field(uav: int | None, name: str) -> str:
        return f"uav{uav}.{name}" if uav is not None else name

    @property
    def who(self) -> str:
        """``UAV 2 (system 3)`` for messages."""
        uav = f"UAV {self.uav} " if self.uav is not None else ""
        return f"{uav}(system {self.target_system})"

    def _emit(self, state: str, message: str, sent: int = 0, total: int = 0) -> None:
        if self.on_status is not None:
            self.on_status(UploadStatus(self.uav, state, message, sent, total))

    # -- connection -------------------------------------------------------------------

    def connect(self, timeout_s: float | None = None) -> Heartbeat:
        """Wait for the autopilot's heartbeat; learn its system id if none was given."""
        if self.autopilot is not None:
            return self.autopilot
        self._emit("connecting", f"waiting for a heartbeat on {self.link.name}")
        self.link.heartbeat()
        beat = self.link.wait_autopilot(
            self.target_system, timeout_s or self.settings.heartbeat_timeout_s
        )
        self.target_system = beat.system
        self.autopilot = beat
        return beat

    def check_profile(self, profile_name: str) -> None:
        """Refuse a mission written for another autopilot family than the one heard."""
        profile = get_profile(profile_name)
        beat = self.connect()
        if beat.autopilot not in (MAV_AUTOPILOT_GENERIC, profile.mav_autopilot):
            raise MissionConfigError(
                self._field(self.uav, "autopilot"),
                f"{self.who} is {beat.autopilot_name} but the mission was written for "
                f"{profile.name}; rebuild it with --autopilot matching the vehicle",
            )

    def close(self) -> None:
        """Close the link."""
        self.link.close()

    def _from_target(self, msg: Any) -> bool:
        if not self.link.addressed_to_us(msg, self.target_system):
            return False
        return getattr(msg, "mission_type", MAV_MISSION_TYPE_MISSION) == MAV_MISSION_TYPE_MISSION

    # -- upload -----------------------------------------------------------------------

    def upload(self, mission: Mission, *, verify: bool = True) -> UploadReport:
        """Send ``mission``, then (``verify``) download it back and compare.

        On success :attr:`last_good` becomes ``mission``. On failure a
        :class:`~prfi_ros.mission.errors.MissionError` is raised; :attr:`last_good` keeps the
        previous verified mission and :attr:`last_error` the error.
        """
        with self.link.lock:
            return self._upload_checked(mission, verify)

    def _upload_checked(self, mission: Mission, verify: bool) -> UploadReport:
        self._count_sent = self._transfer_started = False
        try:
            self.check_profile(mission.profile)
            report = self._upload(mission)
            if verify or not report.final_ack:
                self._emit("verifying", "downloading the mission back", 0, mission.count)
                try:
                    mismatches = self.verify(mission)
                except MissionError as exc:
                    if report.final_ack:
                        raise
                    raise MissionTimeoutError(
                        self._field(self.uav, "upload"),
                        f"{self.who} never acknowledged the last item, and the download "
                        f"to check it failed too ({exc.message})",
                    ) from exc
                if mismatches:
                    shown = "; ".join(str(m) for m in mismatches[:5])
                    more = f" (+{len(mismatches) - 5} more)" if len(mismatches) > 5 else ""
                    raise MissionVerifyError(
                        self._field(self.uav, "verify"),
                        f"{self.who} holds a mission different from the one sent: {shown}{more}",
                        mismatches,
                    )
                report.verified = True
                if not report.final_ack:
                    report.notes.append(
                        "the final MISSION_ACK was lost; the download matches, so the mission "
                        "is in place"
                    )
        except MissionError as exc:
            exc = self._with_signing_hint(exc)
            restored = self._restore_last_good()
            self.last_error = self._with_recovery_hint(exc, restored)
            self._emit("failed", str(self.last_error))
            raise self.last_error from None
        self.last_good = mission
        self.last_error = None
        self._emit("done", f"mission {mission.fingerprint} in place", mission.count, mission.count)
        return report

    def _with_signing_hint(self, exc: MissionError) -> MissionError:
        """A silent or unheard vehicle: say if signing is why (a vehicle that requires it
        drops unsigned messages; a wrong key drops both ways)."""
        if isinstance(exc, MissionTimeoutError) and not getattr(exc, "_signing_hint", False):
            exc.message = self.link.with_signing_hint(exc.message)
            exc.args = (exc.message,)
            exc._signing_hint = True  # type: ignore[attr-defined]
        return exc

    def _restore_last_good(self) -> str | None:
        """After a failed transfer on ArduPilot, which writes each item as it arrives (so it
        now holds a mix of the two missions), upload :attr:`last_good` again, verified.
        ``None``: nothing to restore (no item went, no last good mission, or an autopilot
        that keeps its mission until a transfer completes); ``''``: restored; else why
        the restore failed. One transfer attempt with at most two resends of the count."""
        good = self.last_good
        kind = self.autopilot.autopilot if self.autopilot is not None else None
        if not (self._transfer_started and good is not None and self.settings.restore_last_good):
            return None
        if kind != MAV_AUTOPILOT_ARDUPILOTMEGA:
            return None
        settings = self.settings
        self.settings = replace(settings, max_retries=min(settings.max_retries, 2),
                                transfer_attempts=1)  # fmt: skip
        self._emit("uploading", f"restoring the last verified mission {good.fingerprint}")
        try:
            self._upload(good)
            mismatches = self.verify(good)
        except MissionError as err:
            return err.message
        finally:
            self.settings = settings
            self._transfer_started = True  # the failed transfer's state, for the hint
        return f"it holds another mission ({mismatches[0]})" if mismatches else ""

    def _with_recovery_hint(self, exc: MissionError, restored: str | None = None) -> MissionError:
        """Say what the autopilot holds now and that the upload can be retried;
        ``restored`` is :meth:`_restore_last_good`'s answer (also left on the error as
        ``exc.restored``: True, False, or None when no restore was tried)."""
        exc.restored = None if restored is None else not restored  # type: ignore[attr-defined]
        if getattr(exc, "_hinted", False) or not self._count_sent:
            return exc
        good = (
            f"the last mission verified on it is {self.last_good.fingerprint}"
            if self.last_good is not None
            else "no mission has been verified on it yet"
        )
        if restored == "":
            state = (
                "ArduPilot writes items as they arrive, so the last verified mission was "
                "uploaded again and verified: the autopilot holds it"
            )
        elif restored is not None:
            state = (
                "The autopilot may now hold a mix of the old and the new mission (ArduPilot "
                f"writes items as they arrive) and uploading the old one again failed "
                f"({restored}): do not start it; in flight, hold or take control"
            )
        elif self._transfer_started:
            state = "The autopilot may now hold a partial or old mission: do not start it"
        else:
            state = "No item was transferred"
        exc.message = f"{exc.message}. {state}; {good}; retry the upload."
        exc.args = (exc.message,)
        exc._hinted = True  # type: ignore[attr-defined]
        return exc

    def _send_item(self, item: MissionItem) -> None:
        self.link.mav.mission_item_int_send(
            self.target_system,
            self.target_component,
            item.seq,
            item.frame,
            item.command,
            item.current,
            item.autocontinue,
            item.param1,
            item.param2,
            item.param3,
            item.param4,
            item.x,
            item.y,
            item.z,
            MAV_MISSION_TYPE_MISSION,
        )

    def _upload(self, mission: Mission) -> UploadReport:
        s = self.settings
        n = mission.count
        if n == 0:
            raise MissionConfigError(self._field(self.uav, "mission"), "the mission is empty")
        report = UploadReport(self.uav, self.target_system, n, mission.fingerprint)
        t0 = time.monotonic()
        self._count_sent = True
        for attempt in range(1, s.transfer_attempts + 1):
            try:
                self._transfer(mission, report)
                break
            except _Stalled as stall:
                if attempt == s.transfer_attempts:
                    raise MissionTimeoutError(
                        self._field(self.uav, "upload"),
                        f"{self.who} stopped requesting items ({stall}); "
                        f"{attempt} attempt{'s' if attempt > 1 else ''}",
                    ) from None
                report.restarts += 1
                report.notes.append(f"restarted the transfer after: {stall}")
        report.duration_s = time.monotonic() - t0
        return report

    def _transfer(self, mission: Mission, report: UploadReport) -> None:
        """One transfer from MISSION_COUNT to the final ACK (or to silence after the last
        item, left for the download to settle)."""
        s = self.settings
        items = mission.items
        n = len(items)

        def send_count() -> None:
            self.link.mav.mission_count_send(
                self.target_system, self.target_component, n, MAV_MISSION_TYPE_MISSION
            )

        self._emit("uploading", f"sending {n} items", 0, n)
        send_count()
        deadline = time.monotonic() + s.count_timeout_s
        last_sent: int | None = None
        highest = -1
        count_tries = 1
        requests: Counter[int] = Counter()
        types = ["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"]
        while True:
            msg = self.link.recv(types, deadline, self._from_target)
            if msg is None:
                if last_sent is None:  # nobody took the count
                    if count_tries > s.max_retries:
                        raise MissionTimeoutError(
                            self._field(self.uav, "upload"),
                            f"{self.who} did not answer MISSION_COUNT ({n} items) after "
                            f"{count_tries} tries {s.count_timeout_s:g} s apart; check the "
                            "link, the system id and that the autopilot is not busy with "
                            "another transfer",
                        )
                    count_tries += 1
                    report.count_resends += 1
                    send_count()
                    deadline = time.monotonic() + s.count_timeout_s
                    continue
                if highest == n - 1:
                    return  # every item went out; only the final ACK is missing
                raise _Stalled(
                    f"no request for {s.request_timeout_s:g} s after item {last_sent} of {n}"
                )
            kind = msg.get_type()
            if kind == "MISSION_ACK":
                if msg.type == MAV_MISSION_ACCEPTED:
                    if highest == n - 1:
                        report.final_ack = True
                        return
                    continue  # a stale ACK from an earlier transfer
                if msg.type == MAV_MISSION_INVALID_SEQUENCE and highest >= 0:
                    report.invalid_sequence_acks += 1
                    continue
                raise self._rejected(msg.type, last_sent, items)
            seq = int(msg.seq)
            self._transfer_started = True
            if not 0 <= seq < n:
                raise MissionProtocolError(
                    self._field(self.uav, "upload"),
                    f"{self.who} asked for item {seq} of a {n}-item mission",
                )
            requests[seq] += 1
            if requests[seq] > s.max_requests_per_item:
                raise MissionProtocolError(
                    self._field(self.uav, "upload"),
                    f"{self.who} asked for item {seq} {requests[seq]} times without moving "
                    "on; the link loses too much or the autopilot silently refuses "
                    f"{items[seq].describe()}",
                )
            if requests[seq] > 1 or seq < highest:
                report.rerequests += 1
            if kind == "MISSION_REQUEST":
                report.legacy_requests += 1
            if seq > highest:
                highest = seq
                self._emit("uploading", f"item {seq + 1}/{n}", seq + 1, n)
            self._send_item(items[seq])
            last_sent = seq
            # The autopilot drives the transfer: it re-requests what it did not get. We only
            # wait, and call the transfer stalled after request_timeout_s of silence.
            deadline = time.monotonic() + s.request_timeout_s

    def _rejected(
        self, result: int, last_sent: int | None, items: tuple[MissionItem, ...]
    ) -> MissionRejectedError:
        what = items[last_sent].describe() if last_sent is not None else "the mission count"
        return MissionRejectedError(
            self._field(self.uav, "upload"),
            f"{self.who} rejected the mission with {mission_result_name(result)}: "
            f"{explain_mission_result(result)} (last sent: {what})",
            result=result,
            seq=last_sent,
        )

    # -- download ---------------------------------------------------------------------

    def download(self) -> tuple[MissionItem, ...]:
        """The mission the autopilot holds now.

        We are the receiver here: an item that does not come within ``item_timeout_s`` is
        requested again (``max_retries`` times). If the autopilot gave up on the transfer,
        the download restarts from MISSION_REQUEST_LIST, up to ``transfer_attempts`` in all.
        """
        with self.link.lock:
            try:
                return self._download()
            except MissionTimeoutError as exc:
                raise self._with_signing_hint(exc) from None

    def _download(self) -> tuple[MissionItem, ...]:
        self.connect()
        s = self.settings
        got: dict[int, MissionItem] = {}
        count = 0
        for attempt in range(1, s.transfer_attempts + 1):
            # From item 0 again: MAVSDK serves a new transfer only in sequence.
            got.clear()
            count = int(self._download_count().count)
            try:
                for seq in range(count):
                    got[seq] = self._download_item(seq)
                    self._emit("verifying", f"item {seq + 1}/{count}", seq + 1, count)
                break
            except _Stalled as stall:
                if attempt == s.transfer_attempts:
                    raise MissionTimeoutError(
                        self._field(self.uav, "download"),
                        f"{self.who} {stall}; {attempt} download attempt"
                        f"{'s' if attempt > 1 else ''}",
                    ) from None
        self.link.mav.mission_ack_send(
            self.target_system,
            self.target_component,
            MAV_MISSION_ACCEPTED,
            MAV_MISSION_TYPE_MISSION,
        )
        return tuple(got[seq] for seq in range(count))

    def _exchange(
        self, send: Callable[[], None], types: list[str], timeout: float, accept: Any
    ) -> Any | None:
        """Send, wait for one of ``types``; resend up to ``max_retries`` times."""
        for _ in range(self.settings.max_retries + 1):
            send()
            msg = self.link.recv([*types, "MISSION_ACK"], time.monotonic() + timeout, accept)
            if msg is None:
                continue
            if msg.get_type() == "MISSION_ACK":
                if msg.type in (MAV_MISSION_ACCEPTED, MAV_MISSION_INVALID_SEQUENCE):
                    continue  # late ACK of an earlier transfer
                raise MissionRejectedError(
                    self._field(self.uav, "download"),
                    f"{self.who} refused the download with {mission_result_name(msg.type)}: "
                    f"{explain_mission_result(msg.type)}",
                    result=msg.type,
                )
            return msg
        return None

    def _download_count(self) -> Any:
        s = self.settings
        msg = self._exchange(
            lambda: self.link.mav.mission_request_list_send(
                self.target_system, self.target_component, MAV_MISSION_TYPE_MISSION
            ),
            ["MISSION_COUNT"],
            s.count_timeout_s,
            self._from_target,
        )
        if msg is None:
            raise MissionTimeoutError(
                self._field(self.uav, "download"),
                f"{self.who} did not answer MISSION_REQUEST_LIST after {s.max_retries + 1} "
                f"tries {s.count_timeout_s:g} s apart",
            )
        return msg

    def _download_item(self, seq: int) -> MissionItem:
        s = self.settings

        def is_item(m: Any) -> bool:
            if not self._from_target(m):
                return False
            return m.get_type() == "MISSION_ACK" or int(m.seq) == seq

        msg = self._exchange(
            lambda: self.link.mav.mission_request_int_send(
                self.target_system, self.target_component, seq, MAV_MISSION_TYPE_MISSION
            ),
            ["MISSION_ITEM_INT", "MISSION_ITEM"],
            s.item_timeout_s,
            is_item,
        )
        if msg is None:
            raise _Stalled(
                f"did not send item {seq} after {s.max_retries + 1} requests "
                f"{s.item_timeout_s:g} s apart"
            )
        return item_from_message(msg)

    def verify(self, mission: Mission) -> list[Mismatch]:
        """Download the autopilot's mission and list how it differs from ``mission``."""
        return compare_items(mission.items, self.download(), mission.profile)
