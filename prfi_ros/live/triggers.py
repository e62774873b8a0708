"""When a live mission replans: the UE moved far enough, the map changed, a relay was lost.

Each check returns the reason as text (for feedback and logs), or ``None``. After a
replan, :meth:`ReplanTriggers.planned` makes the new plan's UE and map the reference.

>>> tr = ReplanTriggers(replan_distance_m=5.0, ue=(10.0, 0.0, 0.0), map_revision=1)
>>> tr.ue_moved((13.0, 0.0, 0.0)) is None, tr.ue_moved((16.0, 0.0, 0.0))
(True, 'the UE moved 6.0 m (replan_distance_m 5 m)')
>>> tr.map_changed(1) is None, tr.map_changed(2)
(True, 'channel map revision 2 (the plan used 1)')
>>> tr.relay_lost(2), tr.relay_lost(2) is None
('UAV 2 lost', True)
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from prfi_ros.planning.errors import InvalidArgumentError


class ReplanTriggers:
    """The references a plan was made for, and the checks against them."""

    def __init__(
        self, replan_distance_m: float, ue: Sequence[float], map_revision: int = 0
    ) -> None:
        if not (math.isfinite(replan_distance_m) and replan_distance_m > 0):
            raise InvalidArgumentError(
                "replan_distance_m", f"must be a positive distance in m, got {replan_distance_m}"
            )
        self.replan_distance_m = float(replan_distance_m)
        self.ue = np.asarray(ue, dtype=float).reshape(3)
        self.map_revision = int(map_revision)
        self.lost: set[int] = set()

    def planned(self, ue: Sequence[float], map_revision: int) -> None:
        """A new plan was made for ``ue`` (m) on ``map_revision``: compare with them now."""
        self.ue = np.asarray(ue, dtype=float).reshape(3)
        self.map_revision = int(map_revision)

    def ue_moved(self, ue: Sequence[float]) -> str | None:
        """The reason to replan if ``ue`` (m) is more than replan_distance_m from the plan's."""
        p = np.asarray(ue, dtype=float).reshape(3)
        if not np.all(np.isfinite(p)):
            return None
        d = float(np.linalg.norm(p - self.ue))
        if d <= self.replan_distance_m:
            return None
        return f"the UE moved {d:.1f} m (replan_distance_m {self.replan_distance_m:g} m)"

    def map_changed(self, revision: int) -> str | None:
        """The reason to replan if the channel map is newer than the plan's."""
        if self.map_revision and int(revision) > self.map_revision:
            return f"channel map revision {int(revision)} (the plan used {self.map_revision})"
        return None

    def relay_lost(self, uav: int) -> str | None:
        """The reason to replan the first time relay ``uav`` is reported lost."""
        if uav in self.lost:
            return None
        self.lost.add(uav)
        return f"UAV {uav} lost"
