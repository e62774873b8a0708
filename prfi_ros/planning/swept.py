"""Continuous line-of-sight checks for a link whose two ends move in straight lines.

When two UAVs fly straight from one configuration to the next, the link between them
sweeps the surface {(1 − t)·p(s) + t·q(s)} with p(s), q(s) linear in s ∈ [0, 1]. Over any
piece [s_a, s_b] this surface lies inside the convex hull of its four corner points, so if
that hull misses every obstacle interior (a separating-axis test), line of sight holds on
the whole piece. :func:`swept_links_clear` bisects the pieces whose hull touches an
obstacle, proves failure as soon as an actual link at a piece boundary is blocked, and
gives up (conservatively: not clear) at a maximum depth. The answer is therefore sound:
"clear" is never wrong; "not clear" may be, only for links that graze an obstacle.

:func:`swept_clear` works on anything that answers the two questions (hull test and
segment test): a scene's :class:`~prfi_ros.planning.solid_set.SolidSet` (boxes and convex
pieces of polygon prisms); :func:`swept_links_clear` is the same on bare boxes.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from prfi_ros.planning.geometry import segments_blocked

_PAIRS = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
_UNIT = np.eye(3)


def hulls_hit_boxes(corners: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Whether the convex hull of each (4,3) corner set meets the interior of any box.

    ``corners`` is (n, 4, 3); degenerate hulls (triangles, segments, points) are fine.
    """
    n = corners.shape[0]
    out = np.zeros(n, dtype=bool)
    if n == 0 or lo.shape[0] == 0:
        return out
    cmin = corners.min(axis=1)
    cmax = corners.max(axis=1)
    overlap = np.all((cmin[:, None, :] < hi[None]) & (cmax[:, None, :] > lo[None]), axis=2)
    pi, bj = np.nonzero(overlap)
    if pi.size == 0:
        return out
    c = corners[pi]  # (P, 4, 3)
    edges = np.stack([c[:, j] - c[:, i] for i, j in _PAIRS], axis=1)  # (P, 6, 3)
    ia, ib = np.triu_indices(6, k=1)
    faces = np.cross(edges[:, ia], edges[:, ib])  # (P, 15, 3)
    mixed = np.cross(edges[:, :, None, :], _UNIT[None, None, :, :]).reshape(-1, 18, 3)
    axes = np.concatenate([faces, mixed], axis=1)  # (P, 33, 3)
    scale = np.max(np.abs(c - c[:, :1]), axis=(1, 2)) + 1.0
    usable = np.linalg.norm(axes, axis=2) > 1e-12 * scale[:, None] ** 2
    proj = np.einsum("pkd,pad->pka", axes, c)  # (P, 33, 4)
    hmin, hmax = proj.min(axis=2), proj.max(axis=2)
    center = 0.5 * (lo[bj] + hi[bj])  # (P, 3)
    half = 0.5 * (hi[bj] - lo[bj])
    bc = np.einsum("pkd,pd->pk", axes, center)
    br = np.einsum("pkd,pd->pk", np.abs(axes), half)
    separated = usable & ((hmax <= bc - br) | (hmin >= bc + br))
    hit_pair = ~separated.any(axis=1)
    out[np.unique(pi[hit_pair])] = True
    return out


class Blockers(Protocol):
    """Solids a link must not cross: a hull test and a segment test."""

    @property
    def empty(self) -> bool:
        """True when there is nothing to block."""
        ...

    def hulls_hit(self, corners: np.ndarray) -> np.ndarray:
        """Whether the convex hull of each (4,3) corner set meets a solid's interior."""
        ...

    def blocked(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Whether each segment p[i]–q[i] crosses a solid's interior."""
        ...


class _Boxes:
    def __init__(self, lo: np.ndarray, hi: np.ndarray) -> None:
        self.lo, self.hi = lo, hi
        self.empty = lo.shape[0] == 0

    def hulls_hit(self, corners: np.ndarray) -> np.ndarray:
        return hulls_hit_boxes(corners, self.lo, self.hi)

    def blocked(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        return segments_blocked(p, q, self.lo, self.hi)


def swept_links_clear(
    p0: np.ndarray,
    p1: np.ndarray,
    q0: np.ndarray,
    q1: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    max_depth: int = 10,
) -> np.ndarray:
    """Whether the link p(s)–q(s) stays clear of every box interior for all s ∈ [0, 1].

    p moves from ``p0`` to ``p1`` and q from ``q0`` to ``q1`` (each (E,3)); the links at
    s = 0 and s = 1 are assumed clear. Returns an (E,) boolean array (sound, see module).
    """
    return swept_clear(p0, p1, q0, q1, _Boxes(lo, hi), max_depth)


def swept_clear(
    p0: np.ndarray,
    p1: np.ndarray,
    q0: np.ndarray,
    q1: np.ndarray,
    solids: Blockers,
    max_depth: int = 10,
) -> np.ndarray:
    """:func:`swept_links_clear` against any :class:`Blockers` (boxes and prisms)."""
    p0, p1, q0, q1 = (np.asarray(a, dtype=float) for a in (p0, p1, q0, q1))
    e = p0.shape[0]
    ok = np.ones(e, dtype=bool)
    if e == 0 or solids.empty:
        return ok
    dp, dq = p1 - p0, q1 - q0
    eid = np.arange(e)
    sa = np.zeros(e)
    sb = np.ones(e)
    for depth in range(max_depth + 1):
        if eid.size == 0:
            break
        a_, b_ = sa[:, None], sb[:, None]
        corners = np.stack(
            [
                p0[eid] + a_ * dp[eid],
                p0[eid] + b_ * dp[eid],
                q0[eid] + a_ * dq[eid],
                q0[eid] + b_ * dq[eid],
            ],
            axis=1,
        )
        hit = solids.hulls_hit(corners)
        eid, sa, sb = eid[hit], sa[hit], sb[hit]
        if eid.size == 0:
            break
        if depth == max_depth:
            ok[np.unique(eid)] = False
            break
        mid = 0.5 * (sa + sb)
        m_ = mid[:, None]
        blocked = solids.blocked(p0[eid] + m_ * dp[eid], q0[eid] + m_ * dq[eid])
        ok[eid[blocked]] = False
        keep = ok[eid]
        eid, sa, sb, mid = eid[keep], sa[keep], sb[keep], mid[keep]
        eid = np.concatenate([eid, eid])
        sa, sb = np.concatenate([sa, mid]), np.concatenate([mid, sb])
    return ok
