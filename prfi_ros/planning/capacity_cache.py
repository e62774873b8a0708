"""Grid-to-grid capacities computed lazily, with a bounded cache of rows (bit/s).

:class:`GridCapacities` answers c(q_i, q_j) for enabled grid points without an N × N
matrix: pairs are computed on demand with the channel; whole rows c(q_i, ·) are kept in a
least-recently-used cache bounded in bytes. A small grid (at most ``dense_max_points``)
is computed in full once instead (the upper triangle, as one matrix that the cache
holds), which is faster for the paper's 789 points than any lazy scheme.

Every pair is evaluated with the lower grid index first, ``capacity(q_min, q_max)``, and a
point with itself has infinite capacity, so every value is the one the all-pairs matrix
held, bit for bit.

On the free-space channels capacity never exceeds the free-space value c(d), which
decreases with distance, so R(q, r) lies in the ball of radius c⁻¹(r) around q
(:meth:`GridCapacities.ball`).
"""

from __future__ import annotations

import threading
from collections import OrderedDict

import numpy as np
from scipy.spatial import cKDTree

from prfi_ros.planning.channels import Channel

#: Pairs per channel call (bounds the temporary memory of one evaluation).
PAIR_CHUNK = 200_000

#: Source-target pairs evaluated per batch when growing a set R(q, r, r′).
REACH_BATCH_PAIRS = 50_000

#: Nearest sources tried for each target before trying every source.
REACH_NEAREST = 8

#: KD-trees over source sets kept for :meth:`GridCapacities.reach` (the last ones asked).
SOURCE_TREES_KEPT = 4

#: Default bound of the row cache (MB).
DEFAULT_CACHE_MB = 256.0

#: Default grid size up to which all pairs are computed at preparation.
DEFAULT_DENSE_MAX_POINTS = 2000


class GridCapacities:
    """Capacities (bit/s) between the (N, 3) grid ``points`` (m) under ``channel``."""

    def __init__(
        self,
        channel: Channel,
        points: np.ndarray,
        kdtree: cKDTree,
        cache_bytes: float = DEFAULT_CACHE_MB * 1e6,
        dense_max_points: int = DEFAULT_DENSE_MAX_POINTS,
    ) -> None:
        self.channel = channel
        self.points = points
        self.kdtree = kdtree
        self.n = int(points.shape[0])
        self.cache_bytes = float(cache_bytes)
        self.max_rows = int(max(0, self.cache_bytes // (8 * max(self.n, 1))))
        self._rows: OrderedDict[int, np.ndarray] = OrderedDict()
        self._lock = threading.Lock()
        self._trees: OrderedDict[bytes, cKDTree] = OrderedDict()
        self.pairs_computed = 0
        #: (N, N) matrix when the grid is small enough to compute in full, else None
        self.dense: np.ndarray | None = None
        if self.n <= dense_max_points and self.max_rows >= self.n:
            self.dense = self._all_pairs()
        lo, hi = points.min(axis=0), points.max(axis=0)
        #: largest distance (m) between two grid points (at most)
        self.diameter_m = float(np.linalg.norm(hi - lo))

    # ------------------------------------------------------------------ evaluation
    def _all_pairs(self) -> np.ndarray:
        n = self.n
        iu, ju = np.triu_indices(n, k=1)
        cap = np.empty(iu.size)
        pts = self.points
        for s in range(0, iu.size, PAIR_CHUNK):
            e = min(iu.size, s + PAIR_CHUNK)
            cap[s:e] = self.channel.capacity(pts[iu[s:e]], pts[ju[s:e]])
        self.pairs_computed += int(iu.size)
        matrix = np.full((n, n), np.inf)
        matrix[iu, ju] = cap
        matrix[ju, iu] = cap
        return matrix

    def _evaluate(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """c(q_i, q_j) for index arrays, lower index first; inf where i == j."""
        lo = np.minimum(i, j)
        hi = np.maximum(i, j)
        out = np.full(lo.size, np.inf)
        todo = np.nonzero(lo != hi)[0]
        for s in range(0, todo.size, PAIR_CHUNK):
            t = todo[s : s + PAIR_CHUNK]
            out[t] = self.channel.capacity(self.points[lo[t]], self.points[hi[t]])
        self.pairs_computed += int(todo.size)
        return out

    # ------------------------------------------------------------------ queries
    def pairs(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """c(q_i[m], q_j[m]) for equal-length index arrays (inf where i == j)."""
        i = np.asarray(i, dtype=np.int64).reshape(-1)
        j = np.asarray(j, dtype=np.int64).reshape(-1)
        if self.dense is not None:
            return self.dense[i, j]
        return self._evaluate(i, j)

    def row(self, i: int) -> np.ndarray:
        """c(q_i, q) for every grid point q, from the cache or computed and cached."""
        if self.dense is not None:
            return self.dense[i]
        i = int(i)
        with self._lock:
            cached = self._rows.get(i)
            if cached is not None:
                self._rows.move_to_end(i)
                return cached
        row = self._evaluate(np.full(self.n, i, dtype=np.int64), np.arange(self.n))
        row.flags.writeable = False
        with self._lock:
            if self.max_rows > 0:
                self._rows[i] = row
                while len(self._rows) > self.max_rows:
                    self._rows.popitem(last=False)
        return row

    def cached_row(self, i: int) -> np.ndarray | None:
        """The row of grid point ``i`` if it is at hand (dense or cached), else None."""
        if self.dense is not None:
            return self.dense[i]
        with self._lock:
            return self._rows.get(int(i))

    def block(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """(len(rows), len(cols)) capacities; cached rows are reused, the rest computed."""
        rows = np.asarray(rows, dtype=np.int64).reshape(-1)
        cols = np.asarray(cols, dtype=np.int64).reshape(-1)
        if self.dense is not None:
            return self.dense[np.ix_(rows, cols)]
        out = np.empty((rows.size, cols.size))
        missing = []
        for r, i in enumerate(rows):
            cached = self.cached_row(int(i))
            if cached is None:
                missing.append(r)
            else:
                out[r] = cached[cols]
        if missing:
            m = np.asarray(missing)
            ii = np.repeat(rows[m], cols.size)
            jj = np.tile(cols, m.size)
            out[m] = self._evaluate(ii, jj).reshape(m.size, cols.size)
        return out

    def ball(self, centres: np.ndarray, radius_m: float) -> np.ndarray:
        """Grid indices within ``radius_m`` of any of the (M, 3) ``centres`` (sorted)."""
        centres = np.atleast_2d(np.asarray(centres, dtype=float))
        if not np.isfinite(radius_m) or centres.shape[0] == 0:
            return np.arange(self.n) if centres.shape[0] else np.zeros(0, dtype=np.int64)
        hits = self.kdtree.query_ball_point(centres, radius_m * (1 + 1e-9) + 1e-9)
        if centres.shape[0] == 1:
            return np.sort(np.asarray(hits[0], dtype=np.int64))
        mask = np.zeros(self.n, dtype=bool)
        for h in hits:
            mask[h] = True
        return np.nonzero(mask)[0]

    def tree_of(self, src: np.ndarray) -> cKDTree:
        """KD-tree over the grid points ``src`` (indices; the last few trees are kept)."""
        key = np.asarray(src, dtype=np.int64).tobytes()
        with self._lock:
            tree = self._trees.get(key)
            if tree is not None:
                self._trees.move_to_end(key)
                return tree
        tree = cKDTree(self.points[src])
        with self._lock:
            self._trees[key] = tree
            while len(self._trees) > SOURCE_TREES_KEPT:
                self._trees.popitem(last=False)
        return tree

    def reach(
        self,
        sources: np.ndarray,
        threshold_bps: float,
        radius_m: float,
        targets: np.ndarray | None = None,
    ) -> np.ndarray:
        """Mask of the grid points q (among ``targets``) with c(s, q) >= threshold for some s.

        ``sources`` is a boolean mask; ``radius_m`` bounds the distance of such a pair
        (c⁻¹(threshold) on the free-space channels). This is the paper's R(q_BS, r, r′)
        when ``sources`` is R(q_BS, r). A source reaches itself (infinite capacity).
        Exact: a target is dropped only after every source within the radius failed.
        """
        src = np.nonzero(sources)[0]
        tgt = np.ones(self.n, dtype=bool) if targets is None else np.asarray(targets, dtype=bool)
        out = np.zeros(self.n, dtype=bool)
        if src.size == 0:
            return out
        if self.dense is not None:
            return np.any(self.dense[src] >= threshold_bps, axis=0) & tgt
        out[src] = True
        out &= tgt
        todo = tgt & ~out
        limited = bool(np.isfinite(radius_m) and radius_m < self.diameter_m)
        r_pad = radius_m * (1 + 1e-9) + 1e-9 if limited else np.inf
        if limited and np.any(todo):
            cols = np.nonzero(todo)[0]
            dist, _ = self.tree_of(src).query(self.points[cols], distance_upper_bound=r_pad)
            todo[cols[~np.isfinite(dist)]] = False
        if not np.any(todo):
            return out
        # First each target's nearest sources (most likely in sight, and short links)...
        cols = np.nonzero(todo)[0]
        k_near = min(src.size, REACH_NEAREST)
        dist, nn = self.tree_of(src).query(self.points[cols], k=k_near, distance_upper_bound=r_pad)
        dist, nn = dist.reshape(cols.size, k_near), nn.reshape(cols.size, k_near)
        for r in range(k_near):
            live = todo[cols] & np.isfinite(dist[:, r])
            if not np.any(live):
                continue
            jj = cols[live]
            hit = jj[self._evaluate(src[nn[live, r]], jj) >= threshold_bps]
            out[hit] = True
            todo[hit] = False
        # ... then every source for what is left (sources with a row at hand first, then
        # the highest, which see the most).
        with self._lock:
            held = np.fromiter(self._rows.keys(), dtype=np.int64, count=len(self._rows))
        have = np.isin(src, held)
        order = np.lexsort((src, -self.points[src, 2], ~have))
        src, have = src[order], have[order]
        n_have = int(have.sum())
        for s in src[:n_have]:
            if not np.any(todo):
                return out
            cols = np.nonzero(todo)[0]
            row = self.cached_row(int(s))  # None if another plan's rows pushed it out
            vals = row[cols] if row is not None else self._evaluate(np.full(cols.size, s), cols)
            hit = cols[vals >= threshold_bps]
            out[hit] = True
            todo[hit] = False
        start = n_have
        while start < src.size and np.any(todo):
            cols = np.nonzero(todo)[0]
            batch = src[start : start + max(1, REACH_BATCH_PAIRS // cols.size)]
            start += batch.size
            ii = np.repeat(batch, cols.size)
            jj = np.tile(cols, batch.size)
            if limited:
                near = np.linalg.norm(self.points[ii] - self.points[jj], axis=1) <= r_pad
                ii, jj = ii[near], jj[near]
            hit = jj[self._evaluate(ii, jj) >= threshold_bps]
            out[hit] = True
            todo[hit] = False
        return out

    @property
    def cached_rows(self) -> int:
        """Rows held in the cache (N for a dense grid)."""
        return self.n if self.dense is not None else len(self._rows)
