"""Where a walking UE will be: its velocity from the ``ue/position`` history, the positions
predicted ahead, and the points a destination should serve.

A plan made for the UE's point alone serves it only there; the relays then chase a walking
UE (each replan takes them seconds to serve again). :class:`UeTrack` estimates the walk's
velocity; :func:`stretch_points` gives the positions the UE is predicted to pass in the
next seconds (the PlanRelays ``ue_stretch`` of a replan) and, for a UE standing still,
:func:`ring_points` a ring around it (it may walk off in any direction);
:func:`walk_off_loss_s` says how long a UE walking off the moment a plan first serves it
would be without service while the relays still fly to that ring-serving destination.
Positions m, times s (the caller's clock), speeds m/s.

>>> track = UeTrack(window_s=2.0)
>>> for t in range(4):
...     track.observe(float(t), (95.0, 95.0 - 1.5 * t, 0.0))
>>> track.velocity().tolist(), track.moving
([0.0, -1.5, 0.0], True)
>>> stretch_points(track.position, track.velocity(), horizon_s=4.0, step_m=3.0).tolist()
[[95.0, 87.5, 0.0], [95.0, 84.5, 0.0]]
>>> len(ring_points((50.0, 50.0, 0.0), radius_m=10.0))
8
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence

import numpy as np

from prfi_ros.live.prediction import planned_positions
from prfi_ros.planning.trajectory import Trajectory

#: Below this speed (m/s) the UE counts as standing still.
STILL_MPS = 0.2


class UeTrack:
    """The UE's latest reported positions and the velocity they give (least squares over
    the last ``window_s`` seconds)."""

    def __init__(self, window_s: float = 2.0) -> None:
        self.window_s = float(window_s)
        self._samples: deque[tuple[float, np.ndarray]] = deque()

    def observe(self, t_s: float, position: Sequence[float]) -> None:
        """The UE was at ``position`` (m) at ``t_s``; a repeat of the latest is ignored."""
        p = np.asarray(position, dtype=float).reshape(3)
        if not np.all(np.isfinite(p)):
            return
        if self._samples and np.array_equal(self._samples[-1][1], p):
            return
        self._samples.append((float(t_s), p))
        while self._samples and self._samples[0][0] < t_s - self.window_s:
            self._samples.popleft()

    @property
    def position(self) -> np.ndarray | None:
        """The latest position (m), or None before any."""
        return self._samples[-1][1].copy() if self._samples else None

    def velocity(self) -> np.ndarray:
        """(3,) m/s: the least-squares slope of the window's positions (0 with fewer than two,
        or below :data:`STILL_MPS`)."""
        if len(self._samples) < 2:
            return np.zeros(3)
        t = np.array([s[0] for s in self._samples])
        p = np.stack([s[1] for s in self._samples])
        dt = t - t.mean()
        denom = float(np.dot(dt, dt))
        if denom <= 0:
            return np.zeros(3)
        v = (dt[:, None] * (p - p.mean(axis=0))).sum(axis=0) / denom
        return v if float(np.linalg.norm(v)) >= STILL_MPS else np.zeros(3)

    @property
    def moving(self) -> bool:
        """Whether the UE walks (its speed is at least :data:`STILL_MPS`)."""
        return bool(np.any(self.velocity() != 0))


def stretch_points(
    position: Sequence[float], velocity: Sequence[float], horizon_s: float, step_m: float
) -> np.ndarray:
    """(N, 3) positions (m) the UE is predicted to pass within ``horizon_s`` at ``velocity``,
    about ``step_m`` apart, the last at the horizon (none for a UE standing still)."""
    p = np.asarray(position, dtype=float).reshape(3)
    v = np.asarray(velocity, dtype=float).reshape(3)
    length = float(np.linalg.norm(v)) * max(float(horizon_s), 0.0)
    if length <= 0 or not math.isfinite(length):
        return np.zeros((0, 3))
    n = max(1, math.ceil(length / float(step_m) - 1e-9))
    s = np.linspace(0.0, float(horizon_s), n + 1)[1:]
    return p[None, :] + s[:, None] * v[None, :]


def ring_points(center: Sequence[float], radius_m: float, count: int = 8) -> np.ndarray:
    """(count, 3) points on a horizontal ring of ``radius_m`` (m) around ``center``
    (none for a radius of 0)."""
    c = np.asarray(center, dtype=float).reshape(3)
    if not radius_m > 0:
        return np.zeros((0, 3))
    a = np.linspace(0.0, 2 * math.pi, count, endpoint=False)
    return c[None, :] + float(radius_m) * np.stack([np.cos(a), np.sin(a), np.zeros(count)], axis=1)


def walk_off_loss_s(
    trajectories: Sequence[Trajectory],
    ue: Sequence[float],
    t_c_s: float,
    speed_mps: float,
    radius_m: float,
    rate_at: Callable[[np.ndarray, np.ndarray], float],
    free: Callable[[np.ndarray], np.ndarray],
    required_bps: float,
    step_s: float = 0.2,
    count: int = 8,
) -> float:
    """Seconds (s) without service of a UE that walks off ``ue`` at ``speed_mps`` the moment
    ``t_c_s`` the plan first serves it, in the worst of ``count`` directions.

    Each direction is walked (``step_s`` samples, the plan's positions at each time) while
    the UE is within ``radius_m`` of ``ue`` (the ring the destination serves), the relays
    still fly (up to their trajectories' end) and the points are ``free`` (the walk stops
    at the first the UE cannot stand at); a sample counts as lost when
    ``rate_at(relay positions (K, 3), ue position (3,))`` is below ``required_bps``.
    0 when the plan, once it serves the UE, keeps serving it wherever it walks off.
    """
    if not (math.isfinite(t_c_s) and speed_mps > 0 and radius_m > 0 and trajectories):
        return 0.0
    end = max(float(tr.duration_s) for tr in trajectories)
    span = min(end - t_c_s, radius_m / float(speed_mps))
    if span <= 0:
        return 0.0
    times = t_c_s + np.arange(1, math.floor(span / step_s + 1e-9) + 1) * step_s
    if times.size == 0:
        return 0.0
    configs = [planned_positions(trajectories, float(t)) for t in times]
    centre = np.asarray(ue, dtype=float).reshape(3)
    worst = 0.0
    for d in ring_points(np.zeros(3), 1.0, count):
        points = centre[None, :] + speed_mps * (times - t_c_s)[:, None] * d[None, :]
        ok = np.asarray(free(points), dtype=bool)
        blocked = np.nonzero(~ok)[0]
        n = int(blocked[0]) if blocked.size else points.shape[0]
        lost = sum(rate_at(configs[i], points[i]) < required_bps for i in range(n))
        worst = max(worst, lost * step_s)
    return float(worst)
