"""Convex pieces of vertical prisms behind a grid index: exact, vectorised segment tests.

A prism with a polygon footprint (holes allowed) is cut into convex prisms: the footprint's
constrained Delaunay triangles (shapely/GEOS) merged greedily into convex polygons of at
most :data:`MAX_PIECE_VERTICES` vertices (Hertel–Mehlhorn). Each piece is then an
intersection of half-spaces, so one routine (Cyrus–Beck clipping, the slab method of
:mod:`prfi_ros.planning.geometry` with more planes) gives the exact chord of a segment
inside it; the chords of the pieces of a footprint add up to the chord inside the prism.

Open sets and the cuts between pieces: the solid is open (a segment along a wall, or
touching an edge, a vertex or the roof, has a chord of length 0), but a cut between two
pieces of one footprint (an internal face) lies inside the solid. Each internal face is
therefore *closed* in exactly one of its two pieces and open in the other, so a segment or
a point on a cut is counted exactly once. The same holds for the roof of a piece that has
another piece of the same footprint stacked right on top of it (``top_closed``).

Spatial index: pieces are bucketed on a uniform x–y grid by their bounding boxes; a segment
is cut into sub-segments no longer than a cell and is tested only against the pieces of
the cells it meets whose 3-D bounding boxes meet a sub-segment's. Cost therefore grows
with the pieces near a segment, not with all of them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import shapely

from prfi_ros.planning.geometry import CHORD_TOLERANCE_M

#: Largest number of vertices of one convex piece (bounds the padded face arrays).
MAX_PIECE_VERTICES = 8

#: Relative tolerance of the strict-convexity test when merging triangles.
_CONVEX_TOL = 1e-9

#: Grid cells visited per chunk of a query (bounds temporary memory).
_CHUNK_SUBS = 50_000

#: (i, j) corner pairs of a 4-corner hull: its 6 edges.
_HULL_PAIRS = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]


def _strictly_convex(u: tuple, v: tuple, w: tuple) -> bool:
    ax, ay = v[0] - u[0], v[1] - u[1]
    bx, by = w[0] - v[0], w[1] - v[1]
    return ax * by - ay * bx > _CONVEX_TOL * math.hypot(ax, ay) * math.hypot(bx, by)


def convex_parts(
    polygon: shapely.Polygon, owned: frozenset = frozenset()
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Cut a valid polygon into strictly convex pieces.

    Returns ``(vertices, closed)`` per piece: (m, 2) counter-clockwise vertices (m ≤
    :data:`MAX_PIECE_VERTICES`) and an (m,) flag per edge ``vertices[k] → vertices[k+1]``,
    true where the edge is a cut that this piece owns (see the module docstring). Boundary
    edges listed in ``owned`` (as ``frozenset({(x0, y0), (x1, y1)})``) are closed too: walls
    shared with a neighbouring solid that this one owns.
    """
    parts = shapely.get_parts(shapely.constrained_delaunay_triangles(polygon))
    if parts.size == 0:
        return []
    tri = shapely.get_coordinates(parts).reshape(-1, 4, 2)[:, :3].tolist()
    index: dict[tuple[float, float], int] = {}
    verts: list[tuple[float, float]] = []
    ids = []
    for t in tri:
        row = []
        for x, y in t:
            key = (x, y)
            if key not in index:
                index[key] = len(verts)
                verts.append(key)
            row.append(index[key])
        (ax, ay), (bx, by), (cx, cy) = t
        area2 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        if area2 > 0:
            ids.append(row)
        elif area2 < 0:
            ids.append(row[::-1])
    pieces: dict[int, list[int]] = {i: [int(v) for v in row] for i, row in enumerate(ids)}
    owner: dict[tuple[int, int], int] = {}
    for i, cyc in pieces.items():
        for k in range(len(cyc)):
            owner[(cyc[k], cyc[(k + 1) % len(cyc)])] = i
    cuts = [(u, v) for (u, v) in owner if u < v and (v, u) in owner]
    cuts.sort(key=lambda e: -math.dist(verts[e[0]], verts[e[1]]))
    for u, v in cuts:
        i, j = owner.get((u, v)), owner.get((v, u))
        if i is None or j is None or i == j:
            continue
        pi, pj = pieces[i], pieces[j]
        if len(pi) + len(pj) - 2 > MAX_PIECE_VERTICES:
            continue
        k = pi.index(u)
        ri = pi[k + 1 :] + pi[: k + 1]  # v … u
        k = pj.index(v)
        rj = pj[k + 1 :] + pj[: k + 1]  # u … v
        merged = ri + rj[1:-1]
        m = len(merged)
        at_v, at_u = 0, len(ri) - 1
        if not all(
            _strictly_convex(
                verts[merged[(x - 1) % m]], verts[merged[x]], verts[merged[(x + 1) % m]]
            )
            for x in (at_v, at_u)
        ):
            continue
        pieces[i] = merged
        del pieces[j]
        del owner[(u, v)], owner[(v, u)]
        for k in range(len(pj)):
            edge = (pj[k], pj[(k + 1) % len(pj)])
            if edge in owner:
                owner[edge] = i
    out = []
    for i, cyc in pieces.items():
        m = len(cyc)
        closed = np.zeros(m, dtype=bool)
        for k in range(m):
            u, v = cyc[k], cyc[(k + 1) % m]
            j = owner.get((v, u))
            if j is None:
                closed[k] = bool(owned) and frozenset((verts[u], verts[v])) in owned
            else:
                closed[k] = j != i and i < j
        out.append((np.array([verts[c] for c in cyc], dtype=float), closed))
    return out


class ConvexPieces:
    """Disjoint convex prisms (pieces) with absorption, obstacle flags and a grid index.

    Built by :meth:`from_prisms` from footprints; ``source[i]`` is the index of the prism a
    piece was cut from. Lengths in metres, absorption in dB/m.
    """

    def __init__(
        self,
        vertices: Sequence[np.ndarray],
        closed: Sequence[np.ndarray],
        z0: np.ndarray,
        z1: np.ndarray,
        top_closed: np.ndarray,
        alpha: np.ndarray,
        obstacle: np.ndarray,
        source: np.ndarray,
    ) -> None:
        n = len(vertices)
        m = max([len(v) for v in vertices], default=3)
        self.n_pieces = n
        self.z0 = np.asarray(z0, dtype=float).reshape(n)
        self.z1 = np.asarray(z1, dtype=float).reshape(n)
        self.top_closed = np.asarray(top_closed, dtype=bool).reshape(n)
        self.alpha = np.asarray(alpha, dtype=float).reshape(n)
        self.obstacle = np.asarray(obstacle, dtype=bool).reshape(n)
        self.source = np.asarray(source, dtype=np.int64).reshape(n)
        #: (P, M, 2) vertices, padded by repeating the last one
        self.vx = np.zeros((n, m, 2))
        #: (P, M, 2) outward unit normals of the edges, (P, M) offsets, (P, M) owned cuts;
        #: padding faces are 0·x < 1 (always true)
        self.nrm = np.zeros((n, m, 2))
        self.off = np.ones((n, m))
        self.face_closed = np.zeros((n, m), dtype=bool)
        #: (P, M, 2) unit edge directions (0 for padding)
        self.edge = np.zeros((n, m, 2))
        sizes = np.array([len(v) for v in vertices], dtype=np.int64)
        if n:
            flat = np.concatenate([np.asarray(v, dtype=float) for v in vertices])
            row = np.repeat(np.arange(n), sizes)
            col = np.arange(row.size) - np.repeat(np.cumsum(sizes) - sizes, sizes)
            self.vx[row, col] = flat
            pad = np.arange(m)[None, :] >= sizes[:, None]
            last = self.vx[np.arange(n), sizes - 1]
            self.vx[pad] = np.repeat(last, m - sizes, axis=0)
            nxt = np.where(np.arange(m)[None, :] + 1 < sizes[:, None], np.arange(1, m + 1), 0)
            nxt = np.where(pad, np.arange(m)[None, :], nxt)
            d = np.take_along_axis(self.vx, nxt[:, :, None], axis=1) - self.vx
            length = np.hypot(d[..., 0], d[..., 1])
            real = ~pad
            unit = np.zeros_like(d)
            unit[real] = d[real] / length[real][:, None]
            self.edge = unit
            self.nrm[..., 0] = unit[..., 1]
            self.nrm[..., 1] = -unit[..., 0]
            off = np.einsum("pmd,pmd->pm", self.nrm, self.vx)
            self.off = np.where(real, off, 1.0)
            self.face_closed[row, col] = np.concatenate([np.asarray(c, bool) for c in closed])
        if n:
            self.bb_lo = np.column_stack([self.vx.min(axis=1), self.z0])
            self.bb_hi = np.column_stack([self.vx.max(axis=1), self.z1])
        else:
            self.bb_lo = self.bb_hi = np.zeros((0, 3))
        #: number of real faces (edges) of each piece
        self.n_faces = np.array([len(v) for v in vertices], dtype=np.int64)
        self._bb_axes = [
            (np.ascontiguousarray(self.bb_lo[:, a]), np.ascontiguousarray(self.bb_hi[:, a]))
            for a in range(3)
        ]
        self._build_index()

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_prisms(
        cls,
        polygons: Sequence[shapely.Polygon],
        z0: Sequence[float],
        z1: Sequence[float],
        alpha: Sequence[float],
        obstacle: Sequence[bool],
        top_closed: Sequence[bool] | None = None,
        owned: Sequence[frozenset] | None = None,
    ) -> ConvexPieces:
        """Cut each prism ``polygons[i] × (z0[i], z1[i])`` into convex pieces.

        ``owned[i]``: boundary edges of prism i that it owns (see :func:`convex_parts`).
        """
        verts, closed, src = [], [], []
        for i, poly in enumerate(polygons):
            for v, c in convex_parts(poly, frozenset() if owned is None else owned[i]):
                verts.append(v)
                closed.append(c)
                src.append(i)
        s = np.asarray(src, dtype=np.int64)
        tc = np.zeros(len(polygons), bool) if top_closed is None else np.asarray(top_closed)

        def take(values, dtype):
            return np.asarray(values, dtype=dtype).reshape(-1)[s] if s.size else np.zeros(0, dtype)

        return cls(
            verts,
            closed,
            take(z0, float),
            take(z1, float),
            take(tc, bool),
            take(alpha, float),
            take(obstacle, bool),
            s,
        )

    def subset(self, mask: np.ndarray) -> ConvexPieces:
        """The pieces where ``mask`` is true (same sources)."""
        idx = np.nonzero(np.asarray(mask, dtype=bool))[0]
        verts, closed = [], []
        for i in idx:
            m = int(np.count_nonzero(np.any(self.nrm[i] != 0, axis=1)))
            verts.append(self.vx[i, :m].copy())
            closed.append(self.face_closed[i, :m].copy())
        return ConvexPieces(
            verts,
            closed,
            self.z0[idx],
            self.z1[idx],
            self.top_closed[idx],
            self.alpha[idx],
            self.obstacle[idx],
            self.source[idx],
        )

    def _build_index(self) -> None:
        n = self.n_pieces
        if n == 0:
            self.cell = 1.0
            self.grid_lo = np.zeros(2)
            self.n_cells = (1, 1)
            self.cell_start = np.zeros(2, dtype=np.int64)
            self.cell_items = np.zeros(0, dtype=np.int64)
            self.cell_zmax = np.full(1, -np.inf)
            self.cell_zmin = np.full(1, np.inf)
            return
        ext = np.max(self.bb_hi[:, :2] - self.bb_lo[:, :2], axis=1)
        lo = self.bb_lo[:, :2].min(axis=0)
        hi = self.bb_hi[:, :2].max(axis=0)
        cell = float(np.clip(2.0 * np.median(ext), 1.0, None))
        counts = np.maximum(1, np.ceil((hi - lo) / cell).astype(np.int64))
        # keep the table small for scenes with a few far-apart pieces
        while counts[0] * counts[1] > 4 * n + 64:
            cell *= 1.5
            counts = np.maximum(1, np.ceil((hi - lo) / cell).astype(np.int64))
        self.cell = cell
        self.grid_lo = lo
        self.n_cells = (int(counts[0]), int(counts[1]))
        i0, i1 = self._cell_range(self.bb_lo[:, :2], self.bb_hi[:, :2])
        nx_, ny_ = i1[:, 0] - i0[:, 0] + 1, i1[:, 1] - i0[:, 1] + 1
        cnt = nx_ * ny_
        piece = np.repeat(np.arange(n), cnt)
        local = np.arange(piece.size) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        cx = i0[piece, 0] + local % nx_[piece]
        cy = i0[piece, 1] + local // nx_[piece]
        cid = cx * self.n_cells[1] + cy
        order = np.argsort(cid, kind="stable")
        self.cell_items = piece[order]
        self.cell_start = np.zeros(self.n_cells[0] * self.n_cells[1] + 1, dtype=np.int64)
        np.add.at(self.cell_start, cid + 1, 1)
        np.cumsum(self.cell_start, out=self.cell_start)
        #: lowest bottom and highest top (m) of the pieces in each cell
        n_all = self.n_cells[0] * self.n_cells[1]
        self.cell_zmax = np.full(n_all, -np.inf)
        self.cell_zmin = np.full(n_all, np.inf)
        np.maximum.at(self.cell_zmax, cid, self.bb_hi[piece, 2])
        np.minimum.at(self.cell_zmin, cid, self.bb_lo[piece, 2])

    def _cell_range(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        top = np.asarray(self.n_cells) - 1
        i0 = np.clip(np.floor((lo - self.grid_lo) / self.cell), 0, top).astype(np.int64)
        i1 = np.clip(np.floor((hi - self.grid_lo) / self.cell), 0, top).astype(np.int64)
        return i0, i1

    # ------------------------------------------------------------------ candidates
    def candidate_pairs(
        self,
        p: np.ndarray,
        q: np.ndarray,
        radius: np.ndarray | None = None,
        unique: bool = True,
        q_top_z: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Unique (segment, piece) index pairs whose bounding boxes can meet.

        Each segment p[i]–q[i] is walked through the grid cells it crosses (cut where it
        crosses a cell line); a piece is a candidate when its closed 3-D bounding box meets
        the box of a piece of the segment, grown by ``radius[i]`` (m, default 0). With
        ``unique=False`` a pair may be listed more than once (cheaper, for any/all tests).
        With ``q_top_z`` (m, and no radius) "segment i" is the vertical fan of segments
        from p[i] to every point from q[i] up to (q[i].x, q[i].y, q_top_z[i]).
        """
        n = p.shape[0]
        if n == 0 or self.n_pieces == 0:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        r = np.zeros(n) if radius is None else np.asarray(radius, dtype=float).reshape(n)
        # only the part of a segment between the lowest bottom and the highest top matters
        zlo, zhi = self.bb_lo[:, 2].min() - r - 1e-9, self.bb_hi[:, 2].max() + r + 1e-9
        pz, dz = p[:, 2], q[:, 2] - p[:, 2]
        if q_top_z is None:
            t0, t1, keep = _z_window(pz, dz, zlo, zhi)
            top = None
        else:
            # the fan is in the window where its lowest ray is below the highest top
            # and its highest ray above the lowest bottom
            dz_top = np.asarray(q_top_z, dtype=float).reshape(n) - pz
            a0, a1, _ = _z_window(pz, dz, -np.inf, zhi)
            b0, b1, _ = _z_window(pz, dz_top, zlo, np.inf)
            t0, t1 = np.maximum(a0, b0), np.minimum(a1, b1)
            keep = t1 >= t0
        live = np.nonzero(keep)[0]
        d = q[live] - p[live]
        if q_top_z is not None:
            dzt = dz_top[live]
            top = np.column_stack([pz[live] + t0[live] * dzt, pz[live] + t1[live] * dzt])
        p, q = p[live] + t0[live, None] * d, p[live] + t1[live, None] * d
        r = r[live]
        n = live.size
        cost = np.sum(np.abs(q[:, :2] - p[:, :2]), axis=1) / self.cell + 2 * r / self.cell + 2
        ends = np.cumsum(cost)
        out_s, out_j = [], []
        start = 0
        while start < n:
            base = ends[start - 1] if start else 0.0
            stop = int(np.searchsorted(ends, base + _CHUNK_SUBS))
            stop = min(n, max(stop, start + 1))
            s, j = self._pairs_chunk(
                p[start:stop],
                q[start:stop],
                r[start:stop],
                unique,
                None if top is None else top[start:stop],
            )
            out_s.append(s + start)
            out_j.append(j)
            start = stop
        if not out_s:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        s, j = np.concatenate(out_s), np.concatenate(out_j)
        return live[s], j

    def _pairs_chunk(
        self,
        p: np.ndarray,
        q: np.ndarray,
        r: np.ndarray,
        unique: bool,
        top: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        n = p.shape[0]
        a = (p[:, :2] - self.grid_lo) / self.cell
        b = (q[:, :2] - self.grid_lo) / self.cell
        segs, ts = [np.arange(n), np.arange(n)], [np.zeros(n), np.ones(n)]
        for axis in (0, 1):
            lo_ = np.minimum(a[:, axis], b[:, axis])
            hi_ = np.maximum(a[:, axis], b[:, axis])
            k0 = np.maximum(np.floor(lo_) + 1, 1)
            k1 = np.minimum(np.ceil(hi_) - 1, self.n_cells[axis] - 1)
            cnt = np.maximum(0, k1 - k0 + 1).astype(np.int64)
            seg = np.repeat(np.arange(n), cnt)
            k = k0[seg] + np.arange(seg.size) - np.repeat(np.cumsum(cnt) - cnt, cnt)
            segs.append(seg)
            ts.append((k - a[seg, axis]) / (b[seg, axis] - a[seg, axis]))
        seg = np.concatenate(segs)
        t = np.concatenate(ts)
        order = np.argsort(seg + 0.5 * t, kind="stable")  # by segment, then along it
        seg, t = seg[order], t[order]
        same = (seg[1:] == seg[:-1]) & (t[1:] != t[:-1])
        s_int, t0, t1 = seg[:-1][same], t[:-1][same], t[1:][same]
        d = q - p
        if not np.any(r):
            # an interval lies in one cell: the one holding its midpoint (a piece met only
            # where the interval touches a cell line meets it in a point: no chord)
            za = p[s_int, 2] + t0 * d[s_int, 2]
            zb = p[s_int, 2] + t1 * d[s_int, 2]
            zl, zh = np.minimum(za, zb) - 1e-9, np.maximum(za, zb) + 1e-9
            if top is not None:  # a fan: its rays lie between the lowest and the highest
                dt = top[s_int, 1] - top[s_int, 0]
                ta, tb = top[s_int, 0] + t0 * dt, top[s_int, 0] + t1 * dt
                zl = np.minimum(zl, np.minimum(ta, tb) - 1e-9)
                zh = np.maximum(zh, np.maximum(ta, tb) + 1e-9)
            tm = 0.5 * (t0 + t1)
            top = np.asarray(self.n_cells) - 1
            cm = np.floor(a[s_int] + tm[:, None] * (b[s_int] - a[s_int]))
            cm = np.clip(cm, 0, top).astype(np.int64)
            cid = cm[:, 0] * self.n_cells[1] + cm[:, 1]
            live = (zl <= self.cell_zmax[cid]) & (zh >= self.cell_zmin[cid])
            s_int, t0, t1, cid, zl, zh = (x[live] for x in (s_int, t0, t1, cid, zl, zh))
            e0 = p[s_int, :2] + t0[:, None] * d[s_int, :2]
            e1 = p[s_int, :2] + t1[:, None] * d[s_int, :2]
            slo = np.column_stack([np.minimum(e0, e1) - 1e-9, zl])
            shi = np.column_stack([np.maximum(e0, e1) + 1e-9, zh])
            rep = np.arange(s_int.size)
            return self._items(s_int, rep, cid, slo, shi, unique)
        e0 = p[s_int] + t0[:, None] * d[s_int]
        e1 = p[s_int] + t1[:, None] * d[s_int]
        grow = r[s_int, None] + 1e-9
        slo = np.minimum(e0, e1) - grow
        shi = np.maximum(e0, e1) + grow
        i0, i1 = self._cell_range(slo[:, :2], shi[:, :2])
        nx_ = i1[:, 0] - i0[:, 0] + 1
        cnt = nx_ * (i1[:, 1] - i0[:, 1] + 1)
        rep = np.repeat(np.arange(s_int.size), cnt)
        local = np.arange(rep.size) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        row = i0[rep, 0] + local % nx_[rep]
        cid = row * self.n_cells[1] + i0[rep, 1] + local // nx_[rep]
        live = (slo[rep, 2] <= self.cell_zmax[cid]) & (shi[rep, 2] >= self.cell_zmin[cid])
        return self._items(s_int, rep[live], cid[live], slo, shi, unique)

    def _items(
        self,
        s_int: np.ndarray,
        rep: np.ndarray,
        cid: np.ndarray,
        slo: np.ndarray,
        shi: np.ndarray,
        unique: bool,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(segment, piece) pairs of the pieces in cells ``cid`` whose boxes meet the
        interval boxes ``slo[rep]``..``shi[rep]`` (interval ``rep`` of segment ``s_int``)."""
        first = self.cell_start[cid]
        many = self.cell_start[cid + 1] - first
        rep2 = np.repeat(rep, many)
        flat = np.arange(rep2.size) + np.repeat(first - (np.cumsum(many) - many), many)
        piece = self.cell_items[flat]
        for axis in (2, 0, 1):  # most selective first
            lo_a, hi_a = self._bb_axes[axis]
            keep = (lo_a[piece] <= shi[rep2, axis]) & (hi_a[piece] >= slo[rep2, axis])
            piece, rep2 = piece[keep], rep2[keep]
        if not unique:
            return s_int[rep2], piece
        key = np.unique(s_int[rep2] * np.int64(self.n_pieces) + piece)
        return key // self.n_pieces, key % self.n_pieces

    # ------------------------------------------------------------------ segments
    def chords(self, p: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Chord lengths (m) of segments p[i]–q[i] inside the open pieces.

        Returns ``(segment, piece, chord)`` for the pairs with a chord longer than
        :data:`~prfi_ros.planning.geometry.CHORD_TOLERANCE_M`, by segment then piece.
        Segments that share their start and the x, y of their end (a BS row to the levels
        of the flight grid's columns) are searched once per such vertical fan.
        """
        p, q = _as_pairs(p, q)
        fans = _vertical_fans(p, q)
        if fans is not None:
            return self._fan_chords(p, q, *fans)
        s, j = self.candidate_pairs(p, q)
        if s.size == 0:
            return s, j, np.zeros(0)
        chord = self._chords_of_pairs(p[s], q[s] - p[s], j)
        hit = chord > 0
        return s[hit], j[hit], chord[hit]

    def _fan_candidates(self, p: np.ndarray, q: np.ndarray, order: np.ndarray, first: np.ndarray):
        """Fans of :meth:`_fan_chords` and their candidate (fan, piece) pairs.

        Returns ``(ps, qs, head, size, fp, fq, g, j, reach)``: segments sorted by fan, the
        fans' first segments and sizes, each fan's start and lowest end, the pairs, and for
        fans from one point an upper bound (m) of the end heights each pair's piece can
        hide (``reach``; None for other fans).
        """
        ps, qs = p[order], q[order]
        head = first[:-1]
        size = np.diff(first)
        zlo = np.minimum.reduceat(qs[:, 2], head)
        zhi = np.maximum.reduceat(qs[:, 2], head)
        fp = ps[head]
        fq = np.column_stack([qs[head, :2], zlo])
        reach = None
        if head.size >= STAR_MIN_FANS and np.all(fp == fp[0]):
            g, j, reach = self._star_candidates(fp[0], fq[:, :2], zlo, zhi)
        else:
            g, j = self.candidate_pairs(fp, fq, q_top_z=zhi)
        return ps, qs, head, size, fp, fq, g, j, reach

    def _fan_windows(self, fp: np.ndarray, fq: np.ndarray, g: np.ndarray, j: np.ndarray):
        """For pairs (fan g, piece j): which meet the piece's faces (x–y), their face
        windows and the interval of end heights (zmin, zmax) whose ray can be inside."""
        lower, upper, empty = self._face_windows(fp[g], fq[g] - fp[g], j)
        live = ~empty & (np.minimum(upper, 1.0) > np.maximum(lower, 0.0))
        lower, upper = lower[live], upper[live]
        # the ends' heights whose ray is between the piece's bottom and roof somewhere in
        # the face window (an interval of heights: the rays of a fan do not cross)
        zmin, zmax = _fan_heights(fp[g[live], 2], lower, upper, self.z0[j[live]], self.z1[j[live]])
        return live, lower, upper, zmin, zmax

    def _fan_pairs(self, p: np.ndarray, q: np.ndarray, order: np.ndarray, first: np.ndarray):
        """The (fan, piece) pairs of :meth:`_fan_chords` with their face windows and the
        interval of end heights (zmin, zmax) that can be inside; None if there are none."""
        ps, qs, head, size, fp, fq, g, j, _ = self._fan_candidates(p, q, order, first)
        if g.size == 0:
            return None
        live, lower, upper, zmin, zmax = self._fan_windows(fp, fq, g, j)
        return ps, qs, head, size, g[live], j[live], lower, upper, zmin, zmax

    @staticmethod
    def _fan_segments(qs, head, size, g, zmin, zmax, pairs):
        """(pair, segment) for the segments of the fans of ``pairs`` with end heights in
        the pairs' intervals (segments index the fan-sorted ``qs``)."""
        cnt = size[g[pairs]]
        pair = np.repeat(pairs, cnt)
        seg = np.arange(pair.size) - np.repeat(np.cumsum(cnt) - cnt, cnt) + head[g][pair]
        qz = qs[seg, 2]
        keep = (qz >= zmin[pair]) & (qz <= zmax[pair])
        return pair[keep], seg[keep]

    def _fan_chords(
        self, p: np.ndarray, q: np.ndarray, order: np.ndarray, first: np.ndarray, swap: bool
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`chords` by fans: segments ``order[first[g]:first[g+1]]`` share p and q's x, y.

        The candidate pieces and the clipping by the pieces' faces (x–y only) are computed
        once per fan; only the clipping by the bottom and roof is done per segment. With
        ``swap`` the fans share q and p's x, y instead (chords are symmetric).
        """
        if swap:
            p, q = q, p
        found = self._fan_pairs(p, q, order, first)
        if found is None:
            return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)
        ps, qs, head, size, g, j, lower, upper, zmin, zmax = found
        # every segment of each fan in that interval, with its fan's face window
        pair, seg = self._fan_segments(qs, head, size, g, zmin, zmax, np.arange(g.size))
        chord = self._z_chords(ps[seg], qs[seg] - ps[seg], j[pair], lower[pair], upper[pair])
        hit = chord > 0
        seg, piece, chord = order[seg[hit]], j[pair[hit]], chord[hit]
        key = np.argsort(seg * np.int64(self.n_pieces) + piece)
        return seg[key], piece[key], chord[key]

    def _fan_blocked(
        self, p: np.ndarray, q: np.ndarray, order: np.ndarray, first: np.ndarray, swap: bool
    ) -> np.ndarray:
        """:meth:`blocked` by fans (as :meth:`_fan_chords`, the same chords per pair).

        First each fan's pair reaching the highest end height (usually the piece that
        hides the most of the fan); then the other pairs, only for the fans' segments not
        yet blocked and only where a pair reaches above the fan's lowest such segment
        (every segment below it is blocked already). For fans from one point the first
        pair is chosen, and the others dropped, by an upper bound of that height known
        before their face windows are computed (``reach`` of :meth:`_star_candidates`).
        """
        if swap:
            p, q = q, p
        n = p.shape[0]
        out = np.zeros(n, dtype=bool)
        ps, qs, head, size, fp, fq, g, j, reach = self._fan_candidates(p, q, order, first)
        if g.size == 0:
            return out
        hit = np.zeros(n, dtype=bool)  # by fan-sorted segment

        def run(pairs: np.ndarray, windows=None) -> None:
            live, lower, upper, zmin, zmax = windows or self._fan_windows(
                fp, fq, g[pairs], j[pairs]
            )
            gp, jp = g[pairs][live], j[pairs][live]
            pair, seg = self._fan_segments(qs, head, size, gp, zmin, zmax, np.arange(gp.size))
            todo = ~hit[seg]
            pair, seg = pair[todo], seg[todo]
            chord = self._z_chords(ps[seg], qs[seg] - ps[seg], jp[pair], lower[pair], upper[pair])
            hit[seg[chord > 0]] = True

        def lowest_free() -> np.ndarray:
            """Per fan, the lowest end height not blocked yet (inf if none)."""
            return np.minimum.reduceat(np.where(hit, np.inf, qs[:, 2]), head)

        if reach is None:  # windows of every pair first, then by their exact heights
            live, lower, upper, zmin, zmax = self._fan_windows(fp, fq, g, j)
            g, j = g[live], j[live]
            every = np.ones(g.size, dtype=bool)

            def windows(sel: np.ndarray):
                return every[sel], lower[sel], upper[sel], zmin[sel], zmax[sel]

            lead = _lead_of(g, zmax, head.size)
            run(np.nonzero(lead)[0], windows(lead))
            rest = ~lead & (zmax >= lowest_free()[g])
            if np.any(rest):
                run(np.nonzero(rest)[0], windows(rest))
        else:
            lead = _lead_of(g, reach, head.size)
            run(np.nonzero(lead)[0])
            rest = np.nonzero(~lead & (reach >= lowest_free()[g]))[0]
            if rest.size:
                run(rest)
        out[order] = hit
        return out

    def _star_candidates(
        self, p: np.ndarray, cols: np.ndarray, zlo: np.ndarray, zhi: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(fan, piece) pairs for fans from one point ``p`` (3,) to the columns ``cols``
        (G, 2) between heights ``zlo`` and ``zhi`` (G,): a superset of the pairs where a ray
        of the fan can enter the piece, found by angle instead of walking the index.

        A ray from p meets a convex footprint only inside the footprint's angular interval
        seen from p, at a horizontal distance between the footprint's nearest and farthest
        point (``rmin``, ``rmax``); there the fan's rays lie between the lowest and the
        highest ray's heights. Pieces within :data:`_STAR_NEAR_M` of p (or seen under
        nearly π) are taken for every column; margins only add pairs. Also returns, per
        pair, an upper bound (m) of the end heights the piece can hide (inf if unknown).
        """
        px, py, pz = float(p[0]), float(p[1]), float(p[2])
        g_n = cols.shape[0]
        # pieces that can matter: their box meets the box of p and the columns, and the
        # fans' height range
        lo = np.minimum(cols.min(axis=0), (px, py)) - 1e-6
        hi = np.maximum(cols.max(axis=0), (px, py)) + 1e-6
        zl = min(pz, float(zlo.min())) - 1e-6
        zh = max(pz, float(zhi.max())) + 1e-6
        near_box = np.all((self.bb_lo[:, :2] <= hi) & (self.bb_hi[:, :2] >= lo), axis=1)
        near_box &= (self.bb_lo[:, 2] <= zh) & (self.bb_hi[:, 2] >= zl)
        cand = np.nonzero(near_box)[0]
        if cand.size == 0:
            return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)
        rel = self.vx[cand] - (px, py)  # (C, M, 2), padding repeats a vertex
        ang = np.arctan2(rel[..., 1], rel[..., 0])
        delta = np.mod(ang - ang[:, :1] + np.pi, 2 * np.pi) - np.pi
        a_lo = ang[:, 0] + delta.min(axis=1)
        a_hi = ang[:, 0] + delta.max(axis=1)
        rmax = np.hypot(rel[..., 0], rel[..., 1]).max(axis=1)
        # distance from p to each closed footprint (0 inside): nearest point of its edges
        nxt = np.roll(rel, -1, axis=1)
        seg = nxt - rel
        ll = np.einsum("cmd,cmd->cm", seg, seg)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.clip(np.einsum("cmd,cmd->cm", -rel, seg) / ll, 0.0, 1.0)
        t = np.where(ll > 0, t, 0.0)
        foot = rel + t[..., None] * seg
        rmin = np.hypot(foot[..., 0], foot[..., 1]).min(axis=1)
        inside = np.all(
            np.einsum("cmd,d->cm", self.nrm[cand], (px, py)) - self.off[cand] <= 0, axis=1
        )
        rmin = np.where(inside, 0.0, rmin)
        full = (rmin <= _STAR_NEAR_M) | (a_hi - a_lo >= np.pi - 1e-3)
        margin = 1e-9 + 1e-6 / np.maximum(rmin, _STAR_NEAR_M)
        a_lo, a_hi = a_lo - margin, a_hi + margin
        # columns by angle; a column at p itself goes with every piece near p only
        dx, dy = cols[:, 0] - px, cols[:, 1] - py
        theta = np.arctan2(dy, dx)
        r_col = np.hypot(dx, dy)
        order = np.argsort(theta, kind="stable")
        th = theta[order]
        starts, stops, owner = [], [], []
        for shift in (0.0, -2 * np.pi, 2 * np.pi):  # an interval past ±π wraps around
            s0 = np.searchsorted(th, a_lo + shift, side="left")
            s1 = np.searchsorted(th, a_hi + shift, side="right")
            s0 = np.where(full, 0 if shift == 0.0 else g_n, s0)
            s1 = np.where(full, g_n, s1)
            starts.append(s0)
            stops.append(np.maximum(s1, s0))
            owner.append(np.arange(cand.size))
        s0, s1, own = np.concatenate(starts), np.concatenate(stops), np.concatenate(owner)
        cnt = s1 - s0
        pc = np.repeat(own, cnt)
        k = np.arange(pc.size) - np.repeat(np.cumsum(cnt) - cnt, cnt) + np.repeat(s0, cnt)
        fan = order[k]
        r = r_col[fan]
        keep = (r >= rmin[pc] - 1e-6) | (r <= _STAR_NEAR_M)
        fan, pc, r = fan[keep], pc[keep], r[keep]
        # heights of the fan's rays where they can be over the footprint
        with np.errstate(divide="ignore", invalid="ignore"):
            t0 = np.where(r > 0, np.clip(rmin[pc] / r, 0.0, 1.0), 0.0)
            t1 = np.where(r > 0, np.clip(rmax[pc] / r, 0.0, 1.0), 1.0)
        lo_a, lo_b = pz + t0 * (zlo[fan] - pz), pz + t1 * (zlo[fan] - pz)
        hi_a, hi_b = pz + t0 * (zhi[fan] - pz), pz + t1 * (zhi[fan] - pz)
        j = cand[pc]
        keep = (np.minimum(lo_a, lo_b) <= self.z1[j] + 1e-6) & (
            np.maximum(hi_a, hi_b) >= self.z0[j] - 1e-6
        )
        fan, pc, j, r = fan[keep], pc[keep], j[keep], r[keep]
        # no ray rising from p to a height >= `reach` is below the roof where it is over
        # the footprint (at distance >= rmin): pz + (qz − pz)·rmin/r >= z1 (with margin)
        with np.errstate(divide="ignore", invalid="ignore"):
            reach = pz + np.maximum(self.z1[j] - pz, 0.0) * r / rmin[pc]
        reach = reach + 1e-9 * np.abs(reach) + 1e-6
        reach[(rmin[pc] <= _STAR_NEAR_M) | (zlo[fan] < pz) | ~np.isfinite(reach)] = np.inf
        # no pair twice: the shifted intervals of a piece are disjoint (narrower than π)
        return fan, j, reach

    def _chords_of_pairs(self, p: np.ndarray, d: np.ndarray, j: np.ndarray) -> np.ndarray:
        """Chord (m) of segment p[k] + t·d[k], t ∈ [0, 1], inside open piece j[k]."""
        lower, upper, empty = self._face_windows(p, d, j)
        return self._z_chords(p, d, j, lower, upper, empty)

    def _face_windows(
        self, p: np.ndarray, d: np.ndarray, j: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Parameters (lower, upper) where p[k] + t·d[k] is inside the faces of piece j[k]
        (x–y only), and whether it is outside for every t (parallel to a face, outside)."""
        small = self.n_faces[j] <= 4
        if small.all() or not small.any():
            return self._face_window(p, d, j, 4 if small.all() else self.nrm.shape[1])
        lower, upper = np.empty(j.size), np.empty(j.size)
        empty = np.empty(j.size, dtype=bool)
        for sel, w in ((small, 4), (~small, self.nrm.shape[1])):
            lower[sel], upper[sel], empty[sel] = self._face_window(p[sel], d[sel], j[sel], w)
        return lower, upper, empty

    def _face_window(
        self, p: np.ndarray, d: np.ndarray, j: np.ndarray, w: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        nrm = self.nrm[j, :w]
        num = self.off[j, :w] - np.einsum("kmd,kd->km", nrm, p[:, :2])
        den = np.einsum("kmd,kd->km", nrm, d[:, :2])
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = num / den
            upper = np.where(den > 0, ratio, np.inf).min(axis=1)
            lower = np.where(den < 0, ratio, -np.inf).max(axis=1)
        par = den == 0
        closed = self.face_closed[j, :w]
        empty = np.any(par & ~((num > 0) | (closed & (num >= 0))), axis=1)
        return lower, upper, empty

    def _z_chords(
        self,
        p: np.ndarray,
        d: np.ndarray,
        j: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
        empty: np.ndarray | None = None,
    ) -> np.ndarray:
        """Chords (m) from the face windows, clipped by each piece's bottom and roof."""
        pz, dz = p[:, 2], d[:, 2]
        z0, z1, tc = self.z0[j], self.z1[j], self.top_closed[j]
        with np.errstate(divide="ignore", invalid="ignore"):
            tz0 = (z0 - pz) / dz
            tz1 = (z1 - pz) / dz
            zpar = dz == 0
            lower = np.maximum(lower, np.where(zpar, -np.inf, np.minimum(tz0, tz1)))
            upper = np.minimum(upper, np.where(zpar, np.inf, np.maximum(tz0, tz1)))
        zin = (pz > z0) & ((pz < z1) | (tc & (pz <= z1)))
        gone = zpar & ~zin if empty is None else empty | (zpar & ~zin)
        span = np.minimum(upper, 1.0) - np.maximum(lower, 0.0)
        chord = np.clip(span, 0.0, None) * np.linalg.norm(d, axis=1)
        chord[gone | (chord < CHORD_TOLERANCE_M)] = 0.0
        return chord

    def line_integral(
        self, p: np.ndarray, q: np.ndarray, values: np.ndarray | None = None
    ) -> np.ndarray:
        """Σ over pieces of ``values[piece]`` (default the absorption, dB/m) × chord (m)."""
        p, q = _as_pairs(p, q)
        s, j, chord = self.chords(p, q)
        v = self.alpha if values is None else np.asarray(values, dtype=float)
        return np.bincount(s, weights=v[j] * chord, minlength=p.shape[0])

    def blocked(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Whether each segment p[i]–q[i] crosses the interior of any piece."""
        p, q = _as_pairs(p, q)
        fans = _vertical_fans(p, q)
        if fans is not None:
            return self._fan_blocked(p, q, *fans)
        s, _, _ = self.chords(p, q)
        out = np.zeros(p.shape[0], dtype=bool)
        out[s] = True
        return out

    # ------------------------------------------------------------------ points
    def containing(self, points: np.ndarray, closed: bool = False) -> np.ndarray:
        """Index of a piece holding each (N,3) point, or -1 (open pieces unless ``closed``)."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        out = np.full(pts.shape[0], -1, dtype=np.int64)
        s, j = self.candidate_pairs(pts, pts)
        if s.size == 0:
            return out
        val = np.einsum("kmd,kd->km", self.nrm[j], pts[s, :2]) - self.off[j]
        z, z0, z1 = pts[s, 2], self.z0[j], self.z1[j]
        if closed:
            ok = np.all(val <= 0, axis=1) & (z >= z0) & (z <= z1)
        else:
            ok = np.all((val < 0) | (self.face_closed[j] & (val <= 0)), axis=1)
            ok &= (z > z0) & ((z < z1) | (self.top_closed[j] & (z <= z1)))
        out[s[ok]] = j[ok]
        return out

    # ------------------------------------------------------------------ hulls
    def hulls_hit(self, corners: np.ndarray) -> np.ndarray:
        """Whether the convex hull of each (4,3) corner set meets the interior of a piece.

        ``corners`` is (n, 4, 3) as in :func:`prfi_ros.planning.swept.hulls_hit_boxes`
        (in any order; cheapest when corners 0 and 2 are one end link). Separating-axis test on the
        hull's face normals, the piece's face normals and the cross products of their edges;
        touching counts as separated except on a cut the piece owns.
        """
        corners = np.asarray(corners, dtype=float)
        n = corners.shape[0]
        out = np.zeros(n, dtype=bool)
        if n == 0 or self.n_pieces == 0:
            return out
        # the hull lies within the larger distance of corners 1 and 3 from the segment
        # 0–2 (a distance to a convex set is convex, so its maximum is at a corner)
        a, b = corners[:, 0], corners[:, 2]
        grow = np.maximum(
            _distance_to_segment(corners[:, 1], a, b), _distance_to_segment(corners[:, 3], a, b)
        )
        h, j = self.candidate_pairs(a, b, grow)
        cmin, cmax = corners.min(axis=1), corners.max(axis=1)
        keep = np.all((cmin[h] <= self.bb_hi[j]) & (cmax[h] >= self.bb_lo[j]), axis=1)
        h, j = h[keep], j[keep]
        step = 4096
        for a in range(0, h.size, step):
            hh, jj = h[a : a + step], j[a : a + step]
            hit = self._sat_hit(corners[hh], jj)
            out[hh[hit]] = True
        return out

    def _sat_hit(self, c: np.ndarray, j: np.ndarray) -> np.ndarray:
        k = c.shape[0]
        edges = np.stack([c[:, b] - c[:, a] for a, b in _HULL_PAIRS], axis=1)  # (K, 6, 3)
        ia, ib = np.triu_indices(6, k=1)
        faces = np.cross(edges[:, ia], edges[:, ib])  # (K, 15, 3)
        m = self.nrm.shape[1]
        ed = np.zeros((k, m + 1, 3))
        ed[:, :m, :2] = self.edge[j]
        ed[:, m, 2] = 1.0
        mixed = np.cross(edges[:, :, None, :], ed[:, None, :, :]).reshape(k, -1, 3)
        pn = np.zeros((k, m + 1, 3))
        pn[:, :m, :2] = self.nrm[j]
        pn[:, m, 2] = 1.0
        axes = np.concatenate([faces, mixed, pn], axis=1)  # (K, A, 3)
        norm = np.linalg.norm(axes, axis=2)
        scale = np.max(np.abs(c - c[:, :1]), axis=(1, 2)) + 1.0
        usable = norm > 1e-12 * scale[:, None] ** 2
        axes = axes / np.where(usable, norm, 1.0)[:, :, None]
        proj = np.einsum("kad,kcd->kac", axes, c)
        hmin, hmax = proj.min(axis=2), proj.max(axis=2)
        flat = np.einsum("kae,kme->kam", axes[:, :, :2], self.vx[j])
        az = axes[:, :, 2]
        zlo = np.minimum(az * self.z0[j, None], az * self.z1[j, None])
        zhi = np.maximum(az * self.z0[j, None], az * self.z1[j, None])
        pmin = flat.min(axis=2) + zlo
        pmax = flat.max(axis=2) + zhi
        # faces this piece owns: touching them is not separation
        dots = np.einsum("kae,kme->kam", axes[:, :, :2], self.nrm[j])
        fc = self.face_closed[j][:, None, :]
        owned_plus = np.any(fc & (dots > 1 - 1e-9), axis=2)
        owned_plus |= self.top_closed[j][:, None] & (az > 1 - 1e-9)
        owned_minus = np.any(fc & (dots < -(1 - 1e-9)), axis=2)
        above = (hmin > pmax) | ((hmin == pmax) & ~owned_plus)
        below = (hmax < pmin) | ((hmax == pmin) & ~owned_minus)
        separated = usable & (above | below)
        return ~separated.any(axis=1)


#: Fewest segments for which :meth:`ConvexPieces.chords` looks for vertical fans.
FAN_MIN_SEGMENTS = 64

#: Fewest fans from one point for which candidates are found by angle (``_star_candidates``).
STAR_MIN_FANS = 256

#: Pieces nearer than this (m) to a star's centre are candidates of every fan.
_STAR_NEAR_M = 1e-3

#: Fans are used when there are at most this share of fans per segment.
FAN_MAX_SHARE = 0.5


#: Weights of the keys' projection that screens segments for fans (any distinct numbers).
_FAN_PROJECTION = (1.0, 0.7548776662466927, 0.5698402909980532, 0.4301597090019468, 0.3247)


def _vertical_fans(p: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool] | None:
    """Segments grouped into fans sharing one end and the x, y of the other, if worthwhile.

    Returns ``(order, first, swap)``: segments ``order[first[g]:first[g + 1]]`` form fan g;
    with ``swap`` they share q (and p's x, y), else p. None when fans would not pay.
    """
    n = p.shape[0]
    if n < FAN_MIN_SEGMENTS:
        return None
    swap = False
    if np.all(p == p[0]):
        keys = (q[:, 1], q[:, 0])
    elif np.all(q == q[0]):
        keys, swap = (p[:, 1], p[:, 0]), True
    else:
        keys = (q[:, 1], q[:, 0], p[:, 2], p[:, 1], p[:, 0])
        # one sort of a projection first: equal keys project equally, so its distinct
        # values are at most the fans (e.g. the grid's adjacency has no fans worth it)
        proj = np.sort(sum(k * w for k, w in zip(keys, _FAN_PROJECTION, strict=True)))
        if 1 + np.count_nonzero(proj[1:] != proj[:-1]) > FAN_MAX_SHARE * n:
            return None
    order = np.lexsort(keys)
    new = np.zeros(n, dtype=bool)
    new[0] = True
    for k in keys:
        ks = k[order]
        new[1:] |= ks[1:] != ks[:-1]
    first = np.nonzero(new)[0]
    if first.size > FAN_MAX_SHARE * n:
        return None
    return order, np.append(first, n), swap


def _lead_of(g: np.ndarray, key: np.ndarray, n_groups: int) -> np.ndarray:
    """Mask of the entries whose ``key`` is the largest of their group ``g`` (ties: all)."""
    best = np.full(n_groups, -np.inf)
    np.maximum.at(best, g, key)
    return key >= best[g]


def _fan_heights(
    pz: np.ndarray, lower: np.ndarray, upper: np.ndarray, z0: np.ndarray, z1: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Heights (m) of end points whose ray from height ``pz`` can be inside (z0, z1) for
    some t in the face window (lower, upper) ∩ [0, 1]: a closed interval (with margin).

    On the ray to height qz, z(t) = pz + t·(qz − pz) > z0 iff qz > pz + (z0 − pz)/t, which
    is monotone in t, so the extremes over the window are at its ends.
    """
    tl, tu = np.maximum(lower, 0.0), np.minimum(upper, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        a, b = z0 - pz, z1 - pz
        lo = np.where(a >= 0, pz + a / tu, np.where(tl > 0, pz + a / tl, -np.inf))
        hi = np.where(b >= 0, np.where(tl > 0, pz + b / tl, np.inf), pz + b / tu)
    margin = 1e-6 * (1.0 + np.abs(pz) + np.abs(z0) + np.abs(z1))
    return np.nan_to_num(lo, nan=-np.inf) - margin, np.nan_to_num(hi, nan=np.inf) + margin


def _z_window(
    pz: np.ndarray, dz: np.ndarray, zlo: np.ndarray | float, zhi: np.ndarray | float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Parameters t0, t1 ∈ [0, 1] where pz + t·dz lies in [zlo, zhi], and whether any do."""
    with np.errstate(divide="ignore", invalid="ignore"):
        ta, tb = (zlo - pz) / dz, (zhi - pz) / dz
    flat = dz == 0
    inside = (pz >= zlo) & (pz <= zhi)
    t0 = np.where(flat, np.where(inside, 0.0, 1.0), np.clip(np.minimum(ta, tb), 0.0, 1.0))
    t1 = np.where(flat, np.where(inside, 1.0, 0.0), np.clip(np.maximum(ta, tb), 0.0, 1.0))
    return t0, t1, (t1 > t0) | (flat & inside)


def _distance_to_segment(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (m) of each point x[i] from the segment a[i]–b[i]."""
    d = b - a
    dd = np.einsum("nd,nd->n", d, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.clip(np.einsum("nd,nd->n", x - a, d) / dd, 0.0, 1.0)
    t = np.where(dd > 0, t, 0.0)
    return np.linalg.norm(x - (a + t[:, None] * d), axis=1)


def _as_pairs(p: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p = np.atleast_2d(np.asarray(p, dtype=float))
    q = np.atleast_2d(np.asarray(q, dtype=float))
    p, q = np.broadcast_arrays(p, q)
    return np.ascontiguousarray(p), np.ascontiguousarray(q)
