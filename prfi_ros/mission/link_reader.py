"""One MAVLink connection per vehicle link, read all the time, shared with upload and start.

A :class:`TelemetryLink` is a :class:`~prfi_ros.mission.link.MavLink` with its own reader
thread (:meth:`~prfi_ros.mission.link.MavLink.start_reader`) and a
:class:`~prfi_ros.mission.vehicle_state.TelemetryMonitor` on it: the reader owns the
connection, every message passes the monitor's hook as it comes, and uploads, downloads
and the start (which hold ``MavLink.lock`` for their exchange) get their replies from the
reader. While the link is idle the reader sends our ground-station heartbeat once a second
and asks each vehicle for the telemetry streams (``SET_MESSAGE_INTERVAL``:
GLOBAL_POSITION_INT at ``rate_hz``, SYS_STATUS, GPS_RAW_INT and MISSION_CURRENT at 1-2 Hz;
ArduPilot sends only what it is asked for): on its first heartbeat, when it comes back
after a silence, and while its positions stay away.

:class:`LinkPool` opens one :class:`TelemetryLink` per connection string (several vehicles
on one radio share it) and hands the same MavLink to the uploaders.
"""

from __future__ import annotations

import functools
import threading
import time
from collections.abc import Callable, Iterable

from prfi_ros.mission.errors import LinkError
from prfi_ros.mission.link import MavLink
from prfi_ros.mission.telemetry import request_messages
from prfi_ros.mission.vehicle_state import TelemetryMonitor, VehicleState

#: Message id -> rate (Hz) asked for, besides GLOBAL_POSITION_INT (33) at ``rate_hz``.
STREAM_RATES_HZ = {1: 1.0, 24: 1.0, 42: 2.0}
#: Ask again when no position came for this long while heartbeats do, s.
RE_REQUEST_S = 3.0


class TelemetryLink:
    """A MavLink, its :class:`TelemetryMonitor` for ``systems`` and its reader."""

    def __init__(
        self,
        link: MavLink,
        systems: Iterable[int],
        *,
        rate_hz: float = 5.0,
        on_message: Callable[[int, str, VehicleState], None] | None = None,
    ) -> None:
        self.link = link
        self.systems = sorted({int(s) for s in systems})
        self.rate_hz = float(rate_hz)
        self.monitor = TelemetryMonitor(link, self.systems, on_message)
        self._asked: dict[int, float] = {}  # system -> when the streams were last asked for
        self._beat: dict[int, float | None] = {}
        link.start_reader(self._ask_streams)

    def _ask_streams(self) -> None:
        now = time.monotonic()
        for system in self.systems:
            state = self.monitor.state(system)
            if state.heartbeat_at is None:
                continue
            before = self._beat.get(system)
            back = before is not None and state.heartbeat_at - before > RE_REQUEST_S
            self._beat[system] = state.heartbeat_at
            asked = self._asked.get(system)
            silent = state.position_at is None or now - state.position_at > RE_REQUEST_S
            if asked is None or back or (silent and now - asked > RE_REQUEST_S):
                self.request_streams(system)
                self._asked[system] = now

    def request_streams(self, system: int) -> None:
        """Ask ``system`` for the telemetry streams (see the module doc)."""
        request_messages(self.link, system, {33: self.rate_hz, **STREAM_RATES_HZ})

    def state(self, system: int) -> VehicleState:
        """What ``system`` last said."""
        return self.monitor.state(system)

    def close(self) -> None:
        """Stop the reader, remove the hook and close the link."""
        self.monitor.close()
        self.link.close()


class LinkPool:
    """One :class:`TelemetryLink` per connection string, opened on first use with
    ``open_link(connection)``; ``systems[connection]`` are the vehicles on it;
    ``on_message(connection, system, kind, state)`` is each link's message callback."""

    def __init__(
        self,
        open_link: Callable[[str], MavLink],
        systems: dict[str, list[int]],
        *,
        rate_hz: float = 5.0,
        on_message: Callable[[str, int, str, VehicleState], None] | None = None,
    ) -> None:
        self.open_link = open_link
        self.systems = systems
        self.rate_hz = rate_hz
        self.on_message = on_message
        self._links: dict[str, TelemetryLink] = {}
        self._locks = {connection: threading.Lock() for connection in systems}
        self._closed = False

    def get(self, connection: str) -> TelemetryLink:
        """The connection's link, opened now if it is not open yet (blocks meanwhile; a
        :class:`~prfi_ros.mission.errors.LinkError` if it cannot be opened)."""
        with self._locks[connection]:
            found = self._links.get(connection)
            if found is None and not self._closed:
                found = TelemetryLink(
                    self.open_link(connection),
                    self.systems[connection],
                    rate_hz=self.rate_hz,
                    on_message=(
                        None
                        if self.on_message is None
                        else functools.partial(self.on_message, connection)
                    ),
                )
                self._links[connection] = found
            if self._closed:  # closed meanwhile (shut down)
                if found is not None:
                    found.close()
                raise LinkError(connection, "the node is shutting down; the link is closed")
            return found

    def opened(self, connection: str) -> TelemetryLink | None:
        """The connection's link if it is open."""
        return self._links.get(connection)

    def close(self) -> None:
        """Close every link (one being opened is closed when its opening ends)."""
        self._closed = True
        for connection in list(self._links):
            found = self._links.pop(connection, None)
            if found is not None:
                found.close()
