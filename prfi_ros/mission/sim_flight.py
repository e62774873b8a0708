"""The simulated relay vehicle's autopilot logic: arming, modes, take-off, missions, GUIDED.

:class:`Flight` is what the vehicle does, with no I/O: the MAVLink side
(:mod:`~prfi_ros.mission.sim_vehicle`) calls its command methods and :meth:`Flight.step`,
and sends what :attr:`Flight.events` collects (STATUSTEXT lines, MISSION_ITEM_REACHED,
MISSION_CURRENT changes). Time is the simulation's (s).

What it does, as ArduCopter (and the PX4 flavour, where it differs):

- *ready* ``ready_after_s`` after boot (GPS fix and EKF; ArduCopter SITL: 35-40 s): before,
  arming and the modes that need a position are refused with the autopilot's reason;
- *arm*: in an armable mode; disarmed automatically on the ground ``DISARM_DELAY`` s after
  arming without taking off, and on landing; not while flying unless forced;
- *take-off*: ``takeoff_delay_s`` on the ground first (motors spooling up; ArduCopter SITL
  leaves the ground about 4 s after MISSION_START), then straight up at the climb speed
  (ArduCopter ``WPNAV_SPEED_UP``, PX4 ``MPC_TKO_SPEED``);
- *missions* (AUTO / AUTO.MISSION, after MISSION_START; PX4 arms itself): NAV_TAKEOFF,
  NAV_WAYPOINT (hold param1 s after arriving), NAV_LOITER_UNLIM (hold there forever),
  NAV_LOITER_TIME, NAV_DELAY, NAV_LAND, NAV_RETURN_TO_LAUNCH; DO_CHANGE_SPEED (type 0/1
  horizontal, 2 climb, 3 descent), DO_JUMP. DO commands after a navigation item run when it
  completes, as on ArduPilot. MISSION_SET_CURRENT jumps at once. A mission uploaded in
  flight: the item being flown is finished, the next comes from the new mission. At the
  end it holds where it is (PX4: "Mission finished, loitering", AUTO.LOITER);
- *GUIDED / OFFBOARD*: position targets (flown at the horizontal speed) and velocity
  targets (for ``GUID_TIMEOUT`` s, then it stops; PX4 OFFBOARD without setpoints for
  ``COM_OF_LOSS_T`` falls back to AUTO.LOITER); NAV_TAKEOFF on the ground;
- *hold* modes stop and hold; *RTL* climbs to ``RTL_ALT``, returns home and lands; *LAND*
  descends (``LAND_SPEED`` below 10 m) and disarms on the ground.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from prfi_ros.geodetic import GeoPoint, geodetic_to_enu
from prfi_ros.mission.items import MissionItem
from prfi_ros.mission.sim_flavours import (
    GUIDED,
    HOLD,
    LAND,
    MANUAL,
    MISSION,
    RTL,
    TAKEOFF,
    Flavour,
)
from prfi_ros.mission.sim_physics import Limits, PointMass

MAV_RESULT_ACCEPTED = 0
MAV_RESULT_FAILED = 4
MAV_SEVERITY_CRITICAL = 2
MAV_SEVERITY_WARNING = 4
MAV_SEVERITY_INFO = 6
#: MISSION_CURRENT.mission_state values.
NO_MISSION, NOT_STARTED, ACTIVE, PAUSED, COMPLETE = 1, 2, 3, 4, 5
FORCE_DISARM_MAGIC = 21196
#: Below this height LAND descends at the landing speed, m.
LAND_SLOW_BELOW_M = 10.0
#: A take-off is complete this close to its height, m.
TAKEOFF_TOLERANCE_M = 0.1
#: PX4 takes OFFBOARD only with a setpoint this recent, s.
OFFBOARD_SETPOINT_AGE_S = 0.5
#: Fastest horizontal velocity target ArduCopter's GUIDED follows here, m/s.
GUIDED_SPEED_CAP_MPS = 20.0


class Flight:
    """One vehicle's autopilot state and behaviour (see the module doc).

    ``params`` are the flavour's live parameters (:func:`sim_flavours.default_params`),
    ``home`` its take-off point (deg, deg, m AMSL): the local ENU frame's origin.
    """

    def __init__(
        self,
        flavour: Flavour,
        params: dict[str, float],
        home: GeoPoint,
        *,
        ready_after_s: float = 0.0,
        takeoff_delay_s: float = 4.0,
        accept_radius_m: float = 0.2,
    ) -> None:
        self.flavour = flavour
        self.params = params
        self.home = home
        self.ready_after_s = ready_after_s
        self.takeoff_delay_s = takeoff_delay_s
        self.accept_radius_m = accept_radius_m
        self.t = 0.0
        #: Commanded speeds (m/s; ``None``: the parameter's).
        self.speed: float | None = None
        self.climb: float | None = None
        self.descent: float | None = None
        self.body = PointMass(self._limits())
        self.armed = False
        self.armed_at = 0.0
        self.mode = flavour.boot_mode
        self.items: tuple[MissionItem, ...] = ()
        self.current = 0
        self.mission_state = NO_MISSION
        #: MISSION_START (or AUTO in the air) let the mission run.
        self.auto_armed = False
        #: ("text", severity, text) | ("reached", seq) | ("current", seq): to send.
        self.events: list[tuple[Any, ...]] = []
        self._nav: dict[str, Any] | None = None
        self._hold: np.ndarray | None = None
        self._target: np.ndarray | None = None
        self._velocity: tuple[np.ndarray, float] | None = None  # (m/s ENU, until t)
        self._last_setpoint = -math.inf
        self._spool_until: float | None = None
        self._phase: list[np.ndarray] = []  # RTL waypoints still to fly
        self._jumps: dict[int, int] = {}
        self.heading_deg = 0.0
        #: ``(simulation time, seq)`` of every accepted MISSION_SET_CURRENT.
        self.set_current_log: list[tuple[float, int]] = []

    # -- state ------------------------------------------------------------------------

    @property
    def ready(self) -> bool:
        """GPS fix and position estimate (``ready_after_s`` after boot)."""
        return self.t >= self.ready_after_s

    @property
    def airborne(self) -> bool:
        """True if off the ground (or climbing off it)."""
        return not self.body.on_ground

    @property
    def first_seq(self) -> int:
        """First flown item: 1 on ArduPilot (0 is home), else 0."""
        return 1 if self.flavour.ardupilot else 0

    @property
    def mission_total(self) -> int:
        """MISSION_CURRENT.total: items excluding ArduPilot's home."""
        return max(len(self.items) - self.first_seq, 0)

    def _p(self, name: str, default: float) -> float:
        return float(self.params.get(name, default))

    def _limits(self, *, takeoff: bool = False, land: bool = False) -> Limits:
        ardu = self.flavour.ardupilot
        if ardu:
            speed, up = self._p("WPNAV_SPEED", 500) / 100, self._p("WPNAV_SPEED_UP", 250) / 100
            down = self._p("WPNAV_SPEED_DN", 150) / 100
            accel, accel_z = self._p("WPNAV_ACCEL", 100) / 100, self._p("WPNAV_ACCEL_Z", 250) / 100
        else:
            speed, up = self._p("MPC_XY_CRUISE", 5), self._p("MPC_Z_V_AUTO_UP", 3)
            down, accel = self._p("MPC_Z_V_AUTO_DN", 1.5), self._p("MPC_ACC_HOR", 3)
            accel_z = self._p("MPC_ACC_UP_MAX", 4)
        speed = self.speed or speed
        if not ardu:
            speed = min(speed, self._p("MPC_XY_VEL_MAX", 12))
        up, down = self.climb or up, self.descent or down
        if takeoff and not ardu:
            up = self._p("MPC_TKO_SPEED", 1.5)
        if land and self.body.position[2] < LAND_SLOW_BELOW_M:
            down = self._p("LAND_SPEED", 50) / 100 if ardu else self._p("MPC_LAND_SPEED", 0.7)
        return Limits(speed, up, down, accel, accel_z)

    def say(self, text: str, severity: int = MAV_SEVERITY_INFO) -> None:
        """Queue a STATUSTEXT."""
        self.events.append(("text", severity, text))

    def _set_current(self, seq: int) -> None:
        self.current = seq
        self.events.append(("current", seq))

    # -- commands ---------------------------------------------------------------------

    def arm(self) -> int:
        """MAV_CMD_COMPONENT_ARM_DISARM 1."""
        if self.armed:
            return MAV_RESULT_ACCEPTED
        if not self.ready:
            prefix = "Arm" if self.flavour.ardupilot else "Preflight Fail"
            self.say(f"{prefix}: waiting for GPS fix and EKF position", MAV_SEVERITY_CRITICAL)
            return MAV_RESULT_FAILED
        if self.mode in self.flavour.not_armable:
            self.say("Arm: Mode not armable", MAV_SEVERITY_CRITICAL)
            return MAV_RESULT_FAILED
        self.armed, self.armed_at = True, self.t
        self.speed = self.climb = self.descent = None
        self.say("Arming motors" if self.flavour.ardupilot else "Armed by external command")
        return MAV_RESULT_ACCEPTED

    def disarm(self, force: bool = False) -> int:
        """MAV_CMD_COMPONENT_ARM_DISARM 0 (``force``: param2 21196, even in the air)."""
        if self.armed and self.airborne and not force:
            self.say("Disarm: vehicle is flying", MAV_SEVERITY_CRITICAL)
            return MAV_RESULT_FAILED
        if self.armed:
            self.armed = False
            self.auto_armed = False
            self._spool_until = None
            self.say(
                "Disarming motors" if self.flavour.ardupilot else "Disarmed by external command"
            )
        return MAV_RESULT_ACCEPTED

    def set_mode(self, name: str) -> int:
        """Change to mode ``name`` (a name of the flavour's)."""
        f = self.flavour
        if name in f.needs_position and not self.ready:
            self.say(f"Mode change to {name} failed: requires position", MAV_SEVERITY_WARNING)
            return MAV_RESULT_FAILED
        what = f.behaviour(name)
        stale = self.t - self._last_setpoint > OFFBOARD_SETPOINT_AGE_S
        if what == GUIDED and not f.ardupilot and stale:
            self.say("Switching to Offboard rejected: no offboard signal", MAV_SEVERITY_WARNING)
            return MAV_RESULT_FAILED
        if what == MISSION and len(self.items) <= self.first_seq:
            self.say(f"Mode change to {name} failed: no mission", MAV_SEVERITY_WARNING)
            return MAV_RESULT_FAILED
        leaving = self.flavour.behaviour(self.mode) == MISSION and what != MISSION
        if leaving and self.mission_state == ACTIVE:
            self.mission_state = PAUSED
        self.mode = name
        self._hold = self.body.stopping_point() if self.airborne else None
        if what == GUIDED:
            self._velocity = None  # setpoints streamed before the switch are kept
        elif what == MISSION:
            self.auto_armed = self.airborne or (self.armed and not f.ardupilot)
            if self.auto_armed:
                self._resume()
        elif what == RTL:
            self._start_rtl()
        return MAV_RESULT_ACCEPTED

    def mission_start(self) -> int:
        """MAV_CMD_MISSION_START: the mission from its current item (first after upload)."""
        if len(self.items) <= self.first_seq:
            self.say("Mission: no mission to start", MAV_SEVERITY_WARNING)
            return MAV_RESULT_FAILED
        if not self.flavour.ardupilot and not self.armed and self.arm() != MAV_RESULT_ACCEPTED:
            return MAV_RESULT_FAILED
        if self.set_mode(self.flavour.mission_mode) != MAV_RESULT_ACCEPTED:
            return MAV_RESULT_FAILED
        self.auto_armed = True
        self._resume()
        return MAV_RESULT_ACCEPTED

    def _resume(self) -> None:
        if self.mission_state in (COMPLETE, NOT_STARTED) or self.current < self.first_seq:
            self._jumps.clear()
            self.current = self.first_seq
        if self._nav is None or self._nav["seq"] != self.current:
            self._start_item(self.current)
        self.mission_state = ACTIVE

    def set_current(self, seq: int) -> bool:
        """MISSION_SET_CURRENT / DO_SET_MISSION_CURRENT: fly item ``seq`` next (at once in
        a running mission); False if there is no such item."""
        if self.flavour.ardupilot and seq == 0:
            seq = 1
        if not self.first_seq <= seq < len(self.items):
            return False
        self.set_current_log.append((self.t, seq))
        if self.flavour.behaviour(self.mode) == MISSION and self.auto_armed:
            self._start_item(seq)
        else:
            self._nav = None
            self._set_current(seq)
            if self.mission_state == COMPLETE:
                self.mission_state = PAUSED
        return True

    def change_speed(self, kind: int, speed: float) -> None:
        """DO_CHANGE_SPEED: type 0/1 horizontal, 2 climb, 3 descent (m/s; <= 0 keeps it)."""
        if speed <= 0:
            return
        if kind in (0, 1):
            self.speed = float(speed)
        elif kind == 2:
            self.climb = float(speed)
        elif kind == 3:
            self.descent = float(speed)

    def mission_stored(self, items: Sequence[MissionItem]) -> None:
        """A new mission was accepted. In a running mission the item being flown is
        finished first; otherwise the next start begins at the first item."""
        self.items = tuple(items)
        self._jumps.clear()
        if len(self.items) <= self.first_seq:
            self.mission_state = NO_MISSION
            self._nav = None
            return
        running = self.flavour.behaviour(self.mode) == MISSION and self.auto_armed
        if running and self._nav is not None:
            return
        self.mission_state = NOT_STARTED
        self._nav = None
        self._set_current(self.first_seq)

    def guided_target(
        self, position: np.ndarray | None = None, velocity: np.ndarray | None = None
    ) -> bool:
        """SET_POSITION_TARGET_*: fly to ``position`` (m ENU) or at ``velocity`` (m/s ENU);
        taken in GUIDED / OFFBOARD only (PX4 keeps the latest for the switch)."""
        self._last_setpoint = self.t
        if self.flavour.behaviour(self.mode) != GUIDED and self.flavour.ardupilot:
            return False
        if position is not None:
            self._target, self._velocity = np.asarray(position, float), None
        elif velocity is not None:
            timeout = self._p("GUID_TIMEOUT", 3) if self.flavour.ardupilot else math.inf
            self._target, self._velocity = None, (np.asarray(velocity, float), self.t + timeout)
        return True

    def takeoff(self, alt_m: float) -> int:
        """MAV_CMD_NAV_TAKEOFF in GUIDED: climb to ``alt_m`` above home."""
        if not (self.armed and self.flavour.behaviour(self.mode) == GUIDED) or self.airborne:
            return MAV_RESULT_FAILED
        self._target = np.array([self.body.position[0], self.body.position[1], float(alt_m)])
        self._spool_until = self.t + self.takeoff_delay_s
        return MAV_RESULT_ACCEPTED

    def reposition(self, position: np.ndarray) -> int:
        """MAV_CMD_DO_REPOSITION: fly there and hold (GUIDED on ArduPilot, AUTO.LOITER on PX4)."""
        if not (self.armed and self.airborne):
            return MAV_RESULT_FAILED
        mode = self.flavour.guided_mode if self.flavour.ardupilot else self.flavour.hold_mode
        if self.mode != mode and self.set_mode(mode) != MAV_RESULT_ACCEPTED:
            return MAV_RESULT_FAILED
        self._target = self._hold = np.asarray(position, float)
        return MAV_RESULT_ACCEPTED

    # -- the mission ------------------------------------------------------------------

    def item_position(self, item: MissionItem) -> np.ndarray:
        """Where a navigation item is (m, ENU from home); lat/lon 0 = here, z relative to
        home in relative and terrain frames, AMSL in global frames."""
        here = self.body.position
        if item.x == 0 and item.y == 0:
            x, y = float(here[0]), float(here[1])
        else:
            e, n, _ = geodetic_to_enu(item.x / 1e7, item.y / 1e7, 0.0, self.home)
            x, y = float(e), float(n)
        z = float(item.z) - (self.home.alt_m if item.frame in (0, 5) else 0.0)
        if item.command in (20, 21, 93):
            z = float(here[2])
        return np.array([x, y, z])

    def _start_item(self, seq: int) -> None:
        """Run DO items from ``seq`` on, then start the next navigation item (or end)."""
        for _ in range(len(self.items) + 1):
            if seq >= len(self.items):
                self._finish()
                return
            item = self.items[seq]
            if item.command == 178:
                self.change_speed(int(item.param1), float(item.param2))
                seq += 1
            elif item.command == 177:
                seq = self._jump(seq, item)
            elif item.command in (224,):
                seq += 1
            else:
                break
        else:
            self._finish()
            return
        self._nav = {"seq": seq, "item": item, "target": self.item_position(item), "since": None}
        if item.command == 22 and not self.airborne:
            self._spool_until = self.t + self.takeoff_delay_s
        elif item.command == 20:
            self._start_rtl()
        self._set_current(seq)
        self.mission_state = ACTIVE

    def _jump(self, seq: int, item: MissionItem) -> int:
        left = self._jumps.setdefault(seq, int(item.param2))
        if left == 0:
            return seq + 1
        if left > 0:
            self._jumps[seq] = left - 1
        return int(item.param1)

    def _finish(self) -> None:
        self._nav = None
        self.mission_state = COMPLETE
        self._hold = self.body.stopping_point()
        if self.flavour.ardupilot:
            self.say("Mission complete")
        else:
            self.say("Mission finished, loitering")
            self.mode = self.flavour.hold_mode

    def _complete(self, nav: dict[str, Any]) -> None:
        seq = nav["seq"]
        if self.flavour.ardupilot:
            self.say(f"Reached command #{seq}")
        self._start_item(seq + 1)

    def _mission_step(self, dt: float) -> None:
        nav = self._nav
        if nav is None:
            self._hold_step(dt)
            return
        item, target, cmd = nav["item"], nav["target"], nav["item"].command
        body = self.body
        if cmd == 22:  # take-off: straight up (PX4 then to its lat/lon)
            alt = float(target[2])
            if not self.flavour.ardupilot:
                alt = max(alt, self._p("MIS_TAKEOFF_ALT", 2.5))
            body.limits = self._limits(takeoff=True)
            if nav["since"] is None:
                body.fly_to(np.array([body.position[0], body.position[1], alt]), dt)
                if body.position[2] >= alt - TAKEOFF_TOLERANCE_M:
                    nav["since"] = self.t
                    if self.flavour.ardupilot:
                        self._complete(nav)
                return
            if body.fly_to(np.array([target[0], target[1], alt]), dt) < self.accept_radius_m:
                self._complete(nav)
            return
        if cmd in (20, 21):  # RTL / land as mission items
            self._rtl_step(dt) if cmd == 20 else self._land_step(dt)
            if not self.armed:
                self._complete(nav)
            return
        if cmd == 93:  # NAV_DELAY: hold here param1 s
            nav.setdefault("until", self.t + max(float(item.param1), 0.0))
            body.limits = self._limits()
            body.fly_to(target, dt)
            if self.t >= nav["until"]:
                self._complete(nav)
            return
        body.limits = self._limits()
        if "exit" not in nav:
            nav["exit"] = self._exit_speed(nav)
        left = body.fly_to(target, dt, nav["exit"] if nav["since"] is None else 0.0)
        if nav["since"] is None and left < self.accept_radius_m:
            nav["since"] = self.t
            if cmd == 16:
                self.events.append(("reached", nav["seq"]))
        if nav["since"] is None or cmd == 17:
            return
        if self.t - nav["since"] >= max(float(item.param1), 0.0):
            self._complete(nav)

    def _exit_speed(self, nav: dict[str, Any]) -> float:
        """Speed (m/s) to pass a waypoint with no hold at: the slower of this leg's and the
        next leg's horizontal speed, times the cosine of the turn (0 from 90 degrees on),
        as a multicopter rounds a corner instead of stopping; 0 before anything else."""
        item = nav["item"]
        if item.command != 16 or item.param1 > 0:
            return 0.0
        speed = self.body.limits.speed_mps
        for later in self.items[nav["seq"] + 1 :]:
            if later.command == 178 and int(later.param1) in (0, 1) and later.param2 > 0:
                speed = min(speed, float(later.param2))
            elif later.command in (16, 17):
                incoming = nav["target"] - self.body.position
                outgoing = self.item_position(later) - nav["target"]
                norms = float(np.linalg.norm(incoming) * np.linalg.norm(outgoing))
                if norms < 1e-9:
                    return 0.0
                return speed * max(float(np.dot(incoming, outgoing)) / norms, 0.0)
            elif later.command not in (177, 224):
                return 0.0
        return 0.0

    # -- other modes ------------------------------------------------------------------

    def _hold_step(self, dt: float) -> None:
        if self._hold is None:
            self._hold = self.body.stopping_point()
        self.body.limits = self._limits()
        self.body.fly_to(self._hold, dt)

    def _guided_step(self, dt: float) -> None:
        body = self.body
        if self._target is not None:
            body.limits = self._limits(takeoff=not self.airborne)
            body.fly_to(self._target, dt)
            return
        if self._velocity is not None:
            v, until = self._velocity
            if self.t < until:
                cap = self._p("MPC_XY_VEL_MAX", GUIDED_SPEED_CAP_MPS)
                body.limits = self._limits()
                body.limits.speed_mps = cap
                horizontal = float(np.hypot(v[0], v[1]))
                if horizontal > cap:
                    v = v * np.array([cap / horizontal, cap / horizontal, 1.0])
                body.fly_velocity(v, dt)
                return
            self._velocity = None
            self._hold = body.stopping_point()
        elif not self.flavour.ardupilot and self.t - self._last_setpoint > self._p(
            "COM_OF_LOSS_T", 1.0
        ):
            self.say("Failsafe: no offboard setpoints, holding", MAV_SEVERITY_WARNING)
            self.mode = self.flavour.hold_mode
        self._hold_step(dt)

    def _start_rtl(self) -> None:
        here = self.body.position
        if self.flavour.ardupilot:
            alt = max(float(here[2]), self._p("RTL_ALT", 1500) / 100)
        else:
            alt = max(float(here[2]), self._p("RTL_RETURN_ALT", 30))
        self._phase = [np.array([here[0], here[1], alt]), np.array([0.0, 0.0, alt])]

    def _rtl_step(self, dt: float) -> None:
        if self._phase:
            self.body.limits = self._limits()
            if self.body.fly_to(self._phase[0], dt) < self.accept_radius_m:
                self._phase.pop(0)
                self._hold = self.body.position.copy()
            return
        self._land_step(dt)

    def _land_step(self, dt: float) -> None:
        here = self.body.position
        self.body.limits = self._limits(land=True)
        self.body.fly_to(np.array([here[0], here[1], 0.0]), dt)
        if self.body.on_ground:
            self.say("Landed")
            self.disarm()

    # -- time -------------------------------------------------------------------------

    def step(self, dt: float) -> None:
        """Advance the simulation ``dt`` s."""
        self.t += dt
        body = self.body
        if not self.armed:
            if self.airborne:
                body.fall(dt)
            return
        if self._spool_until is not None:
            if self.t < self._spool_until:
                return
            self._spool_until = None
        what = self.flavour.behaviour(self.mode)
        if what == MISSION and self.auto_armed:
            self._mission_step(dt)
        elif what == GUIDED:
            self._guided_step(dt)
        elif what == RTL:
            self._rtl_step(dt)
        elif what == LAND:
            self._land_step(dt)
        elif what == TAKEOFF:
            alt = self._p("MIS_TAKEOFF_ALT", 2.5)
            body.limits = self._limits(takeoff=True)
            here = body.position
            body.fly_to(np.array([here[0], here[1], alt]), dt)
            if body.position[2] >= alt - TAKEOFF_TOLERANCE_M:
                self.mode = self.flavour.hold_mode
        elif what in (HOLD, MANUAL) and self.airborne:
            self._hold_step(dt)
        v = body.velocity
        if math.hypot(v[0], v[1]) > 0.3:
            self.heading_deg = math.degrees(math.atan2(v[0], v[1])) % 360.0
        self._auto_disarm()

    def _auto_disarm(self) -> None:
        if not self.armed or self.airborne or self._spool_until is not None:
            return
        flying_soon = self._nav is not None and self._nav["item"].command == 22
        if self._target is not None and self.flavour.behaviour(self.mode) == GUIDED:
            flying_soon = True
        limit = self._p("DISARM_DELAY" if self.flavour.ardupilot else "COM_DISARM_PRFLT", 10.0)
        if not flying_soon and self.t - self.armed_at > limit:
            self.say("Disarming: not flying")
            self.disarm()
