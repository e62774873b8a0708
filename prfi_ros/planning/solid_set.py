"""Boxes plus convex prism pieces: the one object a scene asks its geometric questions.

A :class:`SolidSet` is what a scene uses for one kind of question: the absorbing solids of
the tomographic channel, the solids that break line of sight, or the solids a UAV may not
enter. Its boxes go through the slab routines of :mod:`prfi_ros.planning.geometry`
unchanged (so box scenes give the same numbers as before prisms existed); its polygon
prisms, cut into convex pieces, through :class:`~prfi_ros.planning.convex_pieces.ConvexPieces`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prfi_ros.planning.convex_pieces import ConvexPieces
from prfi_ros.planning.geometry import points_in_boxes, segment_line_integral, segments_blocked
from prfi_ros.planning.swept import hulls_hit_boxes


@dataclass(frozen=True)
class SolidSet:
    """Open boxes ``(lo, hi)`` (M,3) with ``values`` (M,) per box, and convex ``pieces``.

    ``values`` are what :meth:`line_integral` integrates (dB/m for absorption); the pieces
    carry their own (``ConvexPieces.alpha``).
    """

    lo: np.ndarray
    hi: np.ndarray
    values: np.ndarray
    pieces: ConvexPieces | None = None

    @property
    def empty(self) -> bool:
        """True when the set holds no solid."""
        return self.lo.shape[0] == 0 and (self.pieces is None or self.pieces.n_pieces == 0)

    def line_integral(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Σ value × chord length (m) of each segment p[i]–q[i] over the solids."""
        out = segment_line_integral(p, q, self.lo, self.hi, self.values)
        if self.pieces is not None and self.pieces.n_pieces:
            out = out + self.pieces.line_integral(p, q)
        return out

    def blocked(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Whether each segment p[i]–q[i] crosses the interior of any solid."""
        out = segments_blocked(p, q, self.lo, self.hi)
        if self.pieces is not None and self.pieces.n_pieces:
            out |= self.pieces.blocked(p, q)
        return out

    def contains(self, points: np.ndarray, closed: bool = False) -> np.ndarray:
        """Whether each (N,3) point lies in a solid (open interiors unless ``closed``)."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        out = np.zeros(pts.shape[0], dtype=bool)
        if self.lo.shape[0]:
            out |= points_in_boxes(pts, self.lo, self.hi, closed=closed).any(axis=1)
        if self.pieces is not None and self.pieces.n_pieces:
            out |= self.pieces.containing(pts, closed=closed) >= 0
        return out

    def hulls_hit(self, corners: np.ndarray) -> np.ndarray:
        """Whether the convex hull of each (4,3) corner set meets a solid's interior."""
        out = hulls_hit_boxes(corners, self.lo, self.hi)
        if self.pieces is not None and self.pieces.n_pieces:
            out |= self.pieces.hulls_hit(corners)
        return out


def box_set(lo: np.ndarray, hi: np.ndarray, values: np.ndarray | None = None) -> SolidSet:
    """A set of boxes only (values default to 0)."""
    lo = np.asarray(lo, dtype=float).reshape(-1, 3)
    hi = np.asarray(hi, dtype=float).reshape(-1, 3)
    v = np.zeros(lo.shape[0]) if values is None else np.asarray(values, dtype=float)
    return SolidSet(lo, hi, v)
