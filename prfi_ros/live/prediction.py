"""What the relays deliver where they are: the UE rate at their current positions and the
connection time achieved so far.

Positions come from telemetry when the relays report them, else from the plan
(:func:`planned_positions`, the trajectory at the time since the start). Rates are
eqs. (1)-(2) on the evaluation channel (tomographic by default, as the planner reports T_c).

>>> import numpy as np
>>> clock = ConnectionClock(rate_bps=100e6)
>>> clock.observe(1.0, 50e6), clock.observe(2.5, 120e6), clock.observe(3.0, 130e6)
(False, True, False)
>>> clock.connection_time_s, clock.served
(2.5, True)
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from prfi_ros.planning.channels import make_channel
from prfi_ros.planning.radio import RadioProfile
from prfi_ros.planning.rates import relay_rates
from prfi_ros.planning.scene import Scene
from prfi_ros.planning.trajectory import Trajectory


class RatePredictor:
    """UE rate (bit/s) of a relay chain at given positions, on one scene and channel."""

    def __init__(self, scene: Scene, radio: RadioProfile, channel: str = "tomographic") -> None:
        self.scene = scene
        self.channel = make_channel(channel, scene, radio)

    def ue_rate(
        self, bs: Sequence[float], relays: np.ndarray, ue: Sequence[float], r_cc_bps: float
    ) -> float:
        """r_UE (bit/s) with the K relays at ``relays`` (K, 3) m, BS and UE at ``bs``, ``ue``."""
        q = np.asarray(relays, dtype=float).reshape(1, -1, 3)
        if q.shape[1] == 0 or not np.all(np.isfinite(q)):
            return 0.0
        _, r_ue = relay_rates(
            self.channel, np.asarray(bs, float), q, np.asarray(ue, float), float(r_cc_bps)
        )
        return float(r_ue[0])

    def free_points(self, points: np.ndarray) -> np.ndarray:
        """Whether each of the (N, 3) points (m) may hold the UE: finite, not below the
        ground, outside every building (the planner's checks of ``ue``)."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        ok = np.all(np.isfinite(p), axis=1)
        ok &= p[:, 2] >= self.scene.region_lo[2] - 1e-9
        if np.any(ok):
            ok[ok] = np.asarray(self.scene.obstacle_index(p[ok])) < 0
        return ok


def planned_positions(trajectories: Sequence[Trajectory], t_s: float) -> np.ndarray:
    """(K, 3) positions (m) of the plan's relays ``t_s`` seconds after the start."""
    if not trajectories:
        return np.zeros((0, 3))
    return np.stack([np.asarray(tr.position_at(float(t_s))).reshape(3) for tr in trajectories])


class ConnectionClock:
    """The achieved connection time: when the UE rate first reached ``rate_bps`` (s)."""

    def __init__(self, rate_bps: float) -> None:
        self.rate_bps = float(rate_bps)
        self.connection_time_s = math.inf
        #: Whether the latest observation met the rate.
        self.served = False

    def observe(self, t_s: float, ue_rate_bps: float) -> bool:
        """Record the rate at ``t_s`` s after the start; True the first time it is met."""
        self.served = ue_rate_bps >= self.rate_bps
        if self.served and not math.isfinite(self.connection_time_s):
            self.connection_time_s = float(t_s)
            return True
        return False
