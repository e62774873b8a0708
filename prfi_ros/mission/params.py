"""Vehicle parameters over MAVLink: read one (``PARAM_REQUEST_READ``), set one (``PARAM_SET``,
confirmed by the ``PARAM_VALUE`` echo), and the ones a flight depends on.

PX4 sends integer parameters byte-wise in the float field (``MAV_PARAM_TYPE`` 1..6);
ArduPilot sends every value as a float. Both are handled.
"""

from __future__ import annotations

import math
import struct
import time
from dataclasses import dataclass
from typing import Any

from prfi_ros.mission.errors import LinkError, MissionError, StartError
from prfi_ros.mission.items import Mission
from prfi_ros.mission.link import MavLink

#: MAV_PARAM_TYPE of integers (uint8 .. int32).
INT_TYPES = frozenset({1, 2, 3, 4, 5, 6})
MAV_PARAM_TYPE_REAL32 = 9


@dataclass(frozen=True)
class ParamValue:
    """A parameter as the vehicle holds it."""

    name: str
    value: float
    param_type: int


def _decode(msg: Any, bytewise: bool) -> float:
    if bytewise and msg.param_type in INT_TYPES:
        return float(struct.unpack("<i", struct.pack("<f", msg.param_value))[0])
    return float(msg.param_value)


def _encode(value: float, param_type: int, bytewise: bool) -> float:
    if bytewise and param_type in INT_TYPES:
        return struct.unpack("<f", struct.pack("<i", round(value)))[0]
    return float(value)


def _matches(name: str, system: int) -> Any:
    def accept(msg: Any) -> bool:
        return msg.get_srcSystem() == system and str(msg.param_id).rstrip("\x00") == name

    return accept


def _answer(
    link: MavLink, system: int, name: str, bytewise: bool, timeout_s: float
) -> ParamValue | None:
    msg = link.recv(["PARAM_VALUE"], time.monotonic() + timeout_s, _matches(name, system))
    if msg is None:
        return None
    return ParamValue(name, _decode(msg, bytewise), int(msg.param_type))


def read_param(
    link: MavLink,
    system: int,
    name: str,
    *,
    bytewise: bool = False,
    timeout_s: float = 1.0,
    retries: int = 3,
) -> ParamValue:
    """Read parameter ``name`` of ``system``; :class:`LinkError` if it never answers."""
    for _ in range(retries + 1):
        link.mav.param_request_read_send(system, 1, name.encode(), -1)
        got = _answer(link, system, name, bytewise, timeout_s)
        if got is not None:
            return got
    raise LinkError(
        name, f"system {system} did not answer PARAM_REQUEST_READ {name} ({retries + 1} tries)"
    )


def set_param(
    link: MavLink,
    system: int,
    name: str,
    value: float,
    *,
    bytewise: bool = False,
    timeout_s: float = 1.0,
    retries: int = 3,
) -> ParamValue:
    """Set ``name`` to ``value`` and return what the vehicle then holds (its echo)."""
    current = read_param(link, system, name, bytewise=bytewise, timeout_s=timeout_s)
    wire = _encode(value, current.param_type, bytewise)
    for _ in range(retries + 1):
        link.mav.param_set_send(system, 1, name.encode(), wire, current.param_type)
        got = _answer(link, system, name, bytewise, timeout_s)
        if got is not None and math.isclose(got.value, value, rel_tol=1e-5, abs_tol=1e-6):
            return got
    raise StartError(
        name, f"system {system} did not take {name} = {value:g} ({retries + 1} PARAM_SETs)"
    )


@dataclass(frozen=True)
class ParamCheck:
    """One parameter the flight depends on: what the vehicle had and now has."""

    name: str
    before: float
    after: float
    why: str

    def describe(self) -> str:
        """``WPNAV_SPEED_UP 250 -> 300 (take-off climb, cm/s)`` or ``... 250 (kept, ...)``."""
        change = (
            f"{self.before:g} -> {self.after:g}"
            if self.before != self.after
            else (f"{self.before:g} (kept)")
        )
        return f"{self.name} {change} ({self.why})"


def _at_least(value: float, floor: float) -> float:
    return value if value >= floor - 1e-6 else floor


def prepare_vehicle(
    link: MavLink,
    system: int,
    autopilot: int,
    mission: Mission,
    *,
    timed: bool = False,
    timeout_s: float = 1.0,
) -> list[ParamCheck]:
    """Read, and set where the flight needs it, the parameters ``mission`` depends on.

    ArduCopter (``autopilot`` 3): ``WPNAV_SPEED_UP/DN`` (cm/s; the take-off climbs at
    ``WPNAV_SPEED_UP``) raised to the mission's climb/descent speeds if lower;
    ``WPNAV_SPEED``, ``WPNAV_ACCEL`` and ``WPNAV_JERK`` are read and reported. PX4 (12):
    ``MPC_Z_V_AUTO_UP/DN`` set to the mission's climb/descent speeds (PX4 flies straight-up
    legs at them), ``MPC_XY_VEL_MAX`` raised to the speed limit if lower; a safe take-off
    height below ``MIS_TAKEOFF_ALT`` (PX4 would climb higher) is refused with
    :class:`StartError` naming ``takeoff_alt_m``; ``MPC_XY_CRUISE``, ``MPC_TKO_SPEED`` and
    ``COM_DISARM_PRFLT`` are read and reported. Other autopilots: nothing.

    ``timed`` (the streamed mode, which caps the commanded speed itself): the vehicle's
    speed limits are raised where they are below the plan's (ArduCopter ``WPNAV_SPEED``,
    ``WPNAV_SPEED_UP/DN``; PX4 ``MPC_XY_VEL_MAX``, ``MPC_Z_VEL_MAX_UP/DN``), the mission
    fallback's PX4 ``MPC_Z_V_AUTO_UP/DN`` set as for missions.
    """
    px4 = autopilot == 12
    rules: list[tuple[str, Any, str]]
    limit, climb, descent = (
        mission.speed_limit_mps,
        mission.climb_speed_mps,
        mission.descent_speed_mps,
    )
    if autopilot == 3 and timed:
        rules = [
            ("WPNAV_SPEED", limit * 100, "horizontal speed limit, cm/s"),
            ("WPNAV_SPEED_UP", climb * 100, "take-off and climb speed, cm/s"),
            ("WPNAV_SPEED_DN", descent * 100, "descent speed, cm/s"),
            ("WPNAV_ACCEL", None, "horizontal acceleration, cm/s/s"),
            ("WPNAV_JERK", None, "jerk limit, m/s/s/s"),
        ]
    elif px4 and timed:
        rules = [
            ("MPC_XY_VEL_MAX", limit, "horizontal speed limit, m/s"),
            ("MPC_Z_VEL_MAX_UP", climb, "climb speed limit, m/s"),
            ("MPC_Z_VEL_MAX_DN", descent, "descent speed limit, m/s"),
            ("MPC_Z_V_AUTO_UP", ("=", climb), "mission climb speed, m/s"),
            ("MPC_Z_V_AUTO_DN", ("=", descent), "mission descent speed, m/s"),
            ("MPC_ACC_HOR_MAX", None, "horizontal acceleration, m/s/s"),
            ("COM_OF_LOSS_T", None, "offboard setpoints lost after, s"),
            ("COM_DISARM_PRFLT", None, "disarm if not airborne within, s"),
        ]
    elif autopilot == 3:
        rules = [
            ("WPNAV_SPEED_UP", mission.climb_speed_mps * 100, "take-off and climb speed, cm/s"),
            ("WPNAV_SPEED_DN", mission.descent_speed_mps * 100, "descent speed, cm/s"),
            ("WPNAV_SPEED", None, "default horizontal speed, cm/s (the mission sets its own)"),
            ("WPNAV_ACCEL", None, "horizontal acceleration, cm/s/s"),
            ("WPNAV_JERK", None, "jerk limit, m/s/s/s"),
        ]
    elif px4:
        rules = [
            ("MPC_Z_V_AUTO_UP", ("=", mission.climb_speed_mps), "climb speed, m/s"),
            ("MPC_Z_V_AUTO_DN", ("=", mission.descent_speed_mps), "descent speed, m/s"),
            ("MPC_XY_VEL_MAX", mission.speed_limit_mps, "horizontal speed limit, m/s"),
            ("MPC_XY_CRUISE", None, "default cruise speed, m/s (the mission sets its own)"),
            ("MPC_TKO_SPEED", None, "take-off climb speed, m/s"),
            ("COM_DISARM_PRFLT", None, "disarm if not airborne within, s"),
        ]
    else:
        return []
    out = []
    for name, target, why in rules:
        current = read_param(link, system, name, bytewise=px4, timeout_s=timeout_s).value
        if target is None:
            after = current
        elif isinstance(target, tuple):
            after = float(target[1])
        else:
            after = _at_least(current, float(target))
        if not math.isclose(after, current, rel_tol=1e-4, abs_tol=1e-4):
            after = set_param(link, system, name, after, bytewise=px4, timeout_s=timeout_s).value
        else:
            after = current
        out.append(ParamCheck(name, current, after, why))
    if px4:
        minimum = read_param(link, system, "MIS_TAKEOFF_ALT", bytewise=True).value
        out.append(ParamCheck("MIS_TAKEOFF_ALT", minimum, minimum, "lowest take-off height, m"))
        if mission.takeoff_alt_m < minimum - 1e-3:
            raise StartError(
                "takeoff_alt_m",
                f"UAV {mission.uav}: the safe take-off height {mission.takeoff_alt_m:g} m is "
                f"below the autopilot's own minimum (MIS_TAKEOFF_ALT {minimum:g} m); rebuild "
                f"the missions with --takeoff-alt {minimum:g} or more",
            )
    return out


def set_flight_params(
    link: MavLink,
    system: int,
    params: dict[str, float],
    *,
    bytewise: bool = False,
    timeout_s: float = 1.0,
    why: str = "for the flight",
) -> list[ParamCheck]:
    """Set each of ``params`` (name: value) for a flight; what each was before is in the
    returned checks, for :func:`restore_params` afterwards."""
    out = []
    for name, value in params.items():
        before = read_param(link, system, name, bytewise=bytewise, timeout_s=timeout_s).value
        after = before
        if not math.isclose(before, value, rel_tol=1e-4, abs_tol=1e-4):
            after = set_param(link, system, name, value, bytewise=bytewise, timeout_s=timeout_s)
            after = after.value
        out.append(ParamCheck(name, before, after, why))
    return out


def restore_params(
    link: MavLink,
    system: int,
    checks: list[ParamCheck],
    *,
    bytewise: bool = False,
    timeout_s: float = 1.0,
) -> list[str]:
    """Set every parameter of ``checks`` that changed back to its value before; the names
    that could not be restored (no answer), not raised: the flight is over either way."""
    failed = []
    for check in checks:
        if check.before == check.after:
            continue
        try:
            set_param(
                link, system, check.name, check.before, bytewise=bytewise, timeout_s=timeout_s
            )
        except MissionError:
            failed.append(check.name)
    return failed
