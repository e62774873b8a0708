"""Autopilot dialects: how PX4 and ArduPilot want a mission written.

>>> get_profile("ardupilot").home_placeholder
True
>>> try:
...     get_profile("inav")
... except MissionConfigError as err:
...     print(err.field, "|", err.message)
autopilot | unknown autopilot profile 'inav'; choose one of: px4, ardupilot
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from prfi_ros.mission.errors import MissionConfigError
from prfi_ros.mission.items import (
    MAV_FRAME_GLOBAL,
    MAV_FRAME_GLOBAL_INT,
    MAV_FRAME_GLOBAL_RELATIVE_ALT,
    MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    MAV_FRAME_MISSION,
)

MAV_AUTOPILOT_GENERIC = 0
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12


@dataclass(frozen=True)
class AutopilotProfile:
    """The rules one autopilot family imposes on a mission.

    - ``home_placeholder``: seq 0 is the home position, overwritten by the autopilot and
      never flown (ArduPilot); the real mission starts at seq 1.
    - ``position_frame``: frame of position items; ``command_frame``: frame of
      DO_CHANGE_SPEED (PX4 accepts it only in ``MAV_FRAME_MISSION``).
    - ``accepted_position_frames``: position frames the autopilot accepts.
    - ``integer_hold``: hold times are whole seconds (ArduCopter stores them as integers);
      ``acceptance_radius``: param2 of NAV_WAYPOINT is the acceptance radius (PX4);
      ArduCopter neither stores nor returns it (it uses ``WPNAV_RADIUS``), so it is 0.
    - ``vertical_speed_command``: DO_CHANGE_SPEED speed types 2/3 (climb/descent) work in
      a mission (ArduCopter); PX4 takes only the horizontal speed, its vertical limits are
      the parameters ``MPC_Z_V_AUTO_UP/DN``.
    - ``yaw_param``: param4 of position items (NaN = PX4's "keep the default heading").
    - ``mav_autopilot``: ``MAV_AUTOPILOT`` in its heartbeat; ``qgc_firmware_type``: the
      ``firmwareType`` QGroundControl writes in ``.plan`` files.
    """

    name: str
    mav_autopilot: int
    qgc_firmware_type: int
    home_placeholder: bool
    integer_hold: bool
    acceptance_radius: bool
    yaw_param: float
    vertical_speed_command: bool = False
    position_frame: int = MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    command_frame: int = MAV_FRAME_MISSION
    home_frame: int = MAV_FRAME_GLOBAL
    accepted_position_frames: frozenset[int] = frozenset(
        {
            MAV_FRAME_GLOBAL,
            MAV_FRAME_GLOBAL_RELATIVE_ALT,
            MAV_FRAME_GLOBAL_INT,
            MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        }
    )

    @property
    def first_mission_seq(self) -> int:
        """Seq of the first flown item (1 with a home placeholder, else 0)."""
        return 1 if self.home_placeholder else 0


PX4 = AutopilotProfile(
    name="px4",
    mav_autopilot=MAV_AUTOPILOT_PX4,
    qgc_firmware_type=MAV_AUTOPILOT_PX4,
    home_placeholder=False,
    integer_hold=False,
    acceptance_radius=True,
    yaw_param=math.nan,
)

ARDUPILOT = AutopilotProfile(
    name="ardupilot",
    mav_autopilot=MAV_AUTOPILOT_ARDUPILOTMEGA,
    qgc_firmware_type=MAV_AUTOPILOT_ARDUPILOTMEGA,
    home_placeholder=True,
    integer_hold=True,
    acceptance_radius=False,
    yaw_param=0.0,
    vertical_speed_command=True,
)

PROFILES: dict[str, AutopilotProfile] = {PX4.name: PX4, ARDUPILOT.name: ARDUPILOT}


def get_profile(name: str | AutopilotProfile) -> AutopilotProfile:
    """The profile called ``name`` (``px4`` or ``ardupilot``, any case)."""
    if isinstance(name, AutopilotProfile):
        return name
    key = str(name).strip().lower()
    if key not in PROFILES:
        raise MissionConfigError(
            "autopilot",
            f"unknown autopilot profile {name!r}; choose one of: {', '.join(PROFILES)}",
        )
    return PROFILES[key]
