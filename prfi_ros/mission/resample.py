"""Resample a piecewise-linear trajectory at uniform times (paper Sec. III-D).

The samples are the multiples of the interval inside the trajectory's time span, plus every
waypoint where the motion changes (a turn, a change of speed, the start or end of a wait).
A uniform sample closer than ``min_gap_fraction`` x interval to such a waypoint is dropped:
the kept waypoint already pins the motion there, and very short legs make autopilots switch
waypoints erratically. Consecutive samples are therefore at most
``(1 + 2 min_gap_fraction)`` intervals apart.

>>> t = np.array([0.0, 2.5, 4.0])
>>> xyz = np.array([[0.0, 0, 10], [5, 0, 10], [5, 3, 10]])
>>> ts, ps = resample_trajectory(t, xyz, 1.0)
>>> ts.tolist()
[0.0, 1.0, 2.0, 2.5, 3.0, 4.0]
>>> ps[1].tolist()
[2.0, 0.0, 10.0]
"""

from __future__ import annotations

import numpy as np

from prfi_ros.mission.errors import MissionConfigError

#: Most uniform samples one trajectory may get (8 MB of times). A MAVLink mission holds at
#: most 65 535 items, so a trajectory that needs more is no mission: it is refused here,
#: before memory is spent on it, instead of failing with MemoryError.
MAX_SAMPLES = 1_000_000


def motion_changes(t: np.ndarray, xyz: np.ndarray, speed_tol_mps: float = 0.01) -> np.ndarray:
    """Mask of the waypoints where the velocity changes by more than ``speed_tol_mps``.

    The first and last waypoints always count.
    """
    n = len(t)
    keep = np.ones(n, dtype=bool)
    if n > 2:
        velocity = np.diff(xyz, axis=0) / np.diff(t)[:, None]
        keep[1:-1] = np.linalg.norm(np.diff(velocity, axis=0), axis=1) > speed_tol_mps
    return keep


def resample_trajectory(
    t: np.ndarray,
    xyz: np.ndarray,
    interval_s: float = 1.0,
    *,
    min_gap_fraction: float = 0.25,
    speed_tol_mps: float = 0.01,
) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(times s, positions m)`` sampled every ``interval_s`` plus motion changes.

    ``t`` must increase strictly; the result follows the same straight legs, so the path and
    its timing are unchanged.
    """
    if not np.isfinite(interval_s) or interval_s <= 0:
        raise MissionConfigError("resample_s", f"interval {interval_s} s must be positive")
    if not 0 <= min_gap_fraction < 0.5:
        raise MissionConfigError("min_gap_fraction", f"{min_gap_fraction} must be in [0, 0.5)")
    t = np.asarray(t, dtype=float)
    xyz = np.asarray(xyz, dtype=float)
    if len(t) == 1:
        return t.copy(), xyz.copy()
    kept = t[motion_changes(t, xyz, speed_tol_mps)]
    first = np.ceil(t[0] / interval_s - 1e-9)
    last = np.floor(t[-1] / interval_s + 1e-9)
    if last - first + 1 > MAX_SAMPLES:
        raise MissionConfigError(
            "resample_s",
            f"resampling {t[0]:g}..{t[-1]:g} s every {interval_s:g} s gives "
            f"{last - first + 1:.3g} samples, more than {MAX_SAMPLES}: the trajectory is far "
            "too long for a mission, or the interval far too short",
        )
    grid = np.arange(first, last + 1) * interval_s
    # Distance from each grid time to the nearest kept waypoint.
    idx = np.clip(np.searchsorted(kept, grid), 1, len(kept) - 1)
    gap = np.minimum(np.abs(grid - kept[idx - 1]), np.abs(kept[idx] - grid))
    grid = grid[gap > min_gap_fraction * interval_s]
    times = np.union1d(kept, grid)
    positions = np.stack([np.interp(times, t, xyz[:, k]) for k in range(3)], axis=1)
    return times, positions
