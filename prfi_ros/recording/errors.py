"""The recording layer's error: a message type or setting it cannot write."""

from __future__ import annotations

from prfi_ros.planning.errors import ErrorCode, PrfiError


class RecordingError(PrfiError):
    """A message type whose definition cannot be found or named, or a bad QoS setting."""

    code = ErrorCode.INVALID_ARGUMENT
