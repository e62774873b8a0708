"""Typed planning errors: each carries a numeric code, a message and the offending field.

The codes are shared by the library, the ``prfi`` command line and the ``PlanRelays``
service (``prfi_interfaces/srv/PlanRelays.srv`` repeats them as constants), so an operator
sees the same code wherever a request fails.

>>> err = InsideObstacleError("ue", "UE at (15, 15, 0) m is inside building 0")
>>> err.code, err.field, int(err.code)
(<ErrorCode.INSIDE_OBSTACLE: 11>, 'ue', 11)
>>> str(err)
'INSIDE_OBSTACLE (ue): UE at (15, 15, 0) m is inside building 0'
"""

from __future__ import annotations

from enum import IntEnum


class ErrorCode(IntEnum):
    """Result codes of a plan request (0 is success)."""

    SUCCESS = 0
    UNKNOWN = 1
    OUTSIDE_REGION = 10
    INSIDE_OBSTACLE = 11
    NON_FINITE_INPUT = 12
    INVALID_ARGUMENT = 13
    UNREACHABLE_RATE = 14
    UNSUPPORTED_RELAY_COUNT = 15
    UNKNOWN_PLANNER = 16
    NO_VALID_TRAJECTORY = 20
    TIMEOUT = 21
    SEPARATION_VIOLATION = 22
    NO_MAP = 30
    INVALID_MAP = 31
    NO_PLAN = 32
    INVALID_CONFIG = 40
    # Mission transfer to autopilots (prfi_ros.mission); not returned by PlanRelays.
    LINK_FAILED = 50
    MISSION_REJECTED = 51
    MISSION_PROTOCOL = 52
    MISSION_MISMATCH = 53
    COMMAND_REJECTED = 54
    # Live missions (the RelayMission action of relay_mission_node).
    UPLOAD_FAILED = 55
    START_FAILED = 56
    CANCELED = 60
    PREEMPTED = 61
    RELAY_LOST = 62
    NODE_UNAVAILABLE = 63


class PrfiError(Exception):
    """Base of every error this project raises on purpose.

    ``code`` is an :class:`ErrorCode`, ``message`` says what is wrong in the units' terms, and
    ``field`` names the request field or configuration key at fault (``None`` if none).
    """

    code: ErrorCode = ErrorCode.UNKNOWN

    def __init__(self, field: str | None, message: str) -> None:
        super().__init__(message)
        self.field = field
        self.message = message

    def __str__(self) -> str:
        where = f" ({self.field})" if self.field else ""
        return f"{self.code.name}{where}: {self.message}"


class PlanningError(PrfiError):
    """A plan request that cannot be served."""


class OutsideRegionError(PlanningError):
    """A position lies outside the scene's region."""

    code = ErrorCode.OUTSIDE_REGION


class InsideObstacleError(PlanningError):
    """A position lies inside a building or other obstacle."""

    code = ErrorCode.INSIDE_OBSTACLE


class NonFiniteInputError(PlanningError):
    """A number in the request is NaN or infinite."""

    code = ErrorCode.NON_FINITE_INPUT


class InvalidArgumentError(PlanningError):
    """A value is out of its allowed range (e.g. a negative rate or speed)."""

    code = ErrorCode.INVALID_ARGUMENT


class UnreachableRateError(PlanningError):
    """No configuration can deliver the requested rate; the message names the limiting hop."""

    code = ErrorCode.UNREACHABLE_RATE


class UnsupportedRelayCountError(PlanningError):
    """The planner does not support this number of relays."""

    code = ErrorCode.UNSUPPORTED_RELAY_COUNT


class UnknownPlannerError(PlanningError):
    """No planner of that name exists."""

    code = ErrorCode.UNKNOWN_PLANNER


class NoValidTrajectoryError(PlanningError):
    """The planner searched and found no valid trajectory."""

    code = ErrorCode.NO_VALID_TRAJECTORY


class SeparationViolationError(PlanningError):
    """A trajectory brings two relays closer than ``min_separation_m`` (never a success)."""

    code = ErrorCode.SEPARATION_VIOLATION


class PlanningTimeoutError(PlanningError):
    """Planning did not finish within its time budget."""

    code = ErrorCode.TIMEOUT


class ConfigError(PrfiError):
    """A scene, radio profile or parameter file is invalid; ``field`` is the dotted key."""

    code = ErrorCode.INVALID_CONFIG


class InvalidMapError(PrfiError):
    """A voxel map (e.g. a received ChannelMap) is malformed; ``field`` names the bad part."""

    code = ErrorCode.INVALID_MAP
