"""The path a relay really flies after the synchronised start: the plan above a safe height.

A PRFI plan starts every relay on the ground at its take-off point. Real vehicles first take
off to a safe height (``takeoff_alt_m`` above the take-off ground, at least 5 m by default)
and hold there until every relay is ready; the plan's clock starts when all are released
together. From then on each relay flies the plan with its height raised to the safe height
wherever the plan is lower: the same horizontal motion at the same times, never skimming
the ground. Times are the plan's; the path gets an extra breakpoint wherever the plan
crosses the safe height, so it stays piecewise linear.

>>> import numpy as np
>>> t, xyz = floor_path(np.array([0.0, 10.0]), np.array([[0.0, 0, 0], [0, 10, 10]]), 5.0)
>>> t.tolist(), xyz[:, 2].tolist()
([0.0, 5.0, 10.0], [5.0, 5.0, 10.0])
"""

from __future__ import annotations

import numpy as np

from prfi_ros.mission.errors import MissionConfigError
from prfi_ros.mission.plan_file import Trajectory, trajectory_from_arrays

#: Default safe take-off height (m above the take-off ground).
DEFAULT_TAKEOFF_ALT_M = 5.0


def floor_path(t: np.ndarray, xyz: np.ndarray, floor_z: float) -> tuple[np.ndarray, np.ndarray]:
    """``(times s, positions m)`` of the path ``(t, xyz)`` with ``z`` raised to ``floor_z``.

    A breakpoint is added where a leg crosses ``floor_z``, so interpolating the result gives
    exactly ``max(z, floor_z)`` at every time.
    """
    t = np.asarray(t, dtype=float)
    xyz = np.asarray(xyz, dtype=float)
    times, points = [t[0]], [xyz[0]]
    for i in range(1, len(t)):
        za, zb = xyz[i - 1, 2] - floor_z, xyz[i, 2] - floor_z
        if za * zb < 0:  # the leg crosses the floor strictly inside
            s = za / (za - zb)
            times.append(t[i - 1] + s * (t[i] - t[i - 1]))
            points.append(xyz[i - 1] + s * (xyz[i] - xyz[i - 1]))
        times.append(t[i])
        points.append(xyz[i])
    out = np.array(points)
    out[:, 2] = np.maximum(out[:, 2], floor_z)
    return np.array(times), out


def flight_path(
    trajectory: Trajectory, takeoff_alt_m: float = DEFAULT_TAKEOFF_ALT_M, ground_z_m: float = 0.0
) -> Trajectory:
    """The trajectory flown after the synchronised start (plan time 0 = the release).

    ``takeoff_alt_m`` is the safe height above the take-off ground (scene height
    ``ground_z_m``); the relay holds at its take-off point that high before the release.
    """
    if not (np.isfinite(takeoff_alt_m) and takeoff_alt_m >= 0):
        raise MissionConfigError("takeoff_alt_m", f"{takeoff_alt_m!r} must be a height >= 0 m")
    t, xyz = floor_path(trajectory.t, trajectory.xyz, ground_z_m + takeoff_alt_m)
    return trajectory_from_arrays(trajectory.uav, t, xyz)


def fastest_mps(path: Trajectory) -> float:
    """The fastest 3-D speed along ``path`` (m/s; 0 for a path that never moves)."""
    dt = np.diff(path.t)
    steps = np.linalg.norm(np.diff(path.xyz, axis=0), axis=1)
    moving = dt > 1e-9
    return float(np.max(steps[moving] / dt[moving])) if moving.any() else 0.0


def velocity_at(path: Trajectory, times: np.ndarray | float) -> np.ndarray:
    """Planned velocity (m/s, ENU) at ``times`` (s): the leg's, zero before and after."""
    times = np.atleast_1d(np.asarray(times, dtype=float))
    out = np.zeros((len(times), 3))
    if len(path.t) < 2:
        return out
    legs = np.diff(path.xyz, axis=0) / np.diff(path.t)[:, None]
    idx = np.searchsorted(path.t, times, side="right") - 1
    inside = (idx >= 0) & (idx < len(legs))
    out[inside] = legs[idx[inside]]
    return out
