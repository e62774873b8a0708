"""A UE walking along a street, and how much of the time it was served.

>>> walk = walk_trajectory([[95, 95, 0], [95, 30, 0]], speed_mps=1.5)
>>> round(walk.duration_s, 2), walk.position_at(10.0).tolist()
(43.33, [95.0, 80.0, 0.0])
>>> served_fraction([0.0, 1.0, 2.0, 3.0, 4.0], [0, 5, 5, 1, 5], required=4.0, after_s=1.0)
0.75
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from prfi_ros.planning.errors import InvalidArgumentError
from prfi_ros.planning.trajectory import Trajectory


def walk_trajectory(points: Sequence[Sequence[float]], speed_mps: float) -> Trajectory:
    """The UE at ``speed_mps`` along the polyline ``points`` (N x 3, m), from t = 0 s."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    if p.shape[0] < 1 or not np.all(np.isfinite(p)):
        raise InvalidArgumentError("walk", "give at least one finite X,Y,Z point (m)")
    if not (np.isfinite(speed_mps) and speed_mps > 0):
        raise InvalidArgumentError("walk_speed", f"must be > 0 m/s, got {speed_mps}")
    steps = np.linalg.norm(np.diff(p, axis=0), axis=1)
    times = np.concatenate([[0.0], np.cumsum(steps) / float(speed_mps)])
    return Trajectory(times, p)


def served_fraction(
    times: Sequence[float], rates_bps: Sequence[float], required: float, after_s: float
) -> float:
    """Fraction of the samples at or after ``after_s`` (s) whose rate meets ``required``
    (bit/s); NaN when there is none."""
    t = np.asarray(times, dtype=float)
    r = np.asarray(rates_bps, dtype=float)
    mask = t >= after_s
    if not np.any(mask):
        return float("nan")
    return float(np.mean(r[mask] >= required))
