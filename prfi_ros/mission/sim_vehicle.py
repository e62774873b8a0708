"""A simulated relay vehicle on loopback MAVLink: a stand-in for ArduCopter / PX4 SITL.

:class:`SimVehicle` is a multicopter (a point mass with speed, climb-rate and acceleration
limits, :mod:`~prfi_ros.mission.sim_physics`) behind a MAVLink 2 endpoint on 127.0.0.1. It
speaks what our upload, start, timed and telemetry code uses, the way ArduCopter does
(``autopilot="px4"``: the way PX4 does; :mod:`~prfi_ros.mission.sim_flavours`):

- the mission protocol (:mod:`~prfi_ros.mission.sim_protocol`), MISSION_SET_CURRENT and
  MAV_CMD_DO_SET_MISSION_CURRENT; it flies the missions (:mod:`~prfi_ros.mission.sim_flight`);
- commands: COMPONENT_ARM_DISARM, MISSION_START, DO_SET_MODE (and the SET_MODE message),
  DO_CHANGE_SPEED, NAV_TAKEOFF (GUIDED), NAV_RETURN_TO_LAUNCH, NAV_LAND, DO_REPOSITION,
  SET_MESSAGE_INTERVAL, REQUEST_MESSAGE; PARAM_REQUEST_READ / _LIST, PARAM_SET;
  SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT (GUIDED / OFFBOARD);
- telemetry, to every connected ground station: HEARTBEAT (1 Hz), GLOBAL_POSITION_INT
  (4 Hz), SYS_STATUS (with the pre-arm bit and a draining battery), GPS_RAW_INT,
  MISSION_CURRENT (1 Hz and on every change), EKF_STATUS_REPORT (ArduPilot), each rate
  changeable with SET_MESSAGE_INTERVAL; STATUSTEXT and MISSION_ITEM_REACHED as they happen.

It is **not** a flight-dynamics simulator: no attitude, wind or jerk limits, corners
stopped at rather than S-curved. Its defaults come from the SITL measurements in
docs/MISSION.md (:class:`SimConfig`). Where tests or the demo use it they say so.

The ground side connects with :attr:`SimVehicle.connection` (``udpout:127.0.0.1:PORT``,
or ``tcp:`` with ``tcp=True``); ``extra_ports`` more listeners take further clients (as
ArduPilot's second serial port). :meth:`SimVehicle.link_down` silences the vehicle (a
radio out of range) while it keeps flying. :meth:`SimVehicle.fail_uploads` is a test fault:
uploads fail mid-transfer (an error ACK or silence after a given item) and the vehicle
flies on with its previous mission.
"""

from __future__ import annotations

import contextlib
import math
import select
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from prfi_ros.geodetic import GeoPoint, enu_to_geodetic, geodetic_to_enu
from prfi_ros.mission.errors import MissionConfigError
from prfi_ros.mission.items import MissionItem
from prfi_ros.mission.sim_flavours import FLAVOURS, default_params
from prfi_ros.mission.sim_flight import (
    FORCE_DISARM_MAGIC,
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_FAILED,
    MAV_SEVERITY_WARNING,
    Flight,
)
from prfi_ros.mission.sim_protocol import MissionServer, UploadFault

LOOPBACK = "127.0.0.1"
MAV_RESULT_UNSUPPORTED = 3
MAV_TYPE_QUADROTOR = 2
MAV_STATE_STANDBY, MAV_STATE_ACTIVE = 3, 4
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128
#: SYS_STATUS sensor bits: 3-D gyro, accel, mag, GPS, battery, pre-arm check.
SENSORS = 0x1 | 0x2 | 0x4 | 0x20 | 0x02000000 | 0x10000000
PREARM_BIT = 0x10000000
#: EKF_STATUS_REPORT flags when ready (attitude, velocities, positions) / while starting.
EKF_GOOD, EKF_STARTING = 1 | 2 | 4 | 8 | 16 | 32 | 256 | 512, 1 | 128
#: Message id -> default period (s) of the streams it sends.
STREAMS = {0: 1.0, 1: 1.0, 24: 1.0, 33: 0.25, 42: 1.0, 193: 1.0}
MSG_HOME_POSITION = 242
#: SET_POSITION_TARGET type mask bits: position / velocity ignored.
IGNORE_POSITION, IGNORE_VELOCITY = 1 | 2 | 4, 8 | 16 | 32


@dataclass(frozen=True)
class SimConfig:
    """How the simulated vehicle flies (m, s, m/s, m/s^2).

    Defaults are ArduCopter's (SITL, docs/MISSION.md): horizontal speed 5 m/s
    (``WPNAV_SPEED`` 500; missions set their own), climb 2.5 m/s (``WPNAV_SPEED_UP``),
    descent 1.5 m/s, about 4 s from MISSION_START to leaving the ground. ``accel_mps2`` 1.0
    stands for ArduCopter's jerk-limited start from a hover (``WPNAV_ACCEL`` 2.5 m/s^2 with
    ``WPNAV_JERK`` 1 m/s^3 average about 0.8 m/s^2 from 0 to 2.5 m/s). ``ready_after_s``: GPS
    fix and EKF after boot (SITL: 35-40 s; default 0, ready at once). ``speedup``: the
    simulation runs this many times faster than the wall clock (messages still go out at
    their wall-clock rates; the timed mode needs 1).
    """

    autopilot: str = "ardupilot"
    speed_mps: float = 5.0
    climb_mps: float = 2.5
    descent_mps: float = 1.5
    accel_mps2: float = 1.0
    accel_z_mps2: float = 2.5
    takeoff_delay_s: float = 4.0
    ready_after_s: float = 0.0
    speedup: float = 1.0
    accept_radius_m: float = 0.2
    physics_hz: float = 50.0
    battery_flight_s: float = 1200.0

    def __post_init__(self) -> None:
        if self.autopilot not in FLAVOURS:
            raise MissionConfigError(
                "autopilot", f"{self.autopilot!r} is not one of {', '.join(FLAVOURS)}"
            )
        positive = ("speed_mps", "climb_mps", "descent_mps", "accel_mps2", "accel_z_mps2")
        for name in (*positive, "speedup", "accept_radius_m", "physics_hz", "battery_flight_s"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise MissionConfigError(name, f"{value!r} must be a positive number")
        for name in ("takeoff_delay_s", "ready_after_s"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise MissionConfigError(name, f"{value!r} must be >= 0 s")


class SimVehicle:
    """One simulated vehicle (system ``system_id``) at ``home`` (deg, deg, m AMSL) on the
    ground, listening on 127.0.0.1 ``port`` (0: a free one). See the module doc."""

    def __init__(
        self,
        system_id: int = 1,
        home: tuple[float, float, float] = (47.397742, 8.545594, 488.0),
        config: SimConfig | None = None,
        *,
        port: int = 0,
        tcp: bool = False,
        extra_ports: int = 0,
    ) -> None:
        from prfi_ros.mission._mavlink import mavutil

        if not 1 <= int(system_id) <= 255:
            raise MissionConfigError("system_id", f"{system_id!r} is not in 1..255")
        self.config = config or SimConfig()
        self.system_id = int(system_id)
        self.home = GeoPoint(*home)
        self.flavour = FLAVOURS[self.config.autopilot]
        c = self.config
        params = default_params(
            self.flavour, c.speed_mps, c.climb_mps, c.descent_mps, c.accel_mps2, c.accel_z_mps2
        )
        self.flight = Flight(
            self.flavour,
            params,
            self.home,
            ready_after_s=c.ready_after_s,
            takeoff_delay_s=c.takeoff_delay_s,
            accept_radius_m=c.accept_radius_m,
        )
        self.server = MissionServer(
            ardupilot=self.flavour.ardupilot, home=self._home_item, on_stored=self._stored
        )
        scheme = "tcpin" if tcp else "udpin"
        self._channels: list[Any] = []
        self.connections: list[str] = []
        for k in range(1 + int(extra_ports)):
            conn = mavutil.mavlink_connection(
                f"{scheme}:{LOOPBACK}:{port if k == 0 else 0}",
                source_system=self.system_id,
                source_component=1,
            )
            sock = conn.listen if tcp else conn.port
            self._channels.append(conn)
            self.connections.append(
                f"{'tcp' if tcp else 'udpout'}:{LOOPBACK}:{sock.getsockname()[1]}"
            )
        #: The ground side's connection string of the first listener.
        self.connection = self.connections[0]
        self.port = int(self.connection.rsplit(":", 1)[1])
        self._intervals = {k: v for k, v in STREAMS.items() if k != 193 or self.flavour.ardupilot}
        self._last_sent: dict[int, float] = {}
        self._down = False
        self._lock = threading.RLock()
        self._stop = threading.Event()
        #: Every command received: ``(monotonic time, command, param1)``.
        self.commands: list[tuple[float, int, float]] = []
        self._thread = threading.Thread(
            target=self._run, name=f"sim-vehicle-{self.system_id}", daemon=True
        )
        self._thread.start()

    # -- public state -----------------------------------------------------------------

    def position_local(self) -> np.ndarray:
        """Position (m) in the ENU frame of its home on the ground."""
        with self._lock:
            return self.flight.body.position.copy()

    def geodetic(self) -> tuple[float, float, float]:
        """``(lat deg, lon deg, altitude above home m)``."""
        x, y, z = self.position_local()
        lat, lon, _ = enu_to_geodetic(x, y, 0.0, self.home)
        return float(lat), float(lon), float(z)

    def position_enu(self, origin: GeoPoint, ground_z_m: float = 0.0) -> np.ndarray:
        """Position (m) in the ENU frame of ``origin`` (a scene's map; height = height above
        home + ``ground_z_m``, as mission altitudes count)."""
        lat, lon, z = self.geodetic()
        x, y, _ = geodetic_to_enu(lat, lon, 0.0, origin)
        return np.array([float(x), float(y), z + ground_z_m])

    @property
    def armed(self) -> bool:
        """True while armed."""
        return self.flight.armed

    @property
    def mode(self) -> str:
        """Flight mode name (``GUIDED``, ``AUTO``, ``AUTO.MISSION`` ...)."""
        return self.flight.mode

    @property
    def current(self) -> int:
        """Current mission item."""
        return self.flight.current

    @property
    def mission(self) -> tuple[MissionItem, ...]:
        """The mission it holds."""
        return self.server.items

    def fail_uploads(self, fault: UploadFault | None) -> None:
        """A test fault: make uploads fail mid-transfer (see :class:`UploadFault`), or
        ``None`` to take uploads again; the mission flown meanwhile stays."""
        with self._lock:
            self.server.fault = fault
            self.server.faulted = 0

    def link_down(self, down: bool = True) -> None:
        """Silence the vehicle (nothing sent, everything heard dropped) or bring it back;
        it keeps flying meanwhile."""
        self._down = bool(down)

    def close(self) -> None:
        """Stop the vehicle's thread (within 0.1 s) and close its sockets."""
        self._stop.set()
        self._thread.join(timeout=2)
        for conn in self._channels:
            with contextlib.suppress(OSError):
                conn.close()

    def __enter__(self) -> SimVehicle:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- loop -------------------------------------------------------------------------

    def _run(self) -> None:
        period = 1.0 / self.config.physics_hz
        last = time.monotonic()
        while not self._stop.is_set():
            self._wait(max(0.0, last + period - time.monotonic()))
            for conn in self._channels:
                self._receive(conn)
            now = time.monotonic()
            elapsed, last = min(now - last, 0.5), now
            with self._lock:
                sim_dt = elapsed * self.config.speedup
                steps = max(1, math.ceil(sim_dt / period))
                for _ in range(steps):
                    self.flight.step(sim_dt / steps)
            self.server.poll()
            self._drain_events()
            self._streams(now)

    def _wait(self, timeout: float) -> None:
        socks = [c.port for c in self._channels if getattr(c, "port", None) is not None]
        listening = [getattr(c, "listen", None) for c in self._channels]
        socks += [s for s in listening if s is not None]
        try:
            select.select(socks, [], [], timeout)
        except (OSError, ValueError):
            time.sleep(timeout)

    def _receive(self, conn: Any) -> None:
        for _ in range(200):
            try:
                msg = conn.recv_match(blocking=False)
            except (OSError, ConnectionError):
                return
            if msg is None:
                return
            if self._down or msg.get_type() == "BAD_DATA":
                continue
            if getattr(msg, "target_system", 0) not in (0, self.system_id):
                continue  # for another vehicle on a shared link
            with self._lock:
                self._handle(msg, conn.mav)

    # -- messages in ------------------------------------------------------------------

    def _handle(self, msg: Any, mav: Any) -> None:
        kind = msg.get_type()
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(msg, mav)
        elif kind == "SET_MODE":
            result = self._set_mode_number(int(msg.custom_mode))
            self._drain_events()
            mav.command_ack_send(11, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())
        elif kind == "MISSION_SET_CURRENT":
            if self.flight.set_current(int(msg.seq)):
                self._send_current(mav)
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            self._local_target(msg)
        elif kind == "SET_POSITION_TARGET_GLOBAL_INT":
            self._global_target(msg)
        elif kind in ("PARAM_REQUEST_READ", "PARAM_SET", "PARAM_REQUEST_LIST"):
            self._param(msg, mav)
        elif kind == "REQUEST_DATA_STREAM":
            if msg.start_stop and msg.req_message_rate > 0:
                for k in list(self._intervals):
                    if k != 0:
                        self._intervals[k] = 1.0 / msg.req_message_rate
        elif kind.startswith("MISSION_"):
            self.server.handle(msg, mav)

    def _set_mode_number(self, number: int) -> int:
        name = self.flavour.mode_name(number)
        if name is None:
            self.flight.say(f"Unknown mode {number}", MAV_SEVERITY_WARNING)
            return MAV_RESULT_FAILED
        return self.flight.set_mode(name)

    def _command(self, msg: Any, mav: Any) -> None:
        cmd = int(msg.command)
        p = [msg.param1, msg.param2, msg.param3, msg.param4]
        if msg.get_type() == "COMMAND_INT":
            where = (msg.x / 1e7, msg.y / 1e7, msg.z, int(msg.frame))
        else:
            where = (msg.param5, msg.param6, msg.param7, 3)
        self.commands.append((time.monotonic(), cmd, float(p[0])))
        f = self.flight
        result = MAV_RESULT_ACCEPTED
        if cmd == 400:
            result = f.arm() if p[0] == 1 else f.disarm(force=int(p[1]) == FORCE_DISARM_MAGIC)
        elif cmd == 300:
            result = f.mission_start()
        elif cmd == 176:
            number = int(p[1]) if self.flavour.ardupilot else (int(p[1]) << 16) | (int(p[2]) << 24)
            result = self._set_mode_number(number)
        elif cmd == 178:
            f.change_speed(int(p[0]), float(p[1]))
        elif cmd == 224:
            result = MAV_RESULT_ACCEPTED if f.set_current(int(p[0])) else MAV_RESULT_FAILED
            self._send_current(mav)
        elif cmd == 511:
            self._set_interval(int(p[0]), float(p[1]))
        elif cmd == 512:
            result = MAV_RESULT_ACCEPTED if self._send(int(p[0]), mav) else MAV_RESULT_FAILED
        elif cmd == 22:
            result = f.takeoff(float(where[2]))
        elif cmd in (20, 21):
            mode = self.flavour.rtl_mode if cmd == 20 else self.flavour.land_mode
            result = f.set_mode(mode)
        elif cmd == 192:
            result = f.reposition(self._to_local(*where))
        else:
            result = MAV_RESULT_UNSUPPORTED
        self._drain_events()  # a refusal's reason (STATUSTEXT) goes out before the ACK
        mav.command_ack_send(cmd, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())

    def _to_local(self, lat: float, lon: float, alt: float, frame: int) -> np.ndarray:
        """ENU (m, from home) of a global position; ``frame`` 0/5: ``alt`` AMSL, else
        relative to home."""
        x, y, _ = geodetic_to_enu(lat, lon, 0.0, self.home)
        z = alt - self.home.alt_m if frame in (0, 5) else alt
        return np.array([float(x), float(y), float(z)])

    def _local_target(self, msg: Any) -> None:
        mask, frame = int(msg.type_mask), int(msg.coordinate_frame)
        here = self.flight.body.position
        yaw = math.radians(self.flight.heading_deg)

        def enu(n: float, e: float, d: float) -> np.ndarray:
            v = np.array([e, n, -d], dtype=float)
            if frame in (8, 9):  # body frames: forward/right to north/east
                fwd, right = n, e
                v[0] = fwd * math.sin(yaw) + right * math.cos(yaw)
                v[1] = fwd * math.cos(yaw) - right * math.sin(yaw)
            return v

        if mask & IGNORE_POSITION != IGNORE_POSITION:
            point = enu(msg.x, msg.y, msg.z)
            self.flight.guided_target(position=point + here if frame in (7, 9) else point)
        elif mask & IGNORE_VELOCITY != IGNORE_VELOCITY:
            self.flight.guided_target(velocity=enu(msg.vx, msg.vy, msg.vz))

    def _global_target(self, msg: Any) -> None:
        mask = int(msg.type_mask)
        if mask & IGNORE_POSITION != IGNORE_POSITION:
            point = self._to_local(
                msg.lat_int / 1e7, msg.lon_int / 1e7, msg.alt, int(msg.coordinate_frame)
            )
            self.flight.guided_target(position=point)
        elif mask & IGNORE_VELOCITY != IGNORE_VELOCITY:
            self.flight.guided_target(velocity=np.array([msg.vy, msg.vx, -msg.vz], dtype=float))

    def _param(self, msg: Any, mav: Any) -> None:
        params = self.flight.params
        names = list(params)
        kind = msg.get_type()
        if kind == "PARAM_REQUEST_LIST":
            wanted = names
        else:
            name = str(msg.param_id).rstrip("\x00")
            if kind == "PARAM_REQUEST_READ" and msg.param_index >= 0:
                name = names[msg.param_index] if msg.param_index < len(names) else ""
            if name not in params:
                return  # unknown: no answer, as ArduPilot
            if kind == "PARAM_SET":
                params[name] = float(msg.param_value)
            wanted = [name]
        for name in wanted:
            mav.param_value_send(name.encode(), params[name], 9, len(names), names.index(name))

    def _set_interval(self, message_id: int, interval_us: float) -> None:
        if interval_us < 0:
            self._intervals.pop(message_id, None)
        elif interval_us == 0:
            if message_id in STREAMS:
                self._intervals[message_id] = STREAMS[message_id]
        else:
            self._intervals[message_id] = interval_us / 1e6

    # -- messages out -----------------------------------------------------------------

    def _stored(self, items: tuple[MissionItem, ...]) -> None:
        self.flight.mission_stored(items)

    def _home_item(self) -> MissionItem:
        h = self.home
        return MissionItem(
            seq=0,
            frame=0,
            command=16,
            x=round(h.lat_deg * 1e7),
            y=round(h.lon_deg * 1e7),
            z=h.alt_m,
        )

    def _all(self) -> list[Any]:
        return [] if self._down else [c.mav for c in self._channels]

    def _drain_events(self) -> None:
        with self._lock:
            events, self.flight.events = self.flight.events, []
        for mav in self._all():
            for event in events:
                with contextlib.suppress(OSError):
                    if event[0] == "text":
                        mav.statustext_send(event[1], event[2].encode()[:50])
                    elif event[0] == "reached":
                        mav.mission_item_reached_send(event[1])
                    elif event[0] == "current":
                        self._send_current(mav)

    def _streams(self, now: float) -> None:
        for message_id, period in list(self._intervals.items()):
            if now - self._last_sent.get(message_id, -math.inf) >= period:
                self._last_sent[message_id] = now
                for mav in self._all():
                    with contextlib.suppress(OSError):
                        self._send(message_id, mav)

    def _send_current(self, mav: Any) -> None:
        f = self.flight
        if self.flavour.ardupilot:
            mode = 1 if f.mode == self.flavour.mission_mode else 2
            state = f.mission_state
            mav.mission_current_send(f.current, f.mission_total, state, mode)
        else:  # PX4 leaves mission_state 0
            mav.mission_current_send(f.current, f.mission_total, 0, 0)

    def _send(self, message_id: int, mav: Any) -> bool:
        """Send message ``message_id`` now; False if this vehicle has no such message."""
        with self._lock:
            f = self.flight
            pos, vel = f.body.position.copy(), f.body.velocity.copy()
            t_ms = int(f.t * 1000) & 0xFFFFFFFF
            ready, armed = f.ready, f.armed
        lat, lon, _ = enu_to_geodetic(pos[0], pos[1], 0.0, self.home)
        lat_e7, lon_e7 = round(float(lat) * 1e7), round(float(lon) * 1e7)
        alt_mm = round((self.home.alt_m + pos[2]) * 1000)
        if message_id == 0:
            base = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
            state = MAV_STATE_ACTIVE if armed else MAV_STATE_STANDBY
            mav.heartbeat_send(
                MAV_TYPE_QUADROTOR,
                self.flavour.mav_autopilot,
                base,
                self.flavour.mode_number(f.mode),
                state,
            )
        elif message_id == 33:
            mav.global_position_int_send(
                t_ms, lat_e7, lon_e7, alt_mm, round(pos[2] * 1000),
                round(vel[1] * 100), round(vel[0] * 100), round(-vel[2] * 100),
                round(f.heading_deg * 100) % 36000,
            )  # fmt: skip
        elif message_id == 1:
            health = SENSORS if ready else SENSORS & ~PREARM_BIT
            used = (f.t - f.armed_at) if armed else 0.0
            remaining = max(0, 100 - round(100 * used / self.config.battery_flight_s))
            mav.sys_status_send(
                SENSORS, SENSORS, health, 200, 12600 - 20 * (100 - remaining),
                1500 if armed else 50, remaining, 0, 0, 0, 0, 0, 0,
            )  # fmt: skip
        elif message_id == 24:
            speed = float(np.hypot(vel[0], vel[1]))
            mav.gps_raw_int_send(
                int(f.t * 1e6), 3 if ready else 1, lat_e7, lon_e7, alt_mm, 121, 200,
                round(speed * 100), round(f.heading_deg * 100) % 36000, 10 if ready else 3,
            )  # fmt: skip
        elif message_id == 42:
            self._send_current(mav)
        elif message_id == 193 and self.flavour.ardupilot:
            mav.ekf_status_report_send(EKF_GOOD if ready else EKF_STARTING, 0.1, 0.1, 0.1, 0.1, 0)
        elif message_id == MSG_HOME_POSITION:
            h = self.home
            mav.home_position_send(
                round(h.lat_deg * 1e7), round(h.lon_deg * 1e7), round(h.alt_m * 1000),
                0, 0, 0, [1, 0, 0, 0], 0, 0, 0,
            )  # fmt: skip
        else:
            return False
        return True
