"""Typed mission errors: each names the field or UAV at fault and says what to do.

They extend :class:`prfi_ros.planning.errors.PrfiError`, so the ``prfi`` command line and the
ROS nodes report them like planning errors (``CODE (field): message``).

>>> err = MissionRejectedError("uav2", "item 3 rejected", result=2, seq=3)
>>> err.code.name, err.result_name, err.seq
('MISSION_REJECTED', 'MAV_MISSION_UNSUPPORTED_FRAME', 3)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from prfi_ros.mission.results import mission_result_name
from prfi_ros.planning.errors import ErrorCode, PrfiError

if TYPE_CHECKING:
    from prfi_ros.mission.compare import Mismatch


class MissionError(PrfiError):
    """Base of the mission library's errors."""


class PlanFileError(MissionError):
    """PLAN.json is missing a key, has a wrong type, or describes a failed plan.

    ``field`` is the JSON path, e.g. ``trajectories[1][4].t``.
    """

    code = ErrorCode.INVALID_ARGUMENT


class PlanNonFiniteError(PlanFileError):
    """A number in PLAN.json is NaN or infinite."""

    code = ErrorCode.NON_FINITE_INPUT


class MissionConfigError(MissionError):
    """An origin, autopilot profile, connection string or mission option is invalid."""

    code = ErrorCode.INVALID_CONFIG


class LinkError(MissionError):
    """The MAVLink connection could not be opened, or no autopilot heartbeat was heard."""

    code = ErrorCode.LINK_FAILED


class MissionTimeoutError(MissionError):
    """The autopilot stopped answering during a transfer (after every retry)."""

    code = ErrorCode.TIMEOUT


class MissionRejectedError(MissionError):
    """The autopilot ended a transfer with an error ``MISSION_ACK``.

    ``result`` is the ``MAV_MISSION_RESULT`` value, ``seq`` the item last sent (or ``None``).
    """

    code = ErrorCode.MISSION_REJECTED

    def __init__(
        self, field: str | None, message: str, *, result: int, seq: int | None = None
    ) -> None:
        super().__init__(field, message)
        self.result = int(result)
        self.seq = seq

    @property
    def result_name(self) -> str:
        """The ``MAV_MISSION_RESULT`` name, e.g. ``MAV_MISSION_UNSUPPORTED_FRAME``."""
        return mission_result_name(self.result)


class MissionProtocolError(MissionError):
    """The peer broke the mission protocol (e.g. asked for one item over and over)."""

    code = ErrorCode.MISSION_PROTOCOL


class MissionVerifyError(MissionError):
    """The mission downloaded back differs from the one sent; ``mismatches`` lists how."""

    code = ErrorCode.MISSION_MISMATCH

    def __init__(self, field: str | None, message: str, mismatches: Sequence[Mismatch]) -> None:
        super().__init__(field, message)
        self.mismatches = tuple(mismatches)


class StartError(MissionError):
    """Arming or ``MAV_CMD_MISSION_START`` was refused or unanswered for some UAV.

    ``started`` lists the UAVs that did start (they are flying: act on them), ``armed`` those
    left armed.
    """

    code = ErrorCode.COMMAND_REJECTED

    def __init__(
        self,
        field: str | None,
        message: str,
        *,
        started: Sequence[int] = (),
        armed: Sequence[int] = (),
    ) -> None:
        super().__init__(field, message)
        self.started = tuple(started)
        self.armed = tuple(armed)
