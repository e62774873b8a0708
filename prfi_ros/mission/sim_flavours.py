"""How the simulated relay vehicle presents itself: as ArduCopter (default) or as PX4.

A flavour is the autopilot's numbers and names: ``MAV_AUTOPILOT`` in the heartbeat, its
flight modes (custom mode numbers, what each does in the simulation), the mode it boots
in, which modes fly the mission, follow GUIDED/OFFBOARD targets, hold, return or land, and
the parameters our start path reads and sets (ArduCopter ``WPNAV_*``, PX4 ``MPC_*``). The
parameters are live: the simulation flies with their current values.

>>> ARDUCOPTER.mode_number("GUIDED"), ARDUCOPTER.mode_name(3)
(4, 'AUTO')
>>> PX4.mode_number("AUTO.MISSION") == (4 << 16) | (4 << 24)
True
"""

from __future__ import annotations

from dataclasses import dataclass

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12

#: What a mode does in the simulation.
MISSION, GUIDED, HOLD, RTL, LAND, TAKEOFF, MANUAL = (
    "mission",
    "guided",
    "hold",
    "rtl",
    "land",
    "takeoff",
    "manual",
)


@dataclass(frozen=True)
class Flavour:
    """One autopilot family as the simulated vehicle shows it (see the module doc)."""

    name: str
    mav_autopilot: int
    #: mode name -> (custom mode number, behaviour)
    modes: dict[str, tuple[int, str]]
    boot_mode: str
    mission_mode: str
    guided_mode: str
    hold_mode: str
    rtl_mode: str
    land_mode: str
    #: ArduPilot: item 0 is home, legacy MISSION_REQUEST, items stored as AP_Mission does.
    ardupilot: bool
    #: Modes that need a position estimate (refused before the vehicle is ready).
    needs_position: frozenset[str]
    #: Modes arming is refused in.
    not_armable: frozenset[str]

    def mode_number(self, name: str) -> int:
        """Custom mode number of ``name``."""
        return self.modes[name][0]

    def mode_name(self, number: int) -> str | None:
        """Name of custom mode ``number`` (``None``: not a mode of this autopilot)."""
        for name, (num, _) in self.modes.items():
            if num == number:
                return name
        return None

    def behaviour(self, name: str) -> str:
        """What mode ``name`` does (:data:`MISSION`, :data:`GUIDED` ...)."""
        return self.modes[name][1]


def _px4(main: int, sub: int = 0) -> int:
    """PX4's custom mode: main mode in bits 16-23, sub mode in bits 24-31."""
    return (main << 16) | (sub << 24)


ARDUCOPTER = Flavour(
    name="ardupilot",
    mav_autopilot=MAV_AUTOPILOT_ARDUPILOTMEGA,
    modes={
        "STABILIZE": (0, MANUAL),
        "ACRO": (1, MANUAL),
        "ALT_HOLD": (2, HOLD),
        "AUTO": (3, MISSION),
        "GUIDED": (4, GUIDED),
        "LOITER": (5, HOLD),
        "RTL": (6, RTL),
        "LAND": (9, LAND),
        "POSHOLD": (16, HOLD),
        "BRAKE": (17, HOLD),
        "SMART_RTL": (21, RTL),
    },
    boot_mode="STABILIZE",
    mission_mode="AUTO",
    guided_mode="GUIDED",
    hold_mode="LOITER",
    rtl_mode="RTL",
    land_mode="LAND",
    ardupilot=True,
    needs_position=frozenset({"AUTO", "GUIDED", "LOITER", "RTL", "POSHOLD", "BRAKE", "SMART_RTL"}),
    not_armable=frozenset({"RTL", "LAND", "SMART_RTL"}),
)

PX4 = Flavour(
    name="px4",
    mav_autopilot=MAV_AUTOPILOT_PX4,
    modes={
        "MANUAL": (_px4(1), MANUAL),
        "ALTCTL": (_px4(2), HOLD),
        "POSCTL": (_px4(3), HOLD),
        "AUTO.TAKEOFF": (_px4(4, 2), TAKEOFF),
        "AUTO.LOITER": (_px4(4, 3), HOLD),
        "AUTO.MISSION": (_px4(4, 4), MISSION),
        "AUTO.RTL": (_px4(4, 5), RTL),
        "AUTO.LAND": (_px4(4, 6), LAND),
        "ACRO": (_px4(5), MANUAL),
        "OFFBOARD": (_px4(6), GUIDED),
        "STABILIZED": (_px4(7), MANUAL),
    },
    boot_mode="AUTO.LOITER",
    mission_mode="AUTO.MISSION",
    guided_mode="OFFBOARD",
    hold_mode="AUTO.LOITER",
    rtl_mode="AUTO.RTL",
    land_mode="AUTO.LAND",
    ardupilot=False,
    needs_position=frozenset(
        {"POSCTL", "AUTO.TAKEOFF", "AUTO.LOITER", "AUTO.MISSION", "AUTO.RTL", "OFFBOARD"}
    ),
    not_armable=frozenset({"AUTO.RTL", "AUTO.LAND"}),
)

FLAVOURS = {ARDUCOPTER.name: ARDUCOPTER, PX4.name: PX4}


def default_params(
    flavour: Flavour,
    speed_mps: float,
    climb_mps: float,
    descent_mps: float,
    accel_mps2: float,
    accel_z_mps2: float,
) -> dict[str, float]:
    """The vehicle parameters (their autopilot's units) for these speeds and accelerations."""
    if flavour.ardupilot:
        return {
            "WPNAV_SPEED": speed_mps * 100,  # cm/s
            "WPNAV_SPEED_UP": climb_mps * 100,
            "WPNAV_SPEED_DN": descent_mps * 100,
            "WPNAV_ACCEL": accel_mps2 * 100,  # cm/s/s
            "WPNAV_ACCEL_Z": accel_z_mps2 * 100,
            "WPNAV_JERK": 1.0,  # m/s/s/s (reported; the simulation does not limit jerk)
            "RTL_ALT": 1500.0,  # cm
            "LAND_SPEED": 50.0,  # cm/s
            "DISARM_DELAY": 10.0,  # s
            "GUID_TIMEOUT": 3.0,  # s
        }
    return {
        "MPC_XY_CRUISE": speed_mps,
        "MPC_XY_VEL_MAX": 12.0,
        "MPC_Z_V_AUTO_UP": climb_mps,
        "MPC_Z_V_AUTO_DN": descent_mps,
        "MPC_Z_VEL_MAX_UP": 3.0,
        "MPC_Z_VEL_MAX_DN": 1.5,
        "MPC_ACC_HOR": accel_mps2,
        "MPC_ACC_HOR_MAX": 5.0,
        "MPC_ACC_UP_MAX": accel_z_mps2,
        "MPC_TKO_SPEED": 1.5,
        "MPC_LAND_SPEED": 0.7,
        "MIS_TAKEOFF_ALT": 2.5,
        "RTL_RETURN_ALT": 30.0,
        "COM_DISARM_PRFLT": 10.0,
        "COM_OF_LOSS_T": 1.0,
    }
