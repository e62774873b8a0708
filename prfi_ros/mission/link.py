"""A MAVLink connection to one autopilot, with bounded waits and a ground-station heartbeat.

Connection strings (pymavlink's, checked here so a typo gets a clear error):

- ``udpin:HOST:PORT``: listen (the autopilot sends to us; e.g. ``udpin:0.0.0.0:14550``);
- ``udpout:HOST:PORT``, ``udp:HOST:PORT`` (= udpin), ``udpbcast:HOST:PORT``;
- ``tcp:HOST:PORT`` (connect), ``tcpin:HOST:PORT`` (listen);
- ``serial:DEVICE[:BAUD]`` or a device path ``/dev/ttyUSB0[,BAUD]`` / ``COM3[,BAUD]``
  (default 57600 baud).

A vehicle may not be up yet: ``connect_timeout_s`` is how long the link waits for it. A
``tcp:`` connection that is refused is retried every :data:`CONNECT_RETRY_S` until then, and
the first heartbeat is awaited until then too (UDP needs no reopening: our heartbeats go out
until the vehicle's port exists and it answers).

A link may have a reader of its own (:meth:`MavLink.start_reader`, the ROS bridge's
telemetry): a thread then reads the connection all the time, so pymavlink's message hooks
see every message as it comes, and :meth:`MavLink.recv` takes its messages from the
reader. Messages are kept for ``recv`` while an exchange holds :attr:`MavLink.lock` (from
its start on), or within :data:`RECV_GRACE_S` of another thread's last ``recv`` call or
message sent (an exchange without the lock); the rest are dropped once the hooks have seen
them, so an exchange never finds a backlog. Without the lock, ``recv`` also skips what has
waited longer than :data:`STALE_S`.

With a :class:`~prfi_ros.mission.signing.SigningConfig` every message we send is signed
(MAVLink 2 signing) and messages from the link are checked: a wrong signature or a replayed
timestamp is always dropped, an unsigned message unless ``require_signed`` is off.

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
import socket
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from prfi_ros.mission._wire import install_decoder
from prfi_ros.mission.errors import LinkError, MissionConfigError, MissionError
from prfi_ros.mission.signing import (
    SigningConfig,
    signature_checker,
    signing_timestamp,
)

NET_SCHEMES = ("udpin", "udpout", "udpbcast", "udp", "tcpin", "tcp")
DEFAULT_BAUD = 57600
#: Our identity: a ground station (``MAV_COMP_ID_MISSIONPLANNER``).
GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = 190
MAV_TYPE_GCS = 6
MAV_AUTOPILOT_INVALID = 8
AUTOPILOT_NAMES = {0: "generic", 3: "ArduPilot", 12: "PX4", 8: "none"}
#: Pause between attempts to open a refused TCP connection, s.
CONNECT_RETRY_S = 0.5
#: With a reader: messages are kept for ``recv`` this long after its last call, s.
RECV_GRACE_S = 0.5
#: With a reader: at most this many messages wait for ``recv`` (the oldest are dropped).
INBOX_MAX = 10000
#: With a reader, without the lock: ``recv`` skips messages that waited longer than this, s.
STALE_S = 2.0
_RETRY_ERRORS = (ConnectionRefusedError, ConnectionResetError, ConnectionAbortedError, TimeoutError)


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


class ExchangeLock:
    """A re-entrant lock that knows whether anyone holds it (:attr:`held`) and calls
    ``on_first_acquire`` when a thread takes it from free."""

    def __init__(self, on_first_acquire: Callable[[], None] | None = None) -> None:
        self._lock = threading.RLock()
        self._depth = 0
        self._owner: int | None = None
        self.on_first_acquire = on_first_acquire

    def acquire(self, blocking: bool = True, timeout: float = -1, *, notify: bool = True) -> bool:
        """As ``threading.RLock.acquire`` (``notify=False``: without ``on_first_acquire``)."""
        if not self._lock.acquire(blocking, timeout):
            return False
        self._depth += 1
        self._owner = threading.get_ident()
        if notify and self._depth == 1 and self.on_first_acquire is not None:
            self.on_first_acquire()
        return True

    def release(self) -> None:
        """As ``threading.RLock.release``."""
        self._depth -= 1
        if self._depth == 0:
            self._owner = None
        self._lock.release()

    @property
    def held(self) -> bool:
        """True while some thread holds the lock."""
        return self._depth > 0

    def owned(self) -> bool:
        """True if the calling thread holds the lock."""
        return self._owner == threading.get_ident()

    def __enter__(self) -> ExchangeLock:
        self.acquire()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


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
    transfers one at a time. ``connect_timeout_s`` bounds the wait for a vehicle that is not
    up yet (a refused TCP connection is retried, the first heartbeat awaited, until then);
    ``signing`` signs every message sent and checks every message heard.
    """

    def __init__(
        self,
        connection: str | Any,
        *,
        source_system: int = GCS_SYSTEM_ID,
        source_component: int = GCS_COMPONENT_ID,
        heartbeat_period_s: float = 1.0,
        field: str = "connection",
        connect_timeout_s: float = 0.0,
        signing: SigningConfig | None = None,
    ) -> None:
        if not connect_timeout_s >= 0:
            raise MissionConfigError("connect_timeout_s", f"{connect_timeout_s!r} must be >= 0 s")
        self.field = field
        self.heartbeat_period_s = heartbeat_period_s
        self.connect_timeout_s = float(connect_timeout_s)
        self._last_heartbeat = -1e9
        started = time.monotonic()
        #: Until then the first heartbeat is awaited even past a shorter heartbeat timeout.
        self.connect_deadline = started + self.connect_timeout_s
        #: Refused TCP connection attempts before the link opened.
        self.connect_attempts = 0
        self.system = source_system
        self.component = source_component
        if isinstance(connection, str):
            device, baud = parse_connection(connection, field)
            self.name = connection
            self.conn = self._open(device, baud)
        else:  # an open pymavlink connection (the ROS node shares one)
            self.conn = connection
            self.name = getattr(connection, "address", repr(connection))
        self.mav = self.conn.mav
        install_decoder(self.mav)
        #: Held for a whole transfer or start: one exchange at a time on a shared link.
        self.lock = ExchangeLock(self._drop_inbox)
        #: With a reader (:meth:`start_reader`): messages waiting for :meth:`recv`.
        self._inbox: collections.deque[tuple[float, Any]] = collections.deque(maxlen=INBOX_MAX)
        self._inbox_ready = threading.Condition()
        self._reader: threading.Thread | None = None
        self._reader_stop = threading.Event()
        #: Another thread's last ``recv`` call or message sent (monotonic s).
        self._last_activity = -1e9
        #: The reader's last error reading the connection (``''``: none).
        self.reader_error = ""
        #: The last STATUSTEXTs heard while waiting for anything (autopilots give the reason
        #: for a refused arm or mode change only there): ``(system, monotonic time, text)``.
        self.statustexts: collections.deque[tuple[int, float, str]] = collections.deque(maxlen=64)
        self.signing: SigningConfig | None = None
        #: Unsigned messages dropped because signing is required.
        self.unsigned_dropped = 0
        #: Correctly signed messages of a new stream more than a minute behind our clock.
        self.stale_streams = 0
        self._badsig_seen = 0
        if signing is not None:
            self.enable_signing(signing)

    # -- opening ----------------------------------------------------------------------

    def _open(self, device: str, baud: int | None) -> Any:
        from prfi_ros.mission._mavlink import mavutil

        if device.startswith("tcp:"):
            return self._open_tcp(device)
        kwargs: dict[str, Any] = {
            "source_system": self.system,
            "source_component": self.component,
            "autoreconnect": False,
        }
        if baud is not None:
            kwargs["baud"] = baud
        else:
            kwargs["retries"] = 1
        try:
            return mavutil.mavlink_connection(device, **kwargs)
        except (OSError, ValueError) as exc:
            raise LinkError(self.field, f"cannot open {self.name!r}: {exc}") from exc
        except ImportError as exc:  # pymavlink imports pyserial only for serial links
            raise LinkError(
                self.field,
                f"cannot open {self.name!r}: serial links need the pyserial package, "
                f"which is not installed ({exc}); install it or use a udp/tcp connection",
            ) from exc

    def _open_tcp(self, device: str) -> Any:
        """Connect, retrying a refused connection every CONNECT_RETRY_S until the deadline."""
        tcp_class = _bounded_tcp_class()
        while True:
            self.connect_attempts += 1
            left = self.connect_deadline - time.monotonic()
            try:
                return tcp_class(
                    device[len("tcp:") :],
                    source_system=self.system,
                    source_component=self.component,
                    connect_timeout_s=max(min(left, 5.0), 0.5),
                )
            except _RETRY_ERRORS as exc:
                left = self.connect_deadline - time.monotonic()
                if left < CONNECT_RETRY_S:
                    waited = self.connect_timeout_s - max(left, 0.0)
                    raise LinkError(
                        self.field,
                        f"cannot open {self.name!r}: {exc.strerror or type(exc).__name__} "
                        f"({self.connect_attempts} tr{'ies' if self.connect_attempts > 1 else 'y'}"
                        f" in {waited:.1f} s); check the connection string and that the vehicle "
                        f"is up, or wait longer for it (connect timeout, now "
                        f"{self.connect_timeout_s:g} s)",
                    ) from None
                time.sleep(CONNECT_RETRY_S)
            except (OSError, ValueError) as exc:
                raise LinkError(self.field, f"cannot open {self.name!r}: {exc}") from exc

    # -- signing ----------------------------------------------------------------------

    def enable_signing(self, config: SigningConfig) -> None:
        """Sign from now on, and check what is heard (see :class:`SigningConfig`)."""
        self.signing = config
        self.conn.setup_signing(
            config.key.secret,
            sign_outgoing=True,
            allow_unsigned_callback=self._accept_unsigned,
            initial_timestamp=signing_timestamp(),
            link_id=config.link_id,
        )
        self.mav.check_signature = signature_checker(self.mav.signing, self._count_stale)
        self._badsig_seen = self.mav.signing.badsig_count

    def _accept_unsigned(self, mav: Any, msg_id: int) -> bool:
        """pymavlink asks this for unsigned *and* badly signed messages: a bad signature is
        never accepted (the bad-signature count moved just before the call); an unsigned
        message only when signing is not required."""
        bad = mav.signing.badsig_count
        if bad != self._badsig_seen:
            self._badsig_seen = bad
            return False
        if self.signing is not None and self.signing.require_signed:
            self.unsigned_dropped += 1
            return False
        return True

    def _count_stale(self) -> None:
        """A correctly signed message of a new stream more than a minute old was dropped."""
        self.stale_streams += 1

    def _sync_signing_clock(self) -> None:
        """Our next timestamp is the later of the wall clock and the last one used + 1.

        Done with every heartbeat (each ``heartbeat_period_s``), not before every message:
        between two, the timestamp still rises by one per message sent, so it is never
        more than a heartbeat period behind the wall clock (the spec's window is a minute)."""
        if self.signing is not None:
            state = self.mav.signing
            state.timestamp = max(state.timestamp, signing_timestamp())

    @property
    def bad_signatures(self) -> int:
        """Messages heard with a wrong signature or a replayed timestamp (dropped)."""
        return int(self.mav.signing.badsig_count)

    @property
    def signed_heard(self) -> int:
        """Signed messages heard on this link (checked or not)."""
        return int(self.mav.signing.sig_count)

    def signing_hint(self) -> str:
        """Why the vehicle may not answer, as far as signing tells (``''``: no sign of it)."""
        if self.signing is None:
            if self.signed_heard:
                return (
                    "no answer: does the vehicle require signing? Its messages are signed "
                    f"({self.signed_heard} heard) and this link sends unsigned ones; give the "
                    "vehicle's key (--signing-key, or the bridge's signing_key_file)"
                )
            return ""
        fingerprint = self.signing.key.fingerprint
        parts = []
        bad = self.bad_signatures - self.stale_streams
        if bad:
            parts.append(
                f"{bad} messages on the link had a wrong signature or a replayed timestamp "
                f"and were dropped: is the key (fingerprint {fingerprint}) the vehicle's?"
            )
        if self.stale_streams:
            parts.append(
                f"{self.stale_streams} correctly signed messages were dropped because their "
                "timestamps are more than a minute behind this computer's clock: the "
                "vehicle's signing clock is behind (it catches up with GPS time; or give it "
                "the key again with prfi mission signing-setup), or this clock is ahead"
            )
        if self.unsigned_dropped:
            parts.append(
                f"{self.unsigned_dropped} unsigned messages were dropped because signing is "
                "required: the vehicle does not sign; give it the key over a trusted link "
                "(prfi mission signing-setup), or accept unsigned messages (--allow-unsigned, "
                "or the bridge's require_signed false)"
            )
        return "; ".join(parts)

    def with_signing_hint(self, message: str) -> str:
        """``message``, followed by :meth:`signing_hint` when there is one."""
        hint = self.signing_hint()
        if not hint:
            return message
        return hint if hint.startswith(message) else f"{message}; {hint}"

    # -- traffic ----------------------------------------------------------------------

    def heartbeat(self) -> None:
        """Send a GCS heartbeat now."""
        self._sync_signing_clock()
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
        if self._reader is not None:
            return self._recv_from_reader(wanted, deadline, accept)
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

    # -- reader -----------------------------------------------------------------------

    def start_reader(self, each_turn: Callable[[], None] | None = None) -> None:
        """Read the connection from now on in a thread of its own (see the module doc).
        ``each_turn()`` runs about every 0.05 s while no exchange holds :attr:`lock` (with
        the lock held), after our heartbeat is sent when due."""
        if self._reader is not None:
            return
        self._reader_stop.clear()
        write = self.conn.write

        def write_noting_exchanges(buf: Any) -> Any:
            if threading.current_thread() is not self._reader:
                self._last_activity = time.monotonic()  # replies may follow: keep them
            return write(buf)

        self.conn.write = write_noting_exchanges
        self._reader = threading.Thread(
            target=self._read_loop, args=(each_turn,), name=f"reader {self.name}", daemon=True
        )
        self._reader.start()

    def stop_reader(self) -> None:
        """Stop the reader (within about 0.1 s); ``recv`` reads the connection again."""
        reader, self._reader = self._reader, None
        self._reader_stop.set()
        if reader is not None and reader is not threading.current_thread():
            reader.join(timeout=2)

    def _read_loop(self, each_turn: Callable[[], None] | None) -> None:
        while not self._reader_stop.is_set():
            try:
                msg = self.conn.recv_match(blocking=True, timeout=0.05)
                self.reader_error = ""
            except (OSError, ValueError) as exc:  # a closed or failed connection
                self.reader_error = f"link {self.name!r} failed: {exc}"
                self._reader_stop.wait(0.5)
                continue
            if msg is not None:
                self._take(msg)
            if self.lock.acquire(blocking=False, notify=False):  # idle: nobody in an exchange
                try:
                    self._keepalive()
                    if each_turn is not None:
                        each_turn()
                except (OSError, MissionError) as exc:
                    self.reader_error = str(exc)
                finally:
                    self.lock.release()

    def _take(self, msg: Any) -> None:
        """A message the reader got: STATUSTEXTs are kept; for ``recv`` if it waits."""
        now = time.monotonic()
        if msg.get_type() == "STATUSTEXT":
            self.statustexts.append((msg.get_srcSystem(), now, str(msg.text)))
        if self.lock.held or now - self._last_activity < RECV_GRACE_S:
            with self._inbox_ready:
                self._inbox.append((now, msg))
                self._inbox_ready.notify_all()

    def _drop_inbox(self) -> None:
        """An exchange begins: what came before it is not for it."""
        with self._inbox_ready:
            self._inbox.clear()

    def _recv_from_reader(
        self, wanted: list[str], deadline: float, accept: Callable[[Any], bool] | None
    ) -> Any | None:
        locked = self.lock.owned()
        while True:
            self._last_activity = time.monotonic()
            self._keepalive()
            with self._inbox_ready:
                while not self._inbox:
                    left = deadline - time.monotonic()
                    if left <= 0:
                        return None
                    self._inbox_ready.wait(min(left, self.heartbeat_period_s))
                    self._last_activity = time.monotonic()
                came, msg = self._inbox.popleft()
            if not locked and time.monotonic() - came > STALE_S:
                continue  # from before this exchange
            if msg.get_type() in wanted and (accept is None or accept(msg)):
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
        """Wait for an autopilot heartbeat (from ``system``, or the first one heard).

        The wait lasts ``timeout_s``, or until the link's connect deadline if that is later
        (a vehicle that is still starting)."""
        started = time.monotonic()
        deadline = max(started + timeout_s, self.connect_deadline)

        def from_autopilot(msg: Any) -> bool:
            if msg.autopilot == MAV_AUTOPILOT_INVALID or msg.type == MAV_TYPE_GCS:
                return False
            return system is None or msg.get_srcSystem() == system

        msg = self.recv(["HEARTBEAT"], deadline, from_autopilot)
        if msg is None:
            who = f"autopilot system {system}" if system is not None else "any autopilot"
            raise LinkError(
                self.field,
                self.with_signing_hint(
                    f"no heartbeat from {who} on {self.name!r} within "
                    f"{deadline - started:.3g} s; check the connection string, that the "
                    "autopilot is powered and its system id"
                ),
            )
        return Heartbeat(msg.get_srcSystem(), msg.get_srcComponent(), msg.autopilot, msg.type)

    def close(self) -> None:
        """Stop the reader and close the connection (idempotent)."""
        self.stop_reader()
        with contextlib.suppress(OSError):
            self.conn.close()


_TCP_CLASS: type | None = None


def _bounded_tcp_class() -> type:
    """pymavlink's TCP link with a bounded connect (its own blocks for the OS's SYN timeout)
    and no retries of its own (we retry, with our deadline)."""
    global _TCP_CLASS
    if _TCP_CLASS is None:
        from prfi_ros.mission._mavlink import mavutil

        class BoundedTcp(mavutil.mavtcp):  # type: ignore[misc, name-defined]
            def __init__(self, device: str, *, connect_timeout_s: float, **kwargs: Any) -> None:
                self._connect_timeout_s = connect_timeout_s
                super().__init__(device, autoreconnect=False, retries=0, **kwargs)

            def do_connect(self) -> None:
                self.port = socket.create_connection(
                    self.destination_addr, timeout=self._connect_timeout_s
                )
                self.port.setblocking(False)
                mavutil.set_close_on_exec(self.port.fileno())
                self.port.setsockopt(socket.SOL_TCP, socket.TCP_NODELAY, 1)

        _TCP_CLASS = BoundedTcp
    return _TCP_CLASS
