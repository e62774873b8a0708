"""Minimum separation between relays, exact in continuous time (m, s).

Every pair of relays must stay at least ``min_separation_m`` apart at every time. Between
two breakpoints each UAV of a piecewise-linear trajectory moves in a straight line at
constant speed, so the difference of two UAVs' positions is linear in time there and the
closest approach on that interval is the minimum of a quadratic: found in closed form,
not by sampling.

Relays already in the air closer than ``min_separation_m`` (a replan from where they fly,
``start_config``) are not refused: such a pair must never come closer than it starts
(:func:`start_separation` gives each pair's distance to keep, a (K, K) matrix then), and
every roadmap configuration the planner samples, hence the destination, keeps the full
``min_separation_m``: the pair separates on its way. The functions below take either one
distance for every pair or that matrix.

>>> import numpy as np
>>> a = np.array([[[0.0, 0, 10], [10.0, 2, 10]]])  # UAV-1 flies east, UAV-2 west, ...
>>> b = np.array([[[10.0, 0, 10], [0.0, 2, 10]]])  # ... passing 2 m apart half-way
>>> float(edge_min_distance(a, b)[0]), float(config_min_distance(a)[0]) > 10
(2.0, True)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: Slack (m) when comparing a distance with the required separation (round-off only).
SEPARATION_TOLERANCE_M = 1e-6


def _pairs(k: int) -> tuple[np.ndarray, np.ndarray]:
    """Index arrays (i, j), i < j, of the K(K−1)/2 pairs of K UAVs."""
    return np.triu_indices(k, k=1)


def config_min_distance(q: np.ndarray) -> np.ndarray:
    """(M,) smallest distance (m) between two UAVs of each (M, K, 3) configuration (inf: K < 2)."""
    q = np.asarray(q, dtype=float)
    i, j = _pairs(q.shape[1])
    if i.size == 0:
        return np.full(q.shape[0], np.inf)
    return np.linalg.norm(q[:, i] - q[:, j], axis=2).min(axis=1)


#: What every pair of UAVs must keep (m): one distance, or a (K, K) matrix of pair distances.
Separation = float | np.ndarray


def start_separation(starts: np.ndarray, min_separation_m: float) -> Separation:
    """The distance (m) each pair of relays starting at the (K, 3) ``starts`` must keep.

    ``min_separation_m`` for every pair that starts at least that far apart (then the
    float itself: every plan from the ground, and the paper's 0); a pair that starts
    closer (relays in the air where they are) keeps its start distance instead, as a
    symmetric (K, K) matrix.

    >>> start_separation(np.array([[0.0, 0, 9], [6, 0, 9]]), 5.0)
    5.0
    >>> start_separation(np.array([[0.0, 0, 9], [4.5, 0, 9], [20, 0, 9]]), 5.0)[0].tolist()
    [0.0, 4.5, 5.0]
    """
    starts = np.asarray(starts, dtype=float)
    k = starts.shape[0]
    if min_separation_m <= 0 or k < 2:
        return float(min_separation_m)
    d0 = np.linalg.norm(starts[:, None, :] - starts[None, :, :], axis=2)
    if np.all(d0[_pairs(k)] >= min_separation_m - SEPARATION_TOLERANCE_M):
        return float(min_separation_m)
    out = np.minimum(d0, float(min_separation_m))
    np.fill_diagonal(out, 0.0)
    return out


def sub_separation(separation: Separation, first: int) -> Separation:
    """The separation of UAV-(first+1) … UAV-K only (0-based ``first``): a part of the chain."""
    return separation if np.ndim(separation) == 0 else np.asarray(separation)[first:, first:]


def pair_separation(separation: Separation, i: int, j: int) -> float:
    """The distance (m) UAVs ``i`` and ``j`` (0-based) must keep."""
    return float(separation) if np.ndim(separation) == 0 else float(separation[i, j])


def _pair_thresholds(separation: Separation, k: int) -> np.ndarray:
    """(P,) distance each of the K(K−1)/2 pairs (:func:`_pairs` order) must keep, m."""
    i, j = _pairs(k)
    return np.asarray(separation, dtype=float)[i, j]


def _closest_on_edges(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per pair: closest distance (m) and the fraction s ∈ [0, 1] of the edge where it is.

    ``a``, ``b``: (E, K, 3) end configurations of straight Q-space edges, every UAV moving
    from ``a`` to ``b`` over the same interval. Returns two (E, P) arrays.
    """
    i, j = _pairs(a.shape[1])
    d0 = a[:, i] - a[:, j]  # (E, P, 3) separation vector at s = 0
    dv = (b[:, i] - b[:, j]) - d0  # its change over the edge
    vv = np.einsum("epc,epc->ep", dv, dv)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(vv > 0, -np.einsum("epc,epc->ep", d0, dv) / np.where(vv > 0, vv, 1.0), 0.0)
    s = np.clip(s, 0.0, 1.0)
    dist = np.linalg.norm(d0 + s[..., None] * dv, axis=2)
    return dist, s


def edge_min_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(E,) closest approach (m) of any two UAVs along straight Q-space edges ``a`` → ``b``.

    ``a``, ``b``: (E, K, 3); all UAVs start and arrive together (eq. 5 timing), so each
    pair's separation is linear in the edge fraction and its minimum is exact. inf: K < 2.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.shape[1] < 2:
        return np.full(a.shape[0], np.inf)
    dist, _ = _closest_on_edges(a, b)
    return dist.min(axis=1)


def configs_separated(q: np.ndarray, min_separation_m: Separation) -> np.ndarray:
    """(M,) whether every pair of UAVs of each (M, K, 3) configuration is far enough apart
    (``min_separation_m``: one distance, m, or a (K, K) matrix, :func:`start_separation`)."""
    if np.ndim(min_separation_m) == 0:
        if min_separation_m <= 0:
            return np.ones(np.asarray(q).shape[0], dtype=bool)
        return config_min_distance(q) >= min_separation_m - SEPARATION_TOLERANCE_M
    q = np.asarray(q, dtype=float)
    i, j = _pairs(q.shape[1])
    dist = np.linalg.norm(q[:, i] - q[:, j], axis=2)
    thr = _pair_thresholds(min_separation_m, q.shape[1])
    return np.all(dist >= thr - SEPARATION_TOLERANCE_M, axis=1)


def edges_separated(a: np.ndarray, b: np.ndarray, min_separation_m: Separation) -> np.ndarray:
    """(E,) whether every pair keeps ``min_separation_m`` (m; or a (K, K) matrix of pair
    distances) throughout each edge a → b."""
    if np.ndim(min_separation_m) == 0:
        if min_separation_m <= 0:
            return np.ones(np.asarray(a).shape[0], dtype=bool)
        return edge_min_distance(a, b) >= min_separation_m - SEPARATION_TOLERANCE_M
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    dist, _ = _closest_on_edges(a, b)
    thr = _pair_thresholds(min_separation_m, a.shape[1])
    return np.all(dist >= thr - SEPARATION_TOLERANCE_M, axis=1)


def points_separated_from(
    points: np.ndarray, others: np.ndarray, min_separation_m: float
) -> np.ndarray:
    """(N, M) whether point n of (N, 3) ``points`` is far enough from point m of ``others``."""
    if min_separation_m <= 0:
        return np.ones((np.asarray(points).shape[0], np.asarray(others).shape[0]), dtype=bool)
    d = np.linalg.norm(np.asarray(points)[:, None, :] - np.asarray(others)[None, :, :], axis=2)
    return d >= min_separation_m - SEPARATION_TOLERANCE_M


@dataclass(frozen=True)
class ClosestApproach:
    """The closest two UAVs come: ``distance_m`` at ``time_s``, UAVs ``uavs`` (0-based)."""

    distance_m: float
    time_s: float
    uavs: tuple[int, int]

    def keeps(self, min_separation_m: Separation) -> bool:
        """Whether these UAVs never come closer than ``min_separation_m`` (m, or the pair's
        entry of a (K, K) matrix)."""
        need = pair_separation(min_separation_m, *self.uavs)
        return self.distance_m >= need - SEPARATION_TOLERANCE_M

    def describe(self, min_separation_m: Separation) -> str:
        """What breaks the separation, in words."""
        i, j = self.uavs
        need = pair_separation(min_separation_m, i, j)
        if np.ndim(min_separation_m) == 0 or need >= float(np.max(min_separation_m)):
            below = f"min_separation_m = {need:g} m"
        else:
            below = f"the {need:.3g} m they started apart (closer than min_separation_m)"
        return (
            f"UAV-{i + 1} and UAV-{j + 1} come {self.distance_m:.3g} m apart at "
            f"t = {self.time_s:.2f} s, below {below}"
        )


def _breakpoints(trajectories: Sequence) -> np.ndarray:
    """Every waypoint time (s) of every trajectory, sorted and distinct."""
    return np.unique(np.concatenate([np.asarray(tr.times, dtype=float) for tr in trajectories]))


def closest_approach(
    trajectories: Sequence, separation: Separation | None = None
) -> ClosestApproach:
    """Exact closest approach of any two of the timed piecewise-linear ``trajectories``.

    ``trajectories`` are :class:`~prfi_ros.planning.trajectory.Trajectory` objects (or
    anything with ``times`` and ``position_at``). On each interval between consecutive
    breakpoints of *all* trajectories every UAV moves linearly (hovering before its first
    and after its last waypoint), so the minimum over the interval is exact
    (:func:`edge_min_distance`); after the last breakpoint nothing moves. With fewer than
    two UAVs the distance is inf. With a (K, K) ``separation`` matrix: the approach of
    the pair that comes least far above (or most below) the distance it must keep.
    """
    k = len(trajectories)
    if k < 2:
        return ClosestApproach(float("inf"), 0.0, (0, 0))
    t = _breakpoints(trajectories)
    pos = np.stack([tr.position_at(t) for tr in trajectories], axis=1)  # (T, K, 3)
    if t.size == 1:
        a = b = pos
        times0 = times1 = t
    else:
        a, b = pos[:-1], pos[1:]
        times0, times1 = t[:-1], t[1:]
    dist, s = _closest_on_edges(a, b)  # (E, P)
    margin = dist
    if separation is not None and np.ndim(separation) != 0:
        margin = dist - _pair_thresholds(separation, k)[None, :]
    e, p = np.unravel_index(int(np.argmin(margin)), dist.shape)
    i, j = _pairs(k)
    time = float(times0[e] + s[e, p] * (times1[e] - times0[e]))
    return ClosestApproach(float(dist[e, p]), time, (int(i[p]), int(j[p])))
