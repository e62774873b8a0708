"""The flight grid F̄_G: a regular 3-D grid of points in F̄ with 26-neighbour adjacency.

A grid point is enabled when it lies in F̄ with obstacles and no-fly zones taken as closed
boxes (points on a footprint's boundary are disabled, as in the authors' code). Two enabled
points are adjacent when their indices differ by at most one along every axis and the
straight segment between them crosses no obstacle or no-fly interior.

>>> from prfi_ros.planning.scene_loader import load_scene
>>> grid = FlightGrid(load_scene("paper_city"))
>>> grid.counts, grid.n_points, grid.h_max
((12, 12, 8), 789, 43.75)
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cached_property

import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

from prfi_ros.planning.errors import ConfigError
from prfi_ros.planning.memory_guard import check_memory, grid_bytes, memory_limit_bytes
from prfi_ros.planning.scene import Scene

#: Points (or segments) per call of the scene's point and segment tests.
POINT_CHUNK = 50_000

#: ``memory_check(n_all, n_upper)``: raises before a grid of ``n_all`` slots (at most
#: ``n_upper`` of them between the fly heights) is allocated if it would not fit.
MemoryCheck = Callable[[int, int], None]


def default_memory_check(n_all: int, n_upper: int) -> None:
    """The grid alone against half the physical memory (field ``flight_grid``)."""
    check_memory(
        "flight_grid",
        grid_bytes(n_all, n_upper, 0.0, 0),
        f"up to {n_upper:,} flight-grid points",
        memory_limit_bytes(None),
    )


def grid_layout(
    scene: Scene,
    counts: tuple[int, int, int] | None = None,
    spacing: tuple[float, float, float] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Points per axis and step (m) of the grid from ``counts`` or ``spacing`` (scene's if none)."""
    lo = np.asarray(scene.region_lo)
    extent = np.asarray(scene.region_hi) - lo
    if counts is None and spacing is None:
        counts, spacing = scene.grid.counts, scene.grid.spacing
    if counts is not None:
        n = np.asarray(counts, dtype=int)
        if n.shape != (3,) or np.any(n < 2):
            raise ConfigError("flight_grid.counts", f"need 3 counts >= 2, got {counts}")
        return n, extent / n
    step = np.asarray(spacing, dtype=float)
    if step.shape != (3,) or np.any(step <= 0):
        raise ConfigError("flight_grid.spacing", f"need 3 positive metres, got {spacing}")
    n = np.floor(extent / step + 1e-9).astype(int)
    if np.any(n < 2):
        raise ConfigError("flight_grid.spacing", f"spacing {spacing} too coarse")
    return n, step


def upper_point_count(scene: Scene, n: np.ndarray, step: np.ndarray) -> int:
    """Grid points between the fly heights (columns × levels): the enabled ones at most."""
    z0 = scene.region_lo[2]
    first = max(0, int(np.ceil((scene.min_fly_height - z0) / step[2] - 1e-9)))
    last = min(int(n[2]) - 1, int(np.floor((scene.max_fly_height - z0) / step[2] + 1e-9)))
    return int(n[0]) * int(n[1]) * max(0, last - first + 1)


def check_grid_memory(
    scene: Scene,
    counts: tuple[int, int, int] | None = None,
    spacing: tuple[float, float, float] | None = None,
    memory_check: MemoryCheck = default_memory_check,
) -> int:
    """Run ``memory_check`` on the grid a scene asks for, without building it; its size bound."""
    n, step = grid_layout(scene, counts, spacing)
    upper = upper_point_count(scene, n, step)
    memory_check(int(np.prod(n.astype(float))), upper)
    return upper


def _enabled_layout(
    scene: Scene, n: np.ndarray, step: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(all index triples, all points (m), enabled mask) of the grid ``n`` × ``step``."""
    lo = np.asarray(scene.region_lo)
    ii, jj, kk = np.meshgrid(*[np.arange(c) for c in n], indexing="ij")
    all_index = np.stack([ii.ravel(), jj.ravel(), kk.ravel()], axis=1)
    all_points = lo + all_index * step
    # in chunks: a point test may hold (points × solids) temporaries
    enabled = np.concatenate(
        [
            scene.in_flight_region(all_points[c : c + POINT_CHUNK], closed_obstacles=True)
            for c in range(0, all_points.shape[0], POINT_CHUNK)
        ]
    )
    return all_index, all_points, enabled


def grid_points(
    scene: Scene,
    counts: tuple[int, int, int] | None = None,
    spacing: tuple[float, float, float] | None = None,
    memory_check: MemoryCheck | None = default_memory_check,
) -> np.ndarray:
    """The enabled points (n, 3) m of :class:`FlightGrid` (same order), without its adjacency."""
    n, step = grid_layout(scene, counts, spacing)
    if memory_check is not None:
        memory_check(int(np.prod(n.astype(float))), upper_point_count(scene, n, step))
    _, all_points, enabled = _enabled_layout(scene, n, step)
    return all_points[enabled]


class FlightGrid:
    """Enabled grid points (``points``, (n,3) m) and their adjacency (``adj_*`` arrays)."""

    def __init__(
        self,
        scene: Scene,
        counts: tuple[int, int, int] | None = None,
        spacing: tuple[float, float, float] | None = None,
        memory_check: MemoryCheck | None = default_memory_check,
    ) -> None:
        self.scene = scene
        lo = np.asarray(scene.region_lo)
        n, step = grid_layout(scene, counts, spacing)
        #: enabled points at most: the grid columns times the levels between the fly heights
        self.n_upper = upper_point_count(scene, n, step)
        if memory_check is not None:
            memory_check(int(np.prod(n.astype(float))), self.n_upper)
        self.counts: tuple[int, int, int] = tuple(int(v) for v in n)  # type: ignore[assignment]
        self.spacing: tuple[float, float, float] = tuple(float(v) for v in step)  # type: ignore[assignment]
        self.axes = [lo[a] + step[a] * np.arange(n[a]) for a in range(3)]
        self._all_index, all_points, enabled = _enabled_layout(scene, n, step)
        self.enabled_mask = enabled.reshape(tuple(n))
        self.points: np.ndarray = all_points[enabled]
        self.index3: np.ndarray = self._all_index[enabled]
        self.n_points = int(self.points.shape[0])
        if self.n_points == 0:
            raise ConfigError("flight_grid", "no grid point lies in the flight region")
        full_to_enabled = np.full(int(np.prod(n)), -1, dtype=np.int64)
        full_to_enabled[np.nonzero(enabled)[0]] = np.arange(self.n_points)
        self._full_to_enabled = full_to_enabled.reshape(tuple(n))
        self._build_adjacency()

    # ------------------------------------------------------------------ adjacency
    def _build_adjacency(self) -> None:
        n = np.asarray(self.counts)
        src, dst = [], []
        offsets = [
            (a, b, c)
            for a in (-1, 0, 1)
            for b in (-1, 0, 1)
            for c in (-1, 0, 1)
            if (a, b, c) > (0, 0, 0)
        ]
        for off in offsets:
            nb = self.index3 + np.asarray(off)
            ok = np.all((nb >= 0) & (nb < n), axis=1)
            j = np.full(self.n_points, -1)
            j[ok] = self._full_to_enabled[nb[ok, 0], nb[ok, 1], nb[ok, 2]]
            good = j >= 0
            s_off, d_off = np.nonzero(good)[0], j[good]
            # per offset and in chunks (same segments, same order; bounded temporaries)
            free = np.concatenate(
                [
                    ~self.scene.segments_blocked_flight(
                        self.points[s_off[c : c + POINT_CHUNK]],
                        self.points[d_off[c : c + POINT_CHUNK]],
                    )
                    for c in range(0, s_off.size, POINT_CHUNK)
                ]
                or [np.zeros(0, dtype=bool)]
            )
            src.append(s_off[free])
            dst.append(d_off[free])
        s = np.concatenate(src)
        d = np.concatenate(dst)
        length = np.linalg.norm(self.points[s] - self.points[d], axis=1)
        #: directed adjacency (both directions) with edge lengths in metres
        self.adj_src = np.concatenate([s, d])
        self.adj_dst = np.concatenate([d, s])
        self.adj_len = np.concatenate([length, length])

    @cached_property
    def neighbour_csr(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(indptr, neighbour index, edge length in m) of the directed adjacency, by source."""
        order = np.argsort(self.adj_src, kind="stable")
        indptr = np.searchsorted(self.adj_src[order], np.arange(self.n_points + 1))
        return indptr, self.adj_dst[order], self.adj_len[order]

    @cached_property
    def adjacency_csr(self) -> sparse.csr_matrix:
        """The whole grid's :meth:`adjacency_matrix` (kept; do not modify it)."""
        return self.adjacency_matrix()

    def adjacency_matrix(self, node_mask: np.ndarray | None = None) -> sparse.csr_matrix:
        """Sparse (n, n) matrix of edge lengths (m), keeping edges between masked nodes."""
        keep = np.ones(self.adj_src.shape, dtype=bool)
        if node_mask is not None:
            keep = node_mask[self.adj_src] & node_mask[self.adj_dst]
        return sparse.csr_matrix(
            (self.adj_len[keep], (self.adj_src[keep], self.adj_dst[keep])),
            shape=(self.n_points, self.n_points),
        )

    # ------------------------------------------------------------------ lifting
    @cached_property
    def h_max(self) -> float:
        """Height (m) of the lowest grid level above every obstacle (top level if none)."""
        levels = self.axes[2]
        above = levels[levels > self.scene.tallest_obstacle_m + 1e-9]
        return float(above[0]) if above.size else float(levels[-1])

    @cached_property
    def up(self) -> np.ndarray:
        """Index of the enabled point one level above each point, or -1."""
        out = np.full(self.n_points, -1, dtype=np.int64)
        i, j, k = self.index3.T
        ok = k + 1 < self.counts[2]
        out[ok] = self._full_to_enabled[i[ok], j[ok], k[ok] + 1]
        return out

    def lift(self, indices: np.ndarray) -> np.ndarray:
        """The paper's L(q): one level up if that stays at or below h_max, else q itself.

        A point whose upper neighbour is disabled (e.g. a no-fly zone) is not lifted.
        """
        idx = np.asarray(indices, dtype=np.int64)
        up = self.up[idx]
        z_up = self.points[idx, 2] + self.spacing[2]
        ok = (up >= 0) & (z_up <= self.h_max + 1e-9)
        return np.where(ok, up, idx)

    # ------------------------------------------------------------------ lookups
    @cached_property
    def kdtree(self) -> cKDTree:
        """KD-tree over the enabled points."""
        return cKDTree(self.points)

    def nearest(self, points: np.ndarray) -> np.ndarray:
        """Index of the enabled grid point nearest to each (N,3) point."""
        _, idx = self.kdtree.query(np.atleast_2d(np.asarray(points, dtype=float)))
        return np.asarray(idx, dtype=np.int64)
