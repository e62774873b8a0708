"""Plain-language meaning of ``MAV_MISSION_RESULT`` and ``MAV_RESULT`` codes.

>>> mission_result_name(2)
'MAV_MISSION_UNSUPPORTED_FRAME'
>>> explain_mission_result(2)
'the autopilot does not accept the coordinate frame of this item'
>>> explain_mission_result(99)
'unknown result code 99'
"""

from __future__ import annotations

#: ``MAV_MISSION_RESULT`` value -> (name, what it means for the operator).
MISSION_RESULTS: dict[int, tuple[str, str]] = {
    0: ("MAV_MISSION_ACCEPTED", "mission accepted"),
    1: ("MAV_MISSION_ERROR", "the autopilot reported a generic mission error"),
    2: (
        "MAV_MISSION_UNSUPPORTED_FRAME",
        "the autopilot does not accept the coordinate frame of this item",
    ),
    3: ("MAV_MISSION_UNSUPPORTED", "the autopilot does not support this command"),
    4: ("MAV_MISSION_NO_SPACE", "the mission has more items than the autopilot can store"),
    5: ("MAV_MISSION_INVALID", "one of the item's parameters is invalid"),
    6: ("MAV_MISSION_INVALID_PARAM1", "param1 of this item is out of range"),
    7: ("MAV_MISSION_INVALID_PARAM2", "param2 of this item is out of range"),
    8: ("MAV_MISSION_INVALID_PARAM3", "param3 of this item is out of range"),
    9: ("MAV_MISSION_INVALID_PARAM4", "param4 of this item is out of range"),
    10: ("MAV_MISSION_INVALID_PARAM5_X", "the latitude / x of this item is out of range"),
    11: ("MAV_MISSION_INVALID_PARAM6_Y", "the longitude / y of this item is out of range"),
    12: ("MAV_MISSION_INVALID_PARAM7", "the altitude / z of this item is out of range"),
    13: ("MAV_MISSION_INVALID_SEQUENCE", "the autopilot received an item out of sequence"),
    14: ("MAV_MISSION_DENIED", "the autopilot refuses mission changes now (e.g. while flying)"),
    15: (
        "MAV_MISSION_OPERATION_CANCELLED",
        "the autopilot cancelled the transfer (it waited too long for an item)",
    ),
}

#: ``MAV_RESULT`` value -> name (replies to ``COMMAND_LONG``).
COMMAND_RESULTS: dict[int, str] = {
    0: "MAV_RESULT_ACCEPTED",
    1: "MAV_RESULT_TEMPORARILY_REJECTED",
    2: "MAV_RESULT_DENIED",
    3: "MAV_RESULT_UNSUPPORTED",
    4: "MAV_RESULT_FAILED",
    5: "MAV_RESULT_IN_PROGRESS",
    6: "MAV_RESULT_CANCELLED",
    7: "MAV_RESULT_COMMAND_LONG_ONLY",
    8: "MAV_RESULT_COMMAND_INT_ONLY",
}

MAV_MISSION_ACCEPTED = 0
MAV_MISSION_INVALID_SEQUENCE = 13


def mission_result_name(result: int) -> str:
    """The ``MAV_MISSION_RESULT`` name of ``result`` (``MAV_MISSION_RESULT_<n>`` if unknown)."""
    entry = MISSION_RESULTS.get(int(result))
    return entry[0] if entry else f"MAV_MISSION_RESULT_{int(result)}"


def explain_mission_result(result: int) -> str:
    """What ``result`` means, in words an operator can act on."""
    entry = MISSION_RESULTS.get(int(result))
    return entry[1] if entry else f"unknown result code {int(result)}"


def command_result_name(result: int) -> str:
    """The ``MAV_RESULT`` name of ``result`` (``MAV_RESULT_<n>`` if unknown)."""
    return COMMAND_RESULTS.get(int(result), f"MAV_RESULT_{int(result)}")
