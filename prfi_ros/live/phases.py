"""The phases of a live relay mission and the moves allowed between them.

::

    planning -> uploading -> waiting_to_start -> flying <-> serving
                    ^                              |           |
                    +-------- replanning <---------+-----------+

``uploading`` goes straight to ``flying`` after a replan (the relays are in the air and
switch missions), and to ``waiting_to_start`` otherwise. ``serving`` falls back to
``flying`` when the UE rate at the relays' positions drops below the requirement.

>>> m = PhaseMachine()
>>> m.advance(Phase.UPLOADING, t=0.2); m.advance(Phase.WAITING_TO_START, t=0.3)
>>> m.phase.label, [p.label for _, p in m.history]
('waiting_to_start', ['planning', 'uploading', 'waiting_to_start'])
>>> m.advance(Phase.SERVING)
Traceback (most recent call last):
...
prfi_ros.live.phases.PhaseError: INVALID_ARGUMENT (phase): waiting_to_start cannot go to serving
"""

from __future__ import annotations

from enum import IntEnum

from prfi_ros.planning.errors import ErrorCode, PrfiError


class Phase(IntEnum):
    """A mission's phase; the values are RelayMission's ``PHASE_*`` feedback constants."""

    PLANNING = 0
    UPLOADING = 1
    WAITING_TO_START = 2
    FLYING = 3
    SERVING = 4
    REPLANNING = 5

    @property
    def label(self) -> str:
        """The phase's name in feedback: ``waiting_to_start``."""
        return self.name.lower()


#: Where each phase may go next.
TRANSITIONS: dict[Phase, frozenset[Phase]] = {
    Phase.PLANNING: frozenset({Phase.UPLOADING}),
    Phase.UPLOADING: frozenset({Phase.WAITING_TO_START, Phase.FLYING}),
    Phase.WAITING_TO_START: frozenset({Phase.FLYING}),
    Phase.FLYING: frozenset({Phase.SERVING, Phase.REPLANNING}),
    Phase.SERVING: frozenset({Phase.FLYING, Phase.REPLANNING}),
    Phase.REPLANNING: frozenset({Phase.UPLOADING, Phase.FLYING, Phase.SERVING}),
}


class PhaseError(PrfiError):
    """A move between phases the mission does not allow (a bug in the caller)."""

    code = ErrorCode.INVALID_ARGUMENT


class PhaseMachine:
    """The current phase and every phase entered, with its time (s, caller's clock)."""

    def __init__(self, start: Phase = Phase.PLANNING, t: float = 0.0) -> None:
        self.phase = start
        self.history: list[tuple[float, Phase]] = [(t, start)]

    def can(self, target: Phase) -> bool:
        """Whether the mission may go from its phase to ``target`` (staying is allowed)."""
        return target == self.phase or target in TRANSITIONS[self.phase]

    def advance(self, target: Phase, t: float = 0.0) -> None:
        """Enter ``target`` at time ``t``; :class:`PhaseError` if that move is not allowed."""
        if target == self.phase:
            return
        if target not in TRANSITIONS[self.phase]:
            raise PhaseError("phase", f"{self.phase.label} cannot go to {target.label}")
        self.phase = target
        self.history.append((t, target))

    def entered(self, phase: Phase) -> bool:
        """Whether the mission was ever in ``phase``."""
        return any(p == phase for _, p in self.history)
