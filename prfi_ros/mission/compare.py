"""Compare the mission sent with the one downloaded back.

Autopilots store items in their own formats, so equality is judged per field: seq and
command exactly; frames up to ``*_INT`` / float twins (and not at all for commands without a
position); latitude and longitude exactly (both sides are degrees x 1e7); altitude within
``alt_tol_m`` (ArduPilot keeps centimetres); params within ``param_tol`` (NaN equals NaN).
ArduPilot's home placeholder (seq 0) is overwritten with the real home and is compared by
command only.

>>> from prfi_ros.mission.items import MissionItem
>>> a = [MissionItem(seq=0, frame=6, command=16, x=473977420, y=85455940, z=20.0)]
>>> b = [MissionItem(seq=0, frame=3, command=16, x=473977420, y=85455940, z=20.004)]
>>> compare_items(a, b, "px4")
[]
>>> [m.field for m in compare_items(a, [MissionItem(seq=0, frame=6, command=16, z=20.0)], "px4")]
['x', 'y']
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from prfi_ros.mission.items import POSITION_COMMANDS, MissionItem, same_frame
from prfi_ros.mission.profiles import AutopilotProfile, get_profile


@dataclass(frozen=True)
class Mismatch:
    """Item ``seq`` differs in ``field``: ``sent`` vs ``received``."""

    seq: int
    field: str
    sent: object
    received: object

    def __str__(self) -> str:
        return f"item {self.seq} {self.field}: sent {self.sent!r}, autopilot has {self.received!r}"


def _close(a: float, b: float, tol: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return abs(a - b) <= tol * max(1.0, abs(a))


def compare_items(
    sent: Sequence[MissionItem],
    received: Sequence[MissionItem],
    autopilot: str | AutopilotProfile,
    *,
    alt_tol_m: float = 0.02,
    param_tol: float = 1e-4,
) -> list[Mismatch]:
    """Every difference that matters between ``sent`` and ``received`` (empty: equal)."""
    profile = get_profile(autopilot)
    out: list[Mismatch] = []
    if len(sent) != len(received):
        out.append(Mismatch(-1, "count", len(sent), len(received)))
    for a, b in zip(sent, received, strict=False):
        if a.seq != b.seq:
            out.append(Mismatch(a.seq, "seq", a.seq, b.seq))
        if a.command != b.command:
            out.append(Mismatch(a.seq, "command", a.command, b.command))
            continue
        if profile.home_placeholder and a.seq == 0:
            continue
        positional = a.command in POSITION_COMMANDS
        if positional and not same_frame(a.frame, b.frame):
            out.append(Mismatch(a.seq, "frame", a.frame, b.frame))
        for name in ("param1", "param2", "param3", "param4"):
            if not _close(getattr(a, name), getattr(b, name), param_tol):
                out.append(Mismatch(a.seq, name, getattr(a, name), getattr(b, name)))
        if positional:
            if a.x != b.x:
                out.append(Mismatch(a.seq, "x", a.x, b.x))
            if a.y != b.y:
                out.append(Mismatch(a.seq, "y", a.y, b.y))
            if not abs(a.z - b.z) <= alt_tol_m:
                out.append(Mismatch(a.seq, "z", a.z, b.z))
    return out
