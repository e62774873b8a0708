"""Axis-aligned boxes and the vectorised slab routine that intersects segments with them.

One routine, :func:`segment_box_chords`, serves every geometric question of the library:
line of sight (a chord of zero length through every obstacle), the exact line integral of a
piecewise-constant absorption field (chord lengths times dB/m) and collision checks of flight
segments. Boxes are treated as open sets: a segment that only touches a face, an edge or a
corner has a chord of length 0.

>>> import numpy as np
>>> lo, hi = np.array([[10.0, 10.0, 0.0]]), np.array([[20.0, 20.0, 40.0]])
>>> p = np.array([[0.0, 15.0, 5.0]]); q = np.array([[30.0, 15.0, 5.0]])
>>> segment_box_chords(p, q, lo, hi)
array([[10.]])
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prfi_ros.planning.errors import ConfigError

#: Pairs are processed in chunks of this many segments to bound temporary memory.
CHUNK_SEGMENTS = 32768

#: Chords shorter than this (metres) count as touching, not crossing.
CHORD_TOLERANCE_M = 1e-9


@dataclass(frozen=True)
class Box:
    """An axis-aligned box ``[lo, hi]`` in metres, with a name and an absorption in dB/m."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    name: str = ""
    absorption_db_per_m: float = 0.0

    def __post_init__(self) -> None:
        lo = tuple(float(v) for v in self.lo)
        hi = tuple(float(v) for v in self.hi)
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)
        field = self.name or "box"
        if len(lo) != 3 or len(hi) != 3:
            raise ConfigError(field, "a box needs 3 coordinates in 'min' and in 'max'")
        if not all(np.isfinite(lo + hi)):
            raise ConfigError(field, f"box corners must be finite, got {lo} .. {hi}")
        if not all(a < b for a, b in zip(lo, hi, strict=True)):
            raise ConfigError(field, f"box 'min' {lo} must be below 'max' {hi} on every axis")
        if not np.isfinite(self.absorption_db_per_m) or self.absorption_db_per_m < 0:
            raise ConfigError(
                field, f"absorption must be finite and >= 0 dB/m, got {self.absorption_db_per_m}"
            )

    @property
    def size(self) -> tuple[float, float, float]:
        """Edge lengths (m) along x, y and z."""
        return tuple(b - a for a, b in zip(self.lo, self.hi, strict=True))  # type: ignore[return-value]

    def contains(self, points: np.ndarray, closed: bool = False) -> np.ndarray:
        """Whether each of the (N,3) ``points`` lies inside the box (open unless ``closed``)."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        lo, hi = np.asarray(self.lo), np.asarray(self.hi)
        if closed:
            return np.all((pts >= lo) & (pts <= hi), axis=1)
        return np.all((pts > lo) & (pts < hi), axis=1)


def boxes_to_arrays(boxes: tuple[Box, ...] | list[Box]) -> tuple[np.ndarray, np.ndarray]:
    """Stack the corners of ``boxes`` into two (M,3) arrays ``lo`` and ``hi``."""
    if not boxes:
        return np.zeros((0, 3)), np.zeros((0, 3))
    lo = np.array([b.lo for b in boxes], dtype=float)
    hi = np.array([b.hi for b in boxes], dtype=float)
    return lo, hi


def _chords_chunk(p: np.ndarray, q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    d = q - p  # (N,3)
    length = np.linalg.norm(d, axis=1)  # (N,)
    t_enter = np.zeros((p.shape[0], lo.shape[0]))
    t_exit = np.ones((p.shape[0], lo.shape[0]))
    with np.errstate(divide="ignore", invalid="ignore"):
        for axis in range(3):
            da = d[:, axis : axis + 1]  # (N,1)
            pa = p[:, axis : axis + 1]
            parallel = da == 0.0
            inv = np.where(parallel, 0.0, 1.0 / np.where(parallel, 1.0, da))
            t1 = (lo[None, :, axis] - pa) * inv
            t2 = (hi[None, :, axis] - pa) * inv
            tmin = np.minimum(t1, t2)
            tmax = np.maximum(t1, t2)
            # A segment parallel to this axis' slab is inside it (for every t) iff strictly
            # between the two planes, and outside (for every t) otherwise.
            inside = (pa > lo[None, :, axis]) & (pa < hi[None, :, axis])
            par = np.broadcast_to(parallel, tmin.shape)
            tmin = np.where(par, np.where(inside, -np.inf, np.inf), tmin)
            tmax = np.where(par, np.where(inside, np.inf, -np.inf), tmax)
            np.maximum(t_enter, tmin, out=t_enter)
            np.minimum(t_exit, tmax, out=t_exit)
    chord = np.clip(t_exit - t_enter, 0.0, None) * length[:, None]
    chord[chord < CHORD_TOLERANCE_M] = 0.0
    return chord


def _chord_one_box(p: np.ndarray, d: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Chord length (m) of segments p + t·d, t ∈ [0, 1], inside one open box (1-D result)."""
    return _chord_pairs(p, d, np.broadcast_to(lo, p.shape), np.broadcast_to(hi, p.shape))


#: Most (segment, box) pairs :func:`segments_blocked` tests at once (else box by box).
PAIRWISE_MAX = 4096


def _chord_pairs(p: np.ndarray, d: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """:func:`_chord_one_box` for pairs: segment i (p + t·d) in box i, all (P, 3) arrays;
    the same operations per pair, so the same chords (m)."""
    t_enter = np.zeros(p.shape[0])
    t_exit = np.ones(p.shape[0])
    with np.errstate(divide="ignore", invalid="ignore"):
        for axis in range(3):
            da, pa = d[:, axis], p[:, axis]
            lo_a, hi_a = lo[:, axis], hi[:, axis]
            parallel = da == 0.0
            inv = 1.0 / np.where(parallel, 1.0, da)
            t1 = (lo_a - pa) * inv
            t2 = (hi_a - pa) * inv
            tmin = np.where(parallel, -np.inf, np.minimum(t1, t2))
            tmax = np.where(parallel, np.inf, np.maximum(t1, t2))
            outside = parallel & ~((pa > lo_a) & (pa < hi_a))
            tmax[outside] = -np.inf
            np.maximum(t_enter, tmin, out=t_enter)
            np.minimum(t_exit, tmax, out=t_exit)
    chord = np.clip(t_exit - t_enter, 0.0, None) * np.linalg.norm(d, axis=1)
    chord[chord < CHORD_TOLERANCE_M] = 0.0
    return chord


def _aabb_candidates(
    seg_lo: np.ndarray, seg_hi: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> np.ndarray:
    """Indices of segments whose bounding box meets the open box (lo, hi)."""
    m = (seg_lo[:, 0] < hi[0]) & (seg_hi[:, 0] > lo[0])
    m &= (seg_lo[:, 1] < hi[1]) & (seg_hi[:, 1] > lo[1])
    m &= (seg_lo[:, 2] < hi[2]) & (seg_hi[:, 2] > lo[2])
    return np.nonzero(m)[0]


def segment_box_chords(p: np.ndarray, q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Length (m) of each segment ``p[i]``–``q[i]`` inside each open box ``(lo[j], hi[j])``.

    ``p`` and ``q`` are (N,3) arrays (a (3,) array broadcasts), ``lo`` and ``hi`` (M,3).
    Returns an (N, M) array. Exact up to floating point: the slab method clips the
    segment's parameter interval against the three pairs of planes of each box.
    """
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    p, q = np.broadcast_arrays(np.atleast_2d(p), np.atleast_2d(q))
    lo = np.asarray(lo, dtype=float).reshape(-1, 3)
    hi = np.asarray(hi, dtype=float).reshape(-1, 3)
    n, m = p.shape[0], lo.shape[0]
    if m == 0 or n == 0:
        return np.zeros((n, m))
    out = np.empty((n, m))
    step = max(1, CHUNK_SEGMENTS * 16 // max(m, 16))
    for start in range(0, n, step):
        stop = min(n, start + step)
        out[start:stop] = _chords_chunk(p[start:stop], q[start:stop], lo, hi)
    return out


def segment_line_integral(
    p: np.ndarray, q: np.ndarray, lo: np.ndarray, hi: np.ndarray, values: np.ndarray
) -> np.ndarray:
    """Line integral (value·m) of a field equal to ``values[j]`` inside disjoint box j, else 0.

    Returns an (N,) array for (N,3) segment endpoints. Each box is tested only against the
    segments whose bounding box meets it.
    """
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    p, q = np.broadcast_arrays(np.atleast_2d(p), np.atleast_2d(q))
    values = np.asarray(values, dtype=float).reshape(-1)
    lo = np.asarray(lo, dtype=float).reshape(-1, 3)
    hi = np.asarray(hi, dtype=float).reshape(-1, 3)
    out = np.zeros(p.shape[0])
    if lo.shape[0] == 0 or p.shape[0] == 0:
        return out
    d = q - p
    seg_lo, seg_hi = np.minimum(p, q), np.maximum(p, q)
    for j in range(lo.shape[0]):
        idx = _aabb_candidates(seg_lo, seg_hi, lo[j], hi[j])
        if idx.size:
            out[idx] += values[j] * _chord_one_box(p[idx], d[idx], lo[j], hi[j])
    return out


def segments_blocked(p: np.ndarray, q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Whether each segment ``p[i]``–``q[i]`` crosses the interior of any of the boxes."""
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    p, q = np.broadcast_arrays(np.atleast_2d(p), np.atleast_2d(q))
    lo = np.asarray(lo, dtype=float).reshape(-1, 3)
    hi = np.asarray(hi, dtype=float).reshape(-1, 3)
    out = np.zeros(p.shape[0], dtype=bool)
    if lo.shape[0] == 0 or p.shape[0] == 0:
        return out
    d = q - p
    seg_lo, seg_hi = np.minimum(p, q), np.maximum(p, q)
    if p.shape[0] * lo.shape[0] <= PAIRWISE_MAX:
        # few segments (an edge check): every (segment, box) candidate pair at once
        near = np.all((seg_lo[:, None, :] < hi[None]) & (seg_hi[:, None, :] > lo[None]), axis=2)
        si, bj = np.nonzero(near)
        if si.size:
            hit = _chord_pairs(p[si], d[si], lo[bj], hi[bj]) > 0
            out[si[hit]] = True
        return out
    for j in range(lo.shape[0]):
        idx = _aabb_candidates(seg_lo, seg_hi, lo[j], hi[j])
        idx = idx[~out[idx]]
        if idx.size:
            out[idx[_chord_one_box(p[idx], d[idx], lo[j], hi[j]) > 0]] = True
    return out


def points_in_boxes(points: np.ndarray, lo: np.ndarray, hi: np.ndarray, closed: bool) -> np.ndarray:
    """(N, M) membership of (N,3) ``points`` in boxes ``(lo, hi)``, open unless ``closed``."""
    pts = np.atleast_2d(np.asarray(points, dtype=float))[:, None, :]
    lo = np.asarray(lo, dtype=float).reshape(1, -1, 3)
    hi = np.asarray(hi, dtype=float).reshape(1, -1, 3)
    if closed:
        return np.all((pts >= lo) & (pts <= hi), axis=2)
    return np.all((pts > lo) & (pts < hi), axis=2)
