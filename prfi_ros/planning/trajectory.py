"""Trajectories: waypoint timing by eq. (5) and linear interpolation (paper Sec. III-D).

>>> import numpy as np
>>> cps = np.array([[[0, 0, 0], [0, 0, 0]], [[0, 0, 10], [0, 0, 10]], [[5, 0, 10], [0, 10, 10]]])
>>> waypoint_times(cps, v_max_mps=2.5).tolist()
[0.0, 4.0, 8.0]
>>> traj = trajectories_from_configs(cps, 2.5)[1]
>>> traj.position_at(6.0).tolist()
[0.0, 5.0, 10.0]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Trajectory:
    """One UAV's trajectory: ``times`` (N,) s, increasing, and ``positions`` (N,3) m.

    Between waypoints the UAV moves in a straight line at constant speed; before the first
    time it is at the first waypoint and after the last time it hovers at the last one.
    """

    times: np.ndarray
    positions: np.ndarray

    def __post_init__(self) -> None:
        t = np.asarray(self.times, dtype=float).reshape(-1)
        p = np.asarray(self.positions, dtype=float).reshape(-1, 3)
        if t.shape[0] != p.shape[0] or t.shape[0] == 0:
            raise ValueError("a trajectory needs as many times as positions, at least one")
        if np.any(np.diff(t) < 0):
            raise ValueError("trajectory times must not decrease")
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "positions", p)

    @property
    def duration_s(self) -> float:
        """Time (s) of the last waypoint."""
        return float(self.times[-1])

    def position_at(self, t: float | np.ndarray) -> np.ndarray:
        """Position(s) (m) at time(s) ``t`` (s) by linear interpolation: (3,) or (T,3)."""
        tt = np.asarray(t, dtype=float)
        flat = tt.reshape(-1)
        if self.times.shape[0] == 1:
            out = np.repeat(self.positions, flat.size, axis=0)
        else:
            # np.interp needs strictly increasing x for exact results at repeated times
            idx = np.searchsorted(self.times, flat, side="right") - 1
            idx = np.clip(idx, 0, self.times.size - 2)
            t0, t1 = self.times[idx], self.times[idx + 1]
            span = t1 - t0
            with np.errstate(invalid="ignore", divide="ignore"):
                w = np.where(span > 0, (flat - t0) / np.where(span > 0, span, 1.0), 1.0)
            w = np.clip(w, 0.0, 1.0)[:, None]
            out = (1 - w) * self.positions[idx] + w * self.positions[idx + 1]
        return out.reshape((*tt.shape, 3))

    def leg_speeds(self) -> np.ndarray:
        """Speed (m/s) on each leg between consecutive waypoints (0 for zero-length legs)."""
        dist = np.linalg.norm(np.diff(self.positions, axis=0), axis=1)
        dt = np.diff(self.times)
        with np.errstate(invalid="ignore", divide="ignore"):
            v = np.where(dt > 0, dist / np.where(dt > 0, dt, 1.0), np.where(dist > 0, np.inf, 0.0))
        return v

    def truncated(self, t_end: float) -> Trajectory:
        """The same trajectory ending (and hovering) at time ``t_end`` (s)."""
        keep = self.times < t_end
        times = np.append(self.times[keep], t_end)
        positions = np.vstack([self.positions[keep], self.position_at(t_end)[None, :]])
        return Trajectory(times, positions)

    def to_waypoints(self) -> list[dict[str, float]]:
        """Waypoints as ``{"t", "x", "y", "z"}`` dicts (s, m) for JSON."""
        return [
            {"t": float(t), "x": float(p[0]), "y": float(p[1]), "z": float(p[2])}
            for t, p in zip(self.times, self.positions, strict=True)
        ]


def waypoint_times(configs: np.ndarray, v_max_mps: float) -> np.ndarray:
    """Eq. (5): t_n = t_{n−1} + max_k ‖q_k[n] − q_k[n−1]‖ / v_max for (N, K, 3) CPs."""
    q = np.asarray(configs, dtype=float)
    if q.shape[0] < 2:
        return np.zeros(q.shape[0])
    step = np.linalg.norm(np.diff(q, axis=0), axis=2).max(axis=1) / float(v_max_mps)
    return np.concatenate([[0.0], np.cumsum(step)])


def trajectories_from_configs(configs: np.ndarray, v_max_mps: float) -> list[Trajectory]:
    """Per-UAV trajectories through (N, K, 3) configuration points timed by eq. (5)."""
    q = np.asarray(configs, dtype=float)
    if q.shape[0] > 1:  # drop repeated CPs (zero-length steps)
        keep = np.ones(q.shape[0], dtype=bool)
        keep[1:] = np.any(np.abs(np.diff(q, axis=0)) > 0, axis=(1, 2))
        q = q[keep]
    t = waypoint_times(q, v_max_mps)
    return [Trajectory(t, q[:, k, :]) for k in range(q.shape[1])]
