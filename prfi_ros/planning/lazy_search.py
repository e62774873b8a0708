"""Shortest paths with lazily checked edges (Dijkstra from ``scipy.sparse.csgraph``).

A :class:`LazyGraph` holds candidate edges whose validity is unknown until a path uses
them. :func:`lazy_shortest_path` searches, checks (in one batch) the unknown edges on the
path found, marks the failures invalid and searches again, until the path is made of
valid edges only. The result is the shortest path over the valid edges, exactly as if
every edge had been checked first, for a fraction of the checks.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import dijkstra

from prfi_ros.planning.errors import NoValidTrajectoryError
from prfi_ros.planning.plan_types import Deadline

#: Weight given to zero-length edges (scipy ignores explicit zeros in sparse graphs).
ZERO_WEIGHT = 1e-9


def shortest_path(
    matrix: sparse.csr_matrix, source: int, targets: np.ndarray
) -> tuple[list[int] | None, float]:
    """Shortest path from ``source`` to the nearest node with ``targets`` True, and its cost."""
    dist, pred = dijkstra(matrix, directed=True, indices=source, return_predecessors=True)
    cand = np.nonzero(targets & np.isfinite(dist))[0]
    if cand.size == 0:
        return None, np.inf
    goal = int(cand[np.argmin(dist[cand])])
    path = [goal]
    while path[-1] != source:
        path.append(int(pred[path[-1]]))
    return path[::-1], float(dist[goal])


class LazyGraph:
    """A directed graph whose edges are checked (in batches) only when a path uses them."""

    def __init__(self, n_nodes: int, u: np.ndarray, v: np.ndarray, w: np.ndarray) -> None:
        self.n = n_nodes
        self.u, self.v = u.astype(np.int64), v.astype(np.int64)
        self.w = np.maximum(w, ZERO_WEIGHT)
        self.state = np.zeros(u.size, dtype=np.int8)  # 0 unknown, 1 valid, -1 invalid
        key = self.u * n_nodes + self.v
        self._order = np.argsort(key)
        self._sorted_keys = key[self._order]
        # The CSR structure of every edge, built once; an invalid edge's weight becomes inf
        # (Dijkstra never relaxes through it, as if it were absent). With a repeated edge
        # the matrix is built from the valid edges each time instead (weights summed).
        self._unique = bool(np.all(np.diff(self._sorted_keys) > 0))
        if self._unique:
            index = np.int32 if max(n_nodes, u.size) < 2**31 - 1 else np.int64
            counts = np.bincount(self.u, minlength=n_nodes)
            self._indptr = np.concatenate([[0], np.cumsum(counts)]).astype(index)
            self._indices = self.v[self._order].astype(index)
            self._data = self.w[self._order]
            self._pos = np.empty(u.size, dtype=np.int64)
            self._pos[self._order] = np.arange(u.size)

    def edge_ids(self, path: list[int]) -> np.ndarray:
        """Indices of the edges along ``path``."""
        p = np.asarray(path, dtype=np.int64)
        keys = p[:-1] * self.n + p[1:]
        pos = np.searchsorted(self._sorted_keys, keys)
        return self._order[pos]

    def matrix(self) -> sparse.csr_matrix:
        """CSR matrix of the edges not known to be invalid (inf weights for invalid ones)."""
        if self._unique:
            data = self._data.copy()
            data[self._pos[self.state < 0]] = np.inf
            out = sparse.csr_matrix(
                (data, self._indices, self._indptr), shape=(self.n, self.n), copy=False
            )
            out.has_sorted_indices = True
            return out
        keep = self.state >= 0
        return sparse.csr_matrix(
            (self.w[keep], (self.u[keep], self.v[keep])), shape=(self.n, self.n)
        )


def lazy_shortest_path(
    graph: LazyGraph,
    source: int,
    targets: np.ndarray,
    check: Callable[[np.ndarray, np.ndarray], np.ndarray],
    deadline: Deadline,
    max_iterations: int,
    stage: str,
) -> tuple[list[int] | None, float]:
    """Shortest valid path: search, check the unknown edges on it, drop failures, repeat."""
    for _ in range(max_iterations):
        deadline.check(stage)
        path, cost = shortest_path(graph.matrix(), source, targets)
        if path is None or len(path) < 2:
            return path, cost
        ids = graph.edge_ids(path)
        unknown = ids[graph.state[ids] == 0]
        if unknown.size == 0:
            return path, cost
        ok = check(graph.u[unknown], graph.v[unknown])
        graph.state[unknown] = np.where(ok, 1, -1)
        if np.all(ok):
            return path, cost
    raise NoValidTrajectoryError(None, f"{stage}: edge checking did not settle")
