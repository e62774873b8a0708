"""The autopilot side of the MAVLink mission protocol, for the simulated relay vehicle.

:class:`MissionServer` takes uploads (``MISSION_COUNT``, then it asks for each item and
ends with ``MISSION_ACK``) and serves downloads (``MISSION_REQUEST_LIST``,
``MISSION_REQUEST(_INT)``) the way the two autopilots do (see the SITL notes in
docs/MISSION.md):

- ArduPilot: it asks with the legacy ``MISSION_REQUEST``; item 0 is home (what is uploaded
  there is replaced by the home position); items are stored as AP_Mission keeps them
  (:func:`as_ardupilot_stores`); an out-of-sequence item gets
  ``MAV_MISSION_INVALID_SEQUENCE`` and the transfer goes on;
- PX4: it asks with ``MISSION_REQUEST_INT``; non-navigation commands only in
  ``MAV_FRAME_MISSION``, otherwise the whole upload is refused (``UNSUPPORTED_FRAME``);
- both: an unknown command is refused (``MAV_MISSION_UNSUPPORTED``), a lost item is asked
  for again every ``rerequest_s``, and a client silent for ``cancel_s`` ends the transfer
  (``OPERATION_CANCELLED``); a refused upload keeps the previous mission.

A test fault (:class:`UploadFault`, :attr:`MissionServer.fault`) makes uploads fail
mid-transfer on purpose: after item ``after_item`` arrives the vehicle answers with an error
``MISSION_ACK`` (``"nack"``) or stops asking for items (``"silent"``), and keeps its
previous mission (like PX4, the simulated vehicle stores a mission only once all of it
has come), or with ``partial`` a mix of the two, as ArduCopter does.

Replies go out on the channel the request came from (``send``: a pymavlink ``MAVLink``).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from prfi_ros.mission.errors import MissionConfigError
from prfi_ros.mission.items import GLOBAL_FRAMES, MissionItem, item_from_message

MAV_MISSION_ACCEPTED = 0
MAV_MISSION_ERROR = 1
MAV_MISSION_UNSUPPORTED_FRAME = 2
MAV_MISSION_UNSUPPORTED = 3
MAV_MISSION_INVALID_SEQUENCE = 13
MAV_MISSION_OPERATION_CANCELLED = 15
MAV_MISSION_TYPE_MISSION = 0
MAV_FRAME_MISSION = 2
#: Commands the simulated vehicle flies (navigation first, then DO commands).
NAV_COMMANDS = frozenset({16, 17, 19, 20, 21, 22, 93})
DO_COMMANDS = frozenset({177, 178, 224})
SUPPORTED_COMMANDS = NAV_COMMANDS | DO_COMMANDS
#: Navigation frames PX4 takes.
PX4_NAV_FRAMES = frozenset({0, 3, 5, 6})


@dataclass(frozen=True)
class UploadFault:
    """A test fault: uploads fail once item ``after_item`` has arrived.

    ``mode`` ``"nack"``: the vehicle answers that item with ``MISSION_ACK`` ``result``
    (default ``MAV_MISSION_ERROR``); ``"silent"``: it stops asking for items (as a vehicle
    whose radio fades mid-transfer, though it still sends telemetry). Either way the
    previous mission stays. ``transfers``: how many transfers (each MISSION_COUNT starts
    one) it strikes before it clears itself; ``None``: until it is cleared. ``partial``:
    the items that came (0 to ``after_item``) overwrite the stored mission, the old items
    after them stay, cut to the new count: ArduCopter writes each item as it arrives, and
    after such a failure it held exactly that (measured on SITL, docs/MISSION.md).
    """

    after_item: int
    mode: str = "nack"
    result: int = MAV_MISSION_ERROR
    transfers: int | None = None
    partial: bool = False

    def __post_init__(self) -> None:
        if self.mode not in ("nack", "silent"):
            raise MissionConfigError("fault.mode", f"{self.mode!r} is not 'nack' or 'silent'")
        if not (isinstance(self.after_item, int) and self.after_item >= 0):
            raise MissionConfigError("fault.after_item", f"{self.after_item!r} must be >= 0")
        if self.transfers is not None and not (
            isinstance(self.transfers, int) and self.transfers >= 1
        ):
            raise MissionConfigError("fault.transfers", f"{self.transfers!r} must be >= 1")


def as_ardupilot_stores(item: MissionItem) -> MissionItem:
    """What ArduCopter hands back for ``item`` (AP_Mission's storage, simplified): a
    waypoint keeps only its hold (whole seconds, uint16), altitudes are centimetres,
    relative-altitude frames come back as ``MAV_FRAME_GLOBAL_RELATIVE_ALT``."""
    frame = {6: 3, 5: 0}.get(item.frame, item.frame)
    z = round(item.z * 100) / 100 if item.frame in GLOBAL_FRAMES else item.z
    if item.command == 16 and item.seq > 0:
        return dataclasses.replace(
            item,
            frame=frame,
            z=z,
            param1=float(int(item.param1) & 0xFFFF),
            param2=0.0,
            param3=0.0,
            param4=0.0,
        )
    if item.command in (17, 22):
        return dataclasses.replace(item, frame=frame, z=z, param2=0.0, param4=0.0)
    return dataclasses.replace(item, frame=frame, z=z)


class MissionServer:
    """Stores one mission and runs the autopilot's side of transfers (see the module doc).

    ``ardupilot`` picks the dialect; ``home`` returns ArduPilot's item 0 (the home
    position) when a mission is stored; ``on_stored`` is called with each accepted mission.
    """

    def __init__(
        self,
        *,
        ardupilot: bool,
        home: Callable[[], MissionItem],
        on_stored: Callable[[tuple[MissionItem, ...]], None],
        rerequest_s: float = 1.0,
        cancel_s: float = 8.0,
    ) -> None:
        self.ardupilot = ardupilot
        self.home = home
        self.on_stored = on_stored
        self.rerequest_s = rerequest_s
        self.cancel_s = cancel_s
        self.items: tuple[MissionItem, ...] = ()
        self._incoming: list[MissionItem | None] = []
        self._expect: int | None = None
        self._send: Any = None
        self._peer: tuple[int, int] = (255, 190)
        self._last_request = 0.0
        self._last_heard = 0.0
        #: Accepted uploads so far.
        self.uploads = 0
        #: A test fault that fails uploads mid-transfer (None: none).
        self.fault: UploadFault | None = None
        #: Transfers the fault has failed so far.
        self.faulted = 0

    # -- dispatch ---------------------------------------------------------------------

    def handle(self, msg: Any, send: Any) -> bool:
        """Take a mission-protocol message heard on the channel ``send``; False if it is
        not one."""
        if getattr(msg, "mission_type", 0) != MAV_MISSION_TYPE_MISSION:
            return self._other_type(msg, send)
        kind = msg.get_type()
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        if kind == "MISSION_COUNT":
            self._begin(int(msg.count), send, peer)
        elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            if self._send is send:
                self._on_item(item_from_message(msg))
        elif kind == "MISSION_REQUEST_LIST":
            send.mission_count_send(*peer, len(self.items), MAV_MISSION_TYPE_MISSION)
        elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            self._serve(int(msg.seq), send, peer)
        elif kind == "MISSION_CLEAR_ALL":
            self._store(())
            send.mission_ack_send(*peer, MAV_MISSION_ACCEPTED, MAV_MISSION_TYPE_MISSION)
        elif kind == "MISSION_ACK":
            pass  # the end of a download
        else:
            return False
        return True

    def _other_type(self, msg: Any, send: Any) -> bool:
        """Fence and rally points: none held, none taken."""
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        kind = msg.get_type()
        if kind == "MISSION_REQUEST_LIST":
            send.mission_count_send(*peer, 0, msg.mission_type)
        elif kind == "MISSION_COUNT":
            send.mission_ack_send(*peer, MAV_MISSION_UNSUPPORTED, msg.mission_type)
        return kind.startswith("MISSION_")

    def poll(self) -> None:
        """Ask again for an item that did not come; cancel a transfer the client left."""
        if self._expect is None:
            return
        now = time.monotonic()
        if now - self._last_heard > self.cancel_s:
            self._ack(MAV_MISSION_OPERATION_CANCELLED)
            self._expect = None
        elif now - self._last_request > self.rerequest_s:
            self._request(self._expect)

    # -- upload -----------------------------------------------------------------------

    def _begin(self, count: int, send: Any, peer: tuple[int, int]) -> None:
        self._send, self._peer = send, peer
        self._last_heard = time.monotonic()
        if count == 0:
            self._expect = None
            self._store(())
            self._ack(MAV_MISSION_ACCEPTED)
            return
        self._incoming = [None] * count
        self._expect = 0
        self._request(0)

    def _request(self, seq: int) -> None:
        self._last_request = time.monotonic()
        if self.ardupilot:
            self._send.mission_request_send(*self._peer, seq, MAV_MISSION_TYPE_MISSION)
        else:
            self._send.mission_request_int_send(*self._peer, seq, MAV_MISSION_TYPE_MISSION)

    def _ack(self, result: int) -> None:
        self._send.mission_ack_send(*self._peer, result, MAV_MISSION_TYPE_MISSION)

    def _refusal(self, item: MissionItem) -> int | None:
        if item.command not in SUPPORTED_COMMANDS and not (self.ardupilot and item.seq == 0):
            return MAV_MISSION_UNSUPPORTED
        if not self.ardupilot:
            frames = PX4_NAV_FRAMES if item.command in NAV_COMMANDS else {MAV_FRAME_MISSION}
            if item.frame not in frames:
                return MAV_MISSION_UNSUPPORTED_FRAME
        return None

    def _on_item(self, item: MissionItem) -> None:
        if self._expect is None:
            return
        self._last_heard = time.monotonic()
        if item.seq != self._expect:
            if self.ardupilot:
                self._ack(MAV_MISSION_INVALID_SEQUENCE)
            return
        refusal = self._refusal(item)
        if refusal is not None:
            self._expect = None
            self._ack(refusal)
            return
        if self.fault is not None and item.seq == self.fault.after_item:
            self._strike(self.fault, item)
            return
        self._incoming[item.seq] = item
        if item.seq + 1 < len(self._incoming):
            self._expect = item.seq + 1
            self._request(self._expect)
            return
        self._expect = None
        stored = [it for it in self._incoming if it is not None]
        if self.ardupilot:
            stored = [self.home(), *(as_ardupilot_stores(it) for it in stored[1:])]
        self._store(tuple(stored))
        self._ack(MAV_MISSION_ACCEPTED)

    def _strike(self, fault: UploadFault, item: MissionItem) -> None:
        """The test fault ends this transfer; the stored mission stays (or, ``partial``,
        the items that came overwrite it)."""
        self._expect = None
        self.faulted += 1
        if fault.partial:
            self._incoming[item.seq] = item
            came = self._incoming[: item.seq + 1]
            mix = [*came, *self.items[item.seq + 1 : len(self._incoming)]]
            if all(it is not None for it in mix):
                if self.ardupilot:
                    mix = [self.home(), *(as_ardupilot_stores(it) for it in mix[1:])]
                self.items = tuple(mix)
                self.on_stored(self.items)
        if fault.mode == "nack":
            self._ack(fault.result)
        if fault.transfers is not None and self.faulted >= fault.transfers:
            self.fault = None

    def _store(self, items: tuple[MissionItem, ...]) -> None:
        self.items = items
        self.uploads += 1
        self.on_stored(items)

    # -- download ---------------------------------------------------------------------

    def _serve(self, seq: int, send: Any, peer: tuple[int, int]) -> None:
        if not 0 <= seq < len(self.items):
            send.mission_ack_send(*peer, MAV_MISSION_INVALID_SEQUENCE, MAV_MISSION_TYPE_MISSION)
            return
        item = self.items[seq] if seq > 0 or not self.ardupilot else self.home()
        send.mission_item_int_send(*peer, *item.to_tuple())
