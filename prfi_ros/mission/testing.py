"""Loopback test parts: a MAVSDK autopilot peer, a scripted stand-in peer, a lossy relay.

- :class:`MavsdkMissionPeer` is a real mission-protocol implementation (MAVSDK's
  ``MissionRawServer``, autopilot side) in this process. It validates nothing and records
  every mission it receives. Needs the ``mavsdk`` package (a test dependency).
- :class:`ScriptedPeer` is a *stand-in* written with pymavlink for behaviours no real part
  produces on demand: a NACK with a chosen ``MAV_MISSION_RESULT``, a peer that never
  answers, one that asks for the same item again, ArduPilot's legacy ``MISSION_REQUEST``
  and home-at-seq-0, and command ACKs for arming and ``MAV_CMD_MISSION_START``.
- :class:`LossyUdpRelay` forwards UDP datagrams between two endpoints and drops a seeded
  fraction in each direction.

Everything binds 127.0.0.1 port 0 (a free port), and every thread stops within a bound.
"""

from __future__ import annotations

import contextlib
import random
import select
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from prfi_ros.mission.items import MAV_CMD_COMPONENT_ARM_DISARM, MAV_CMD_MISSION_START, MissionItem
from prfi_ros.mission.sim_protocol import as_ardupilot_stores

LOOPBACK = "127.0.0.1"

#: Parameters as PX4 SITL answers them, for a :class:`ScriptedPeer` standing in for PX4
#: (``PeerScript(autopilot=12, params=dict(PX4_PARAMS))``): the start reads and sets them.
PX4_PARAMS = {
    "MPC_Z_V_AUTO_UP": 3.0,
    "MPC_Z_V_AUTO_DN": 1.5,
    "MPC_XY_VEL_MAX": 12.0,
    "MPC_XY_CRUISE": 5.0,
    "MPC_TKO_SPEED": 1.5,
    "COM_DISARM_PRFLT": 10.0,
    "MIS_TAKEOFF_ALT": 2.5,
}


def bound_udp_port() -> socket.socket:
    """A UDP socket bound to a free loopback port (read it with ``getsockname()``)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((LOOPBACK, 0))
    return sock


class LossyUdpRelay:
    """Relay UDP between ``target`` and whoever else writes to :attr:`port`, dropping packets.

    Datagrams from ``target`` go to the last other sender; all others go to ``target``.
    ``drop`` is the fraction lost in each direction, drawn from ``random.Random(seed)``
    streams (one per direction). :attr:`dropped` and :attr:`passed` count per direction.
    """

    def __init__(self, target: tuple[str, int], drop: float = 0.2, seed: int = 5) -> None:
        self.target = target
        self.drop = drop
        self._sock = bound_udp_port()
        self.port = self._sock.getsockname()[1]
        self._rng = {"to_target": random.Random(seed), "from_target": random.Random(seed + 1)}
        self.dropped = {"to_target": 0, "from_target": 0}
        self.passed = {"to_target": 0, "from_target": 0}
        self._other: tuple[str, int] | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="lossy-relay", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self._sock], [], [], 0.05)
            if not ready:
                continue
            try:
                data, addr = self._sock.recvfrom(65536)
            except OSError:
                continue
            if addr == self.target:
                direction, dest = "from_target", self._other
            else:
                self._other = addr
                direction, dest = "to_target", self.target
            if dest is None:
                continue
            if self._rng[direction].random() < self.drop:
                self.dropped[direction] += 1
                continue
            self.passed[direction] += 1
            with contextlib.suppress(OSError):
                self._sock.sendto(data, dest)

    def close(self) -> None:
        """Stop the relay (within 0.1 s) and close its socket."""
        self._stop.set()
        self._thread.join(timeout=2)
        self._sock.close()

    def __enter__(self) -> LossyUdpRelay:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class MavsdkMissionPeer:
    """MAVSDK acting as an autopilot (system ``system_id``), sending to ``udp_target``.

    MAVSDK connects out (``udpout``), so the ground side listens: open the uploader on
    ``udpin:127.0.0.1:0`` first and pass its port here. :attr:`received` lists the
    missions received, each a tuple of :class:`MissionItem`. Arming is allowed.
    """

    def __init__(self, udp_target: tuple[str, int], system_id: int = 1) -> None:
        from mavsdk import ComponentType, Configuration, Mavsdk, log_subscribe
        from mavsdk.plugins.action_server.action_server import ActionServer
        from mavsdk.plugins.mission_raw_server.mission_raw_server import MissionRawServer

        log_subscribe(lambda level, message, file, line: level < 2)  # keep warnings+
        config = Configuration.create_with_component_type(ComponentType.AUTOPILOT)
        config.system_id = system_id
        self.system_id = system_id
        self.received: list[tuple[MissionItem, ...]] = []
        self._got = threading.Condition()
        self._mavsdk = Mavsdk(config)
        result = self._mavsdk.add_any_connection(f"udpout://{udp_target[0]}:{udp_target[1]}")
        if int(result) != 0:
            self._mavsdk.destroy()
            raise RuntimeError(f"MAVSDK could not open udpout to {udp_target}: {result}")
        component = self._mavsdk.server_component()
        self._server = MissionRawServer(component)
        self._server.subscribe_incoming_mission(self._on_mission)
        self._action = ActionServer(component)
        self._action.set_armable(True, True)
        self._action.set_disarmable(True, True)

    def _on_mission(self, result: Any, plan: Any, _user: Any) -> None:
        items = tuple(
            MissionItem(
                seq=i.seq,
                frame=i.frame,
                command=i.command,
                param1=i.param1,
                param2=i.param2,
                param3=i.param3,
                param4=i.param4,
                x=i.x,
                y=i.y,
                z=i.z,
                current=i.current,
                autocontinue=i.autocontinue,
                mission_type=i.mission_type,
            )
            for i in plan.mission_items
        )
        with self._got:
            self.received.append(items)
            self._got.notify_all()

    def wait_received(self, timeout_s: float = 5.0) -> tuple[MissionItem, ...] | None:
        """The last mission received, waiting up to ``timeout_s`` for one."""
        deadline = time.monotonic() + timeout_s
        with self._got:
            while not self.received and time.monotonic() < deadline:
                self._got.wait(deadline - time.monotonic())
            return self.received[-1] if self.received else None

    def close(self) -> None:
        """Destroy the MAVSDK instance."""
        self._mavsdk.destroy()

    def __enter__(self) -> MavsdkMissionPeer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass
class PeerScript:
    """What a :class:`ScriptedPeer` does.

    - ``autopilot``: ``MAV_AUTOPILOT`` in its heartbeats (0 generic, 3 ArduPilot, 12 PX4);
      ``heartbeat``: whether it sends any.
    - ``answer_missions``: ``False`` makes a silent peer (heartbeats only).
    - ``legacy_requests``: ask with ``MISSION_REQUEST`` (ArduPilot) instead of ``_INT``.
    - ``nack``: ``(seq, result)``: answer item ``seq`` with a ``MISSION_ACK`` of ``result``.
    - ``repeat_requests``: ``{seq: n}``: ask for item ``seq`` ``n`` more times after getting
      it (``n`` large: a peer stuck on one item).
    - ``rerequest_s``: the peer's own re-request period when an item does not come.
    - ``invalid_sequence_on_duplicate``: answer an unexpected item with
      ``MAV_MISSION_INVALID_SEQUENCE`` and carry on (ArduPilot).
    - ``home``: ``(lat_e7, lon_e7, alt_m)`` put at seq 0 when stored (ArduPilot's home).
    - ``final_ack``: ``False`` stores the mission but never sends the closing ACK (as if it
      were lost on the link).
    - ``abandon_at``: on first receiving item ``abandon_at``, silently drop the transfer (as
      MAVSDK does after five unanswered requests); later transfers go through.
    - ``alter``: applied to each item as it is stored (an autopilot that changes items).
    - ``ardupilot_storage``: store items the way ArduCopter's AP_Mission does and serve
      them back so: a waypoint keeps only its hold (whole seconds, uint16), altitudes are
      centimetres, relative-altitude frames come back as ``MAV_FRAME_GLOBAL_RELATIVE_ALT``.
    - ``arm_result`` / ``start_result``: ``MAV_RESULT`` for arming / ``MISSION_START``
      (``None``: no answer).
    - ``refusal_text``: a STATUSTEXT sent just before a refused (non-zero) arm answer, as
      autopilots give their reason ("Arm: EKF attitude is bad").
    - ``takeoff_s``: after an accepted ``MISSION_START`` the peer "flies": it reports
      ``MISSION_CURRENT`` 10 times a second, at the first item, and after ``takeoff_s`` at
      the first ``NAV_LOITER_UNLIM`` (the hold); ``MISSION_SET_CURRENT`` moves it on
      (``None``: it never reaches the hold).
    - ``params``: parameters it holds (name -> value, float32 like ArduPilot), answered to
      ``PARAM_REQUEST_READ`` and changed by ``PARAM_SET`` with a ``PARAM_VALUE`` echo.
    - ``mode_result``: ``MAV_RESULT`` for ``MAV_CMD_DO_SET_MODE``; after an accepted mode
      change it sends ``GLOBAL_POSITION_INT`` 20 times a second for ``position_for_s`` (then
      falls silent, as over a lost link); :attr:`ScriptedPeer.modes` lists the modes set.
    - ``takeoff_height_m``: while flying a started mission it also reports
      ``GLOBAL_POSITION_INT`` at this height above home until its current item is the
      hold, then at the hold's height (a take-off that stalls near the ground, with
      ``takeoff_s=None``: PX4 SITL once hovered at 0.1 m after "Takeoff detected").
    - ``clock_stall``: ``(at_s, for_s)``: its positions carry a boot clock
      (``time_boot_ms``, from the first mode change; otherwise 0) that stands still for
      ``for_s`` from ``at_s`` after that change, with no positions meanwhile: a simulator
      that stalls (PX4 SIH short of CPU), its physics and clock together.
    - ``in_progress_every_s``: after answering a command with ``MAV_RESULT_IN_PROGRESS``
      (5), keep repeating that answer this often and never finish (``None``: answer once).
    - ``accept_setup_signing``: take the key of a ``SETUP_SIGNING`` message and from then on
      sign with it and require signed messages (as ArduPilot does on its non-USB ports).
    """

    autopilot: int = 0
    heartbeat: bool = True
    answer_missions: bool = True
    legacy_requests: bool = False
    nack: tuple[int, int] | None = None
    repeat_requests: dict[int, int] = field(default_factory=dict)
    rerequest_s: float = 1.0
    invalid_sequence_on_duplicate: bool = False
    home: tuple[int, int, float] | None = None
    final_ack: bool = True
    abandon_at: int | None = None
    alter: Callable[[MissionItem], MissionItem] | None = None
    ardupilot_storage: bool = False
    arm_result: int | None = 0
    start_result: int | None = 0
    in_progress_every_s: float | None = None
    refusal_text: str | None = None
    takeoff_s: float | None = 0.2
    accept_setup_signing: bool = False
    params: dict[str, float] = field(default_factory=dict)
    mode_result: int | None = 0
    position_for_s: float = 0.0
    clock_stall: tuple[float, float] | None = None
    takeoff_height_m: float | None = None


class ScriptedPeer:
    """A scripted autopilot-side mission peer (a test stand-in; see the module docstring).

    It listens on ``udpin:127.0.0.1:<port>`` (connect with :attr:`connection`), or on
    ``tcpin:`` with ``tcp=True``, or with ``connect_to`` sends to a ground side that listens.
    ``port`` 0 is a free port. It ignores messages targeted at another system, so several
    peers can share one ground-side link.
    :attr:`stored` is the last mission it accepted, :attr:`requests` every seq it asked
    for, :attr:`commands` every ``(monotonic time, command, param1)`` it received.

    With ``signing_key`` (32 bytes) it signs everything it sends (pymavlink's MAVLink 2
    signing, as a keyed autopilot does) and, with ``require_signed``, drops unsigned and
    badly signed messages; :attr:`rejected` counts what it dropped.
    """

    def __init__(
        self,
        script: PeerScript | None = None,
        system_id: int = 1,
        connect_to: tuple[str, int] | None = None,
        *,
        port: int = 0,
        tcp: bool = False,
        signing_key: bytes | None = None,
        require_signed: bool = True,
    ) -> None:
        from prfi_ros.mission._mavlink import mavutil

        self.script = script or PeerScript()
        self.system_id = system_id
        if connect_to is not None:  # send to a ground side that listens (may be shared)
            device = f"udpout:{connect_to[0]}:{connect_to[1]}"
        elif tcp:  # listen on TCP; the ground side connects with tcp:
            device = f"tcpin:{LOOPBACK}:{port}"
        else:  # listen; the ground side connects with self.connection
            device = f"udpin:{LOOPBACK}:{port}"
        self.conn = mavutil.mavlink_connection(device, source_system=system_id, source_component=1)
        listening = self.conn.listen if tcp and connect_to is None else self.conn.port
        self.port = listening.getsockname()[1]
        scheme = "tcp" if tcp and connect_to is None else "udpout"
        self.connection = f"{scheme}:{LOOPBACK}:{self.port}"
        self.rejected = 0
        if signing_key is not None:
            self.conn.setup_signing(
                signing_key,
                sign_outgoing=True,
                allow_unsigned_callback=None if require_signed else (lambda _mav, _id: True),
                link_id=0,
            )
            self._check_signatures_as_the_spec_says()
        self.stored: tuple[MissionItem, ...] = ()
        self.requests: list[int] = []
        self.acks_sent: list[int] = []
        self.commands: list[tuple[float, int, float]] = []
        self.armed = False
        self._incoming: list[MissionItem | None] = []
        self._expect: int | None = None
        self._last_request = 0.0
        self._repeats = dict(self.script.repeat_requests)
        self._abandoned = False
        self._in_progress: tuple[int, float] | None = None  # (command, last answer time)
        #: ``(monotonic time, seq)`` of every MISSION_SET_CURRENT received.
        self.set_current: list[tuple[float, int]] = []
        self._current: int | None = None
        self._started_at: float | None = None
        self._last_current = 0.0
        self.params = dict(self.script.params)
        #: ``(monotonic time, custom mode, sub mode)`` of every accepted DO_SET_MODE.
        self.modes: list[tuple[float, float, float]] = []
        #: ``(monotonic time, v north, v east, v down m/s)`` of every velocity target received.
        self.velocity_targets: list[tuple[float, float, float, float]] = []
        self._positions_until = 0.0
        self._last_position = 0.0
        self._mode_at: float | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="scripted-peer", daemon=True)
        self._thread.start()

    def _check_signatures_as_the_spec_says(self) -> None:
        """Check signatures as the MAVLink C library (and so an autopilot) does: signature
        first, then the stream's timestamp (pymavlink's own check records the timestamp of
        a forged message)."""
        from prfi_ros.mission.signing import signature_checker

        mav = self.conn.mav
        mav.check_signature = signature_checker(mav.signing)

    # -- loop -------------------------------------------------------------------------

    def _run(self) -> None:
        last_beat = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if self.script.heartbeat and now - last_beat > 0.5:
                self.conn.mav.heartbeat_send(2, self.script.autopilot, 0, 0, 3)
                last_beat = now
            try:
                msg = self.conn.recv_match(blocking=True, timeout=0.02)
            except OSError:
                return
            if msg is not None:
                self._handle(msg)
            self._report_current()
            every = self.script.in_progress_every_s
            if self._in_progress is not None and every is not None:
                command, last = self._in_progress
                if time.monotonic() - last >= every:
                    self.conn.mav.command_ack_send(command, 5, 0, 0, 255, 190)
                    self._in_progress = (command, time.monotonic())
            if (
                self._expect is not None
                and time.monotonic() - self._last_request > self.script.rerequest_s
            ):
                self._request(self._expect)

    def _handle(self, msg: Any) -> None:
        if msg.get_type() == "BAD_DATA":
            if "signature" in str(getattr(msg, "reason", "")):
                self.rejected += 1
            return
        if getattr(msg, "target_system", 0) not in (0, self.system_id):
            return  # for another vehicle on a shared link
        kind = msg.get_type()
        if kind == "HEARTBEAT" and self.script.heartbeat:
            self.conn.mav.heartbeat_send(2, self.script.autopilot, 0, 0, 3)
            return
        if kind == "COMMAND_LONG":
            self._command(msg)
            return
        if kind in ("PARAM_REQUEST_READ", "PARAM_SET"):
            name = str(msg.param_id).rstrip("\x00")
            if name in self.params:
                if kind == "PARAM_SET":
                    self.params[name] = float(msg.param_value)
                self.conn.mav.param_value_send(
                    name.encode(), self.params[name], 9, len(self.params), 0
                )
            return
        if kind == "SET_POSITION_TARGET_LOCAL_NED":
            self.velocity_targets.append((time.monotonic(), msg.vx, msg.vy, msg.vz))
            return
        if kind == "MISSION_SET_CURRENT":
            self.set_current.append((time.monotonic(), msg.seq))
            self._current = msg.seq
            self._started_at = None  # no more automatic progress
            return
        if kind == "SETUP_SIGNING" and self.script.accept_setup_signing:
            self.conn.setup_signing(
                bytes(msg.secret_key),
                sign_outgoing=True,
                initial_timestamp=msg.initial_timestamp,
                link_id=0,
            )
            self._check_signatures_as_the_spec_says()
            return
        if not self.script.answer_missions:
            return
        handler: Callable[[Any], None] | None = {
            "MISSION_COUNT": self._on_count,
            "MISSION_ITEM_INT": self._on_item,
            "MISSION_REQUEST_LIST": self._on_request_list,
            "MISSION_REQUEST_INT": self._on_download_request,
            "MISSION_REQUEST": self._on_download_request,
        }.get(kind)
        if handler is not None:
            handler(msg)

    def _report_position(self) -> None:
        now = time.monotonic()
        boot_ms = 0
        stall = self.script.clock_stall
        if stall is not None and self._mode_at is not None:
            since = now - self._mode_at
            if stall[0] <= since < stall[0] + stall[1]:
                return  # stalled: no clock, no positions
            boot_ms = round(1000 * (since - (stall[1] if since >= stall[0] else 0.0)))
        if now < self._positions_until and now - self._last_position >= 0.05:
            self._last_position = now
            self.conn.mav.global_position_int_send(
                boot_ms, 473977420, 85455940, 493000, 5000, 0, 0, 0, 0
            )

    def _report_current(self) -> None:
        """While flying a started mission, send MISSION_CURRENT every 0.1 s."""
        self._report_position()
        if self._current is None or time.monotonic() - self._last_current < 0.1:
            return
        takeoff = self.script.takeoff_s
        started = self._started_at
        if started is not None and takeoff is not None and time.monotonic() - started >= takeoff:
            holds = [it.seq for it in self.stored if it.command == 17]
            if holds:
                self._current = holds[0]
            self._started_at = None
        self._last_current = time.monotonic()
        self.conn.mav.mission_current_send(self._current)
        if self.script.takeoff_height_m is not None:
            holds = [it for it in self.stored if it.command == 17]
            at_hold = bool(holds) and self._current == holds[0].seq
            height = holds[0].z if at_hold else self.script.takeoff_height_m
            self.conn.mav.global_position_int_send(
                0, 473977420, 85455940, 493000, round(1000 * height), 0, 0, 0, 0
            )

    def _request(self, seq: int) -> None:
        self.requests.append(seq)
        self._last_request = time.monotonic()
        if self.script.legacy_requests:
            self.conn.mav.mission_request_send(255, 190, seq, 0)
        else:
            self.conn.mav.mission_request_int_send(255, 190, seq, 0)

    def _ack(self, result: int) -> None:
        self.acks_sent.append(result)
        self.conn.mav.mission_ack_send(255, 190, result, 0)

    def _on_count(self, msg: Any) -> None:
        self._incoming = [None] * msg.count
        self._repeats = dict(self.script.repeat_requests)
        self._expect = 0
        self._request(0)

    def _on_item(self, msg: Any) -> None:
        seq = msg.seq
        if self._expect is None or seq != self._expect:
            if self.script.invalid_sequence_on_duplicate and self._expect is not None:
                self._ack(13)
            return
        if self.script.nack is not None and self.script.nack[0] == seq:
            self._expect = None
            self._ack(self.script.nack[1])
            return
        if self.script.abandon_at == seq and not self._abandoned:
            self._abandoned = True
            self._expect = None
            return
        item = MissionItem(
            seq=seq,
            frame=msg.frame,
            command=msg.command,
            param1=msg.param1,
            param2=msg.param2,
            param3=msg.param3,
            param4=msg.param4,
            x=msg.x,
            y=msg.y,
            z=msg.z,
            current=msg.current,
            autocontinue=msg.autocontinue,
        )
        if self._repeats.get(seq, 0) > 0:
            self._repeats[seq] -= 1
            self._incoming[seq] = item
            self._request(seq)  # ask for the same item again
            return
        self._incoming[seq] = item
        if seq + 1 < len(self._incoming):
            self._expect = seq + 1
            self._request(seq + 1)
            return
        self._expect = None
        stored = list(self._incoming)
        if self.script.alter is not None:
            stored = [self.script.alter(it) for it in stored]
        if self.script.ardupilot_storage:
            stored = [as_ardupilot_stores(it) for it in stored]
        if self.script.home is not None and stored:
            lat, lon, alt = self.script.home
            stored[0] = MissionItem(seq=0, frame=0, command=16, x=lat, y=lon, z=alt)
        self.stored = tuple(stored)  # type: ignore[arg-type]
        if self.script.final_ack:
            self._ack(0)

    def _on_request_list(self, msg: Any) -> None:
        self.conn.mav.mission_count_send(255, 190, len(self.stored), 0)

    def _on_download_request(self, msg: Any) -> None:
        if not 0 <= msg.seq < len(self.stored):
            self._ack(13)
            return
        it = self.stored[msg.seq]
        self.conn.mav.mission_item_int_send(255, 190, *it.to_tuple())

    def _command(self, msg: Any) -> None:
        self.commands.append((time.monotonic(), msg.command, msg.param1))
        if msg.command == MAV_CMD_COMPONENT_ARM_DISARM:
            result = self.script.arm_result if msg.param1 == 1 else 0
            if result == 0:
                self.armed = msg.param1 == 1
            elif self.script.refusal_text is not None:
                self.conn.mav.statustext_send(3, self.script.refusal_text.encode())
        elif msg.command == 176:  # MAV_CMD_DO_SET_MODE
            result = self.script.mode_result
            if result == 0:
                self.modes.append((time.monotonic(), msg.param2, msg.param3))
                if len(self.modes) == 1:
                    self._positions_until = time.monotonic() + self.script.position_for_s
                    self._mode_at = time.monotonic()
            elif self.script.refusal_text is not None:
                self.conn.mav.statustext_send(3, self.script.refusal_text.encode())
        elif msg.command == MAV_CMD_MISSION_START:
            result = self.script.start_result
            if result == 0:
                self._current = 1 if self.script.home is not None else 0
                self._started_at = time.monotonic()
        else:
            result = 3  # MAV_RESULT_UNSUPPORTED
        if result is not None:
            self.conn.mav.command_ack_send(msg.command, result, 0, 0, 255, 190)
            if result == 5:  # MAV_RESULT_IN_PROGRESS
                self._in_progress = (msg.command, time.monotonic())

    def close(self) -> None:
        """Stop the peer thread and close its socket."""
        self._stop.set()
        self._thread.join(timeout=2)
        self.conn.close()

    def __enter__(self) -> ScriptedPeer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def demo_plan() -> dict[str, Any]:
    """A hand-made two-relay PLAN.json object shaped like ``prfi plan --json`` output.

    Both relays take off from the base station at (5, 5, 0) m; UAV 2 moves at 2.5 m/s,
    UAV 1 slower; UAV 1 waits 3 s on the ground first and 4.2 s in the air later; the
    times are not multiples of the 1 s resampling interval.
    """
    uav1 = [
        (0.0, 5, 5, 0),
        (3.0, 5, 5, 0),
        (10.7, 8.33, 8.33, 17.5),
        (15.4, 16.67, 0, 17.5),
        (19.6, 16.67, 0, 17.5),
        (24.9, 20.0, 8.33, 26.25),
    ]
    uav2 = [
        (0.0, 5, 5, 0),
        (10.7, 25.0, 8.33, 17.5),
        (15.4, 33.33, 16.67, 17.5),
        (24.9, 50.0, 33.33, 26.25),
        (29.6, 58.33, 41.67, 26.25),
    ]
    return {
        "status": "success",
        "error_code": 0,
        "message": "hand-made demo plan",
        "planning_time_s": 0.0,
        "connection_time_s": 29.6,
        "ue_rate_bps": 1.6e8,
        "frame": "map",
        "trajectories": [
            [{"t": t, "x": x, "y": y, "z": z} for t, x, y, z in uav] for uav in (uav1, uav2)
        ],
    }
