"""The probabilistic roadmap in Q-space (paper Sec. III-C).

Nodes are CPs; each is joined to its ``neighbours`` nearest under the metric
max_k ‖q_k − q'_k‖ (the distance the slowest UAV flies; divided by v_max it is the travel
time). Edges are straight lines in Q-space, checked lazily: a shortest path from the start
CP to any destination CP is sought, the unchecked edges on it are checked (obstacles and
no-fly zones exactly, rates at intermediate CPs), failures are removed and the search is
repeated. The result equals the shortest path over the fully checked graph.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prfi_ros.planning.errors import NoValidTrajectoryError
from prfi_ros.planning.lazy_search import LazyGraph, lazy_shortest_path
from prfi_ros.planning.plan_types import Deadline
from prfi_ros.planning.prepared import RequestContext, path_cost_s

#: Rows of the distance matrix computed at once (bounds memory for large C).
_ROW_CHUNK = 256


def config_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """max_k ‖a_k − b_k‖ (m) between (..., K, 3) configurations."""
    return np.linalg.norm(np.asarray(a) - np.asarray(b), axis=-1).max(axis=-1)


def unique_ints(keys: np.ndarray) -> np.ndarray:
    """Sorted distinct values of an integer array (sort-based; faster than np.unique here)."""
    k = np.sort(keys)
    if k.size == 0:
        return k
    keep = np.empty(k.size, dtype=bool)
    keep[0] = True
    np.not_equal(k[1:], k[:-1], out=keep[1:])
    return k[keep]


def _squared_config_distances(configs: np.ndarray, rows: slice) -> np.ndarray:
    """max_k ‖q_k − q'_k‖² between configs[rows] and all configs (m², no square roots).

    Coordinate differences are formed directly (no |a|² + |b|² − 2a·b cancellation, no
    multi-threaded BLAS contending with other processes).
    """
    sub = configs[rows]
    out = np.zeros((sub.shape[0], configs.shape[0]))
    acc = np.empty_like(out)
    tmp = np.empty_like(out)
    for k in range(configs.shape[1]):
        acc.fill(0.0)
        for c in range(3):
            np.subtract(sub[:, None, k, c], configs[None, :, k, c], out=tmp)
            np.multiply(tmp, tmp, out=tmp)
            acc += tmp
        np.maximum(out, acc, out=out)
    return out


def nearest_neighbour_edges(
    configs: np.ndarray, neighbours: int, deadline: Deadline | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Undirected kNN edges (i < j) under the max-over-UAVs Euclidean metric.

    ``deadline`` is checked between row chunks, so a large roadmap honours the time budget.
    """
    m = configs.shape[0]
    kk = min(neighbours, m - 1)
    if kk <= 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    rows, cols = [], []
    chunk = max(_ROW_CHUNK, 4_000_000 // max(m, 1))
    for start in range(0, m, chunk):
        if deadline is not None:
            deadline.check("roadmap nearest neighbours")
        stop = min(m, start + chunk)
        d = _squared_config_distances(configs, slice(start, stop))
        d[np.arange(stop - start), np.arange(start, stop)] = np.inf
        nn = np.argpartition(d, kk - 1, axis=1)[:, :kk]
        rows.append(np.repeat(np.arange(start, stop), kk))
        cols.append(nn.ravel())
    i = np.concatenate(rows)
    j = np.concatenate(cols)
    lo, hi = np.minimum(i, j), np.maximum(i, j)
    key = unique_ints(lo * m + hi)
    return key // m, key % m


@dataclass
class RoadmapResult:
    """The waypoint sequence found (node indices and CPs) and its cost (s)."""

    path: list[int]
    configs: np.ndarray
    cost_s: float
    n_nodes: int
    n_edges: int


def roadmap_shortest_path(
    ctx: RequestContext,
    nodes: np.ndarray,
    neighbours: int,
    deadline: Deadline,
    known_valid: list[tuple[int, int]] | None = None,
    max_iterations: int = 1000,
) -> RoadmapResult:
    """Shortest valid path from node 0 (the start CP) to a destination CP.

    ``nodes`` are (M, K) grid indices (-1: at the BS); ``known_valid`` lists edges already
    known to be flyable (PRFI's T_W^V), which are added to the graph.
    """
    configs = ctx.positions(nodes)
    m = configs.shape[0]
    i, j = nearest_neighbour_edges(configs, neighbours, deadline)
    forced = np.asarray(known_valid or [], dtype=np.int64).reshape(-1, 2)
    if forced.size:
        fi, fj = forced.min(axis=1), forced.max(axis=1)
        key = unique_ints(np.concatenate([i * m + j, fi * m + fj]))
        i, j = key // m, key % m
    w = config_distance(configs[i], configs[j])
    u = np.concatenate([i, j])
    v = np.concatenate([j, i])
    graph = LazyGraph(m, u, v, np.concatenate([w, w]))
    for a, b in forced:
        graph.state[graph.edge_ids([int(a), int(b)])] = 1
        graph.state[graph.edge_ids([int(b), int(a)])] = 1
    targets = ctx.is_destination(nodes)

    def check(eu: np.ndarray, ev: np.ndarray) -> np.ndarray:
        return ctx.edges_feasible(configs[eu], configs[ev])

    path, _ = lazy_shortest_path(
        graph, 0, targets, check, deadline, max_iterations, "roadmap search"
    )
    if path is None:
        raise NoValidTrajectoryError(
            None, f"the roadmap of {m} CPs has no valid path from the BS to a destination CP"
        )
    return RoadmapResult(
        path=path,
        configs=configs[path],
        cost_s=path_cost_s(configs[path], ctx.v_max_mps),
        n_nodes=m,
        n_edges=int(i.size),
    )
