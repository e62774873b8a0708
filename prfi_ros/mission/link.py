"""A MAVLink connection to one autopilot, with bounded waits and a ground-station heartbeat.

Connection strings (pymavlink's, checked here so a typo gets a clear error):

- ``udpin:HOST:PORT``: listen (the autopilot sends to us; e.g. ``udpin:0.0.0.0:14550``);
- ``udpout:HOST:PORT``, ``udp:HOST:PORT`` (= udpin), ``udpbcast:HOST:PORT``;
- ``tcp:HOST:PORT`` (connect), ``tcpin:HOST:PORT`` (listen);
- ``serial:DEVICE[:BAUD]`` or a device path ``/dev/ttyUSB0[,BAUD]`` / ``COM3[,BAUD]``
  (default 57600 baud).

>>> parse_connection("udpin:127.0.0.1:14550")
('udpin:127.0.0.1:14550', None)
>>> parse_connection("serial:/dev/ttyACM0:115200")
('/dev/ttyACM0', 115200)
>>> try:
...     parse_connection("udp:localhost")
... except MissionConfigError as err:
...     print(err.field, "|", err.message)
connection | 'udp:localhost' needs HOST:PORT after 'udp:' (e.g. udp:127.0.0.1:14550)
"""

from __future__ import annotations

import collections
import contextlib
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from prfi_ros.mission.errors import LinkError, MissionConfigError

NET_SCHEMES = ("udpin", "udpout", "udpbcast", "udp", "tcpin", "tcp")
DEFAULT_BAUD = 57600
#: Our identity: a ground station (``MAV_COMP_ID_MISSIONPLANNER``).
GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = 190
MAV_TYPE_GCS = 6
MAV_AUTOPILOT_INVALID = 8
AUTOPILOT_NAMES = {0: "generic", 3: "ArduPilot", 12: "PX4", 8: "none"}


@dataclass(frozen=True)
class Heartbeat:
    """Who answered: system and component id, ``MAV_AUTOPILOT`` and ``MAV_TYPE``."""

    system: int
    component: int
    autopilot: int
    vehicle_type: int

    @property
    def autopilot_name(self) -> str:
        """``PX4``, ``ArduPilot``, ``generic`` ..."""
        return AUTOPILOT_NAMES.get(self.autopilot, f"MAV_AUTOPILOT {self.autopilot}")


def parse_connection(text: str, field: str = "connection") -> tuple[str, int | None]:
    """Check a connection string; return (pymavlink device, baud or ``None`` for networks)."""
    text = str(text).strip()
    scheme, sep, rest = text.partition(":")
    if sep and scheme in NET_SCHEMES:
        host, sep2, port = rest.rpartition(":")
        if not sep2 or not host or not port:
            raise MissionConfigError(
                field,
                f"{text!r} needs HOST:PORT after '{scheme}:' (e.g. {scheme}:127.0.0.1:14550)",
            )
        if not port.isdigit() or not 0 <= int(port) <= 65535:
            raise MissionConfigError(field, f"{text!r}: port {port!r} is not in 0..65535")
        return text, None
    if sep and scheme == "serial":
        device, sep2, baud = rest.rpartition(":")
        if not sep2:
            device, baud = rest, str(DEFAULT_BAUD)
        return device, _baud(baud, text, field)
    if text.startswith("/dev/") or text.upper().startswith("COM"):
        device, sep2, baud = text.partition(",")
        return device, _baud(baud, text, field) if sep2 else DEFAULT_BAUD
    raise MissionConfigError(
        field,
        f"unrecognised connection {text!r}; use udpin:HOST:PORT, udpout:HOST:PORT, "
        "tcp:HOST:PORT, tcpin:HOST:PORT, serial:DEVICE[:BAUD] or /dev/DEVICE[,BAUD]",
    )


def _baud(text: str, whole: str, field: str) -> int:
    if not text.isdigit() or int(text) <= 0:
        raise MissionConfigError(field, f"{whole!r}: baud rate {text!r} is not a positive integer")
    return int(text)


class MavLink:
    """One MAVLink connection, as a ground station.

    Every wait is bounded by a deadline; while waiting, a GCS heartbeat goes out every
    ``heartbeat_period_s`` (a UDP autopilot that listens needs to hear us first). Several
    uploaders may share one link (one radio, several system ids); :attr:`lock` keeps their
    transfers one at a time.
    """

    def __init__(
        self,
        connection: str | Any,
        *,
        source_system: int = GCS_SYSTEM_ID,
        source_component: int = GCS_COMPONENT_ID,
        heartbeat_period_s: float = 1.0,
        field: str = "connection",
    ) -> None:
        from prfi_ros.mission._mavlink import mavutil

        self.field = field
        self.heartbeat_period_s = heartbeat_period_s
        self._last_heartbeat = -1e9
        if isinstance(connection, str):
            device, baud = parse_connection(connection, field)
            self.name = connection
            try:
                kwargs: dict[str, Any] = {
                    "source_system": source_system,
                    "source_component": source_component,
                    "autoreconnect": False,
                }
                if baud is not None:
                    kwargs["baud"] = baud
                else:
                    kwargs["retries"] = 1
                self.conn = mavutil.mavlink_connection(device, **kwargs)
            except (OSError, ValueError) as exc:
                raise LinkError(field, f"cannot open {connection!r}: {exc}") from exc
            except ImportError as exc:  # pymavlink imports pyserial only for serial links
                raise LinkError(
                    field,
                    f"cannot open {connection!r}: serial links need the pyserial package, "
                    f"which is not installed ({exc}); install it or use a udp/tcp connection",
                ) from exc
        else:  # an open pymavlink connection (the ROS node shares one)
            self.conn = connection
            self.name = getattr(connection, "address", repr(connection))
        self.mav = self.conn.mav
        self.system = source_system
        self.component = source_component
        #: Held for a whole transfer or start: one exchange at a time on a shared link.
        self.lock = threading.RLock()
        #: The last STATUSTEXTs heard while waiting for anything (autopilots give the reason
        #: for a refused arm or mode change only there): ``(system, monotonic time, text)``.
        self.statustexts: collections.deque[tuple[int, float, str]] = collections.deque(maxlen=64)

    def heartbeat(self) -> None:
        """Send a GCS heartbeat now."""
        self.mav.heartbeat_send(MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID, 0, 0, 0)
        self._last_heartbeat = time.monotonic()

    def _keepalive(self) -> None:
        if time.monotonic() - self._last_heartbeat >= self.heartbeat_period_s:
            self.heartbeat()

    def recv(
        self,
        types: Iterable[str],
        deadline: float,
        accept: Callable[[Any], bool] | None = None,
    ) -> Any | None:
        """The next message of one of ``types`` that ``accept`` takes, or ``None`` at
        ``deadline`` (a ``time.monotonic()`` value)."""
        wanted = list(types)
        keep_texts = "STATUSTEXT" not in wanted
        if keep_texts:
            wanted.append("STATUSTEXT")
        while True:
            self._keepalive()
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            try:
                msg = self.conn.recv_match(
                    type=wanted, blocking=True, timeout=min(left, self.heartbeat_period_s)
                )
            except OSError as exc:
                raise LinkError(self.field, f"link {self.name!r} failed: {exc}") from exc
            if msg is None:
                continue
            if msg.get_type() == "STATUSTEXT":
                self.statustexts.append((msg.get_srcSystem(), time.monotonic(), str(msg.text)))
                if keep_texts:
                    continue
            if accept is None or accept(msg):
                return msg

    def texts_since(self, system: int, since: float) -> list[str]:
        """STATUSTEXTs from ``system`` heard at or after ``since`` (``time.monotonic()``)."""
        return [text for sys_, at, text in self.statustexts if sys_ == system and at >= since]

    def addressed_to_us(self, msg: Any, system: int) -> bool:
        """True if ``msg`` comes from ``system`` and targets us (or everyone)."""
        if msg.get_srcSystem() != system:
            return False
        target = getattr(msg, "target_system", 0)
        return target in (0, self.system)

    def wait_autopilot(self, system: int | None, timeout_s: float) -> Heartbeat:
        """Wait for an autopilot heartbeat (from ``system``, or the first one heard)."""
        deadline = time.monotonic() + timeout_s

        def from_autopilot(msg: Any) -> bool:
            if msg.autopilot == MAV_AUTOPILOT_INVALID or msg.type == MAV_TYPE_GCS:
                return False
            return system is None or msg.get_srcSystem() == system

        msg = self.recv(["HEARTBEAT"], deadline, from_autopilot)
        if msg is None:
            who = f"autopilot system {system}" if system is not None else "any autopilot"
            raise LinkError(
                self.field,
                f"no heartbeat from {who} on {self.name!r} within {timeout_s:g} s; check the "
                "connection string, that the autopilot is powered and its system id",
            )
        return Heartbeat(msg.get_srcSystem(), msg.get_srcComponent(), msg.autopilot, msg.type)

    def close(self) -> None:
        """Close the connection (idempotent)."""
        with contextlib.suppress(OSError):
            self.conn.close()
