"""A follower's path through the extended graph of eq. (4), searched without materialising it.

For the paper's UAV-1 (K = 2): nodes are (layer n, grid point q) with q ∈ N₁[n] =
R(q_BS, 2r_CC) ∩ R(q₂[n], r_CC); from (n, q) UAV-1 moves to a 26-neighbour q' in layer n
(UAV-2 waits) or in layer n + 1 (UAV-2 advances), or stays at q while UAV-2 advances. For
UAV-j of K relays the layers are the waypoints of its leaders UAV-(j+1) … UAV-K
(:class:`~prfi_ros.planning.relay_chain.Leaders`), served at (K − j)·r_CC. Edges and
weights are those of ``feasible_init.follower_path`` (``paper``: ‖q − q'‖, stays
``ZERO_WEIGHT``; ``time``: the slower UAV's step). A* with an admissible, consistent
heuristic (distance to D_j and, for ``time``, the leaders' remaining travel) expands nodes
on demand; c(q_{j+1}[n], q) is computed only for the points the search touches. Edge
validity in continuous time is checked lazily as in :func:`lazy_search.lazy_shortest_path`:
on the path found, failures removed, search repeated. The result is a shortest path (same
cost as the materialised search; among equal costs, possibly another one).
"""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Callable

import numpy as np
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from prfi_ros.planning.errors import NoValidTrajectoryError
from prfi_ros.planning.lazy_search import ZERO_WEIGHT, shortest_path
from prfi_ros.planning.memory_guard import check_memory
from prfi_ros.planning.plan_types import Deadline
from prfi_ros.planning.prepared import RequestContext
from prfi_ros.planning.relay_chain import Leaders

#: Bytes per search node held (heap entry, distance, predecessor, capacity cache entries).
BYTES_PER_SEARCH_NODE = 600.0
#: Rings of 26-neighbours whose membership is computed with a point asked for.
PREFETCH_RINGS = 2
#: Later layers (leader positions) whose membership of those points is computed with them.
PREFETCH_LAYERS = 2
#: The memory guard and the deadline are checked every this many expansions.
CHECK_EVERY = 20_000


class _Membership:
    """Lazy N_j[n] membership: c(q_{j+1}[n], q) ≥ ``serve_bps`` for q in A_j, cached per pair.

    A point asked for is computed together with the points of A_j up to
    :data:`PREFETCH_RINGS` 26-neighbour steps away (one batch of links from the layer's
    leader; the search asks for them next).
    """

    def __init__(self, ctx: RequestContext, q2: np.ndarray, a: np.ndarray, serve_bps: float):
        self.ctx, self.q2, self.a = ctx, q2, a
        self.rcc = serve_bps
        #: per leader point: 0 unknown, 1 member, -1 not (over the grid)
        self.cache: dict[int, np.ndarray] = {}

    def _state(self, centre: int) -> np.ndarray:
        state = self.cache.get(centre)
        if state is None:
            state = np.zeros(self.ctx.grid.n_points, dtype=np.int8)
            state[~self.a] = -1
            self.cache[centre] = state
        return state

    def mask(self, n: int, q: np.ndarray) -> np.ndarray:
        """Whether each grid point of ``q`` is in N_j[n]."""
        state = self._state(int(self.q2[n]))
        miss = q[state[q] == 0]
        if miss.size:
            ask = miss
            for _ in range(PREFETCH_RINGS):
                ask = _with_neighbours(self.ctx.grid.neighbour_csr, ask)
            # the same points for the next layers' leaders too, in the same batch
            centres = np.unique(self.q2[n : n + 1 + PREFETCH_LAYERS])
            ii, jj, states = [], [], []
            for c in centres.tolist():
                st = self._state(c)
                if self.ctx.capacities.cached_row(c) is not None:
                    st[ask] = np.where(self.ctx.capacities.cached_row(c)[ask] >= self.rcc, 1, -1)
                    continue
                todo = ask[st[ask] == 0]
                ii.append(np.full(todo.size, c, dtype=np.int64))
                jj.append(todo)
                states.append(st)
            if ii:
                cap = self.ctx.capacities.pairs(np.concatenate(ii), np.concatenate(jj))
                ends = np.cumsum([x.size for x in jj])
                for st, todo, part in zip(states, jj, np.split(cap, ends[:-1]), strict=True):
                    st[todo] = np.where(part >= self.rcc, 1, -1)
        return state[q] > 0

    def layer(self, n: int, q: np.ndarray) -> np.ndarray:
        """The grid points of ``q`` in N_j[n]."""
        return q[self.mask(n, q)]


def _with_neighbours(csr: tuple[np.ndarray, np.ndarray, np.ndarray], idx: np.ndarray) -> np.ndarray:
    """``idx`` and their 26-neighbours (sorted, unique)."""
    indptr, nbr, _ = csr
    lo, cnt = indptr[idx], indptr[idx + 1] - indptr[idx]
    flat = np.repeat(lo - (np.cumsum(cnt) - cnt), cnt) + np.arange(int(cnt.sum()))
    return np.unique(np.concatenate([idx, nbr[flat]]))


def tentative_path_on_demand(
    ctx: RequestContext,
    member: Callable[[RequestContext, np.ndarray], np.ndarray],
    s: int,
    targets: np.ndarray,
    deadline: Deadline,
    max_iterations: int,
    target_member: Callable[[RequestContext, np.ndarray], np.ndarray] | None = None,
) -> list[int] | None:
    """UAV-K's shortest grid path from ``s`` to the nearest ``targets`` point through the
    points where ``member(ctx, idx)`` holds (A_K), testing only the points of paths found.

    Dijkstra over the whole grid's adjacency; the points of the path found that are not
    members are removed (edges into them made infinite) and the search repeated. The
    result is a shortest path through the members (among equal ones, possibly another
    than the search over the members alone). ``s`` and the targets must be members.
    With ``target_member``, ``targets`` are candidates and only those nearest by path
    length are tested (in order of distance, then index: the goal the whole target set
    would give).
    """
    grid = ctx.grid
    full = grid.adjacency_csr
    out = np.zeros(grid.n_points, dtype=bool)
    matrix = full
    for _ in range(max_iterations):
        deadline.check("tentative path")
        if target_member is None:
            path, _ = shortest_path(matrix, s, targets & ~out)
        else:
            path = _path_to_nearest_member(ctx, matrix, s, targets & ~out, target_member)
        if path is None:
            return None
        idx = np.asarray(path, dtype=np.int64)
        ok = member(ctx, idx)
        if np.all(ok):
            return path
        out[idx[~ok]] = True
        matrix = full.copy()
        matrix.data[out[full.indices]] = np.inf
    raise NoValidTrajectoryError(None, "UAV tentative path search: did not settle")


#: Candidate targets tested per batch by :func:`_path_to_nearest_member` (doubling).
FIRST_TARGET_BATCH = 16


def _path_to_nearest_member(
    ctx: RequestContext,
    matrix,
    s: int,
    candidates: np.ndarray,
    target_member: Callable[[RequestContext, np.ndarray], np.ndarray],
) -> list[int] | None:
    """:func:`~prfi_ros.planning.lazy_search.shortest_path` to the nearest candidate that
    is a member (ties to the lowest index, as there), testing candidates nearest first."""
    dist, pred = dijkstra(matrix, directed=True, indices=s, return_predecessors=True)
    cand = np.nonzero(candidates & np.isfinite(dist))[0]
    cand = cand[np.lexsort((cand, dist[cand]))]
    start, batch = 0, FIRST_TARGET_BATCH
    while start < cand.size:
        chunk = cand[start : start + batch]
        ok = target_member(ctx, chunk)
        if np.any(ok):
            goal = int(chunk[np.argmax(ok)])
            path = [goal]
            while path[-1] != s:
                path.append(int(pred[path[-1]]))
            return path[::-1]
        start += batch
        batch *= 2
    return None


def _destinations(ctx: RequestContext, q2_last: int, a_dest: np.ndarray, need: float) -> np.ndarray:
    """D_j: grid points of B_j served from q_{j+1}[N−1] at ``need`` (sorted); for the paper's
    UAV-1, R(q_BS, 2r_CC + r) ∩ R(q₂[N−1], r_CC + r)."""
    cand = ctx.capacities.ball(ctx.grid.points[q2_last], ctx.prepared.radius_m(need))
    cand = cand[a_dest[cand]]
    if cand.size == 0:
        return cand
    row = ctx.capacities.cached_row(q2_last)
    cap = row[cand] if row is not None else ctx.capacities.pairs(np.full(cand.size, q2_last), cand)
    return cand[cap >= need]


def follower_path_on_demand(
    ctx: RequestContext,
    leaders: Leaders,
    a: np.ndarray,
    a_dest: np.ndarray,
    s: int,
    weights: str,
    deadline: Deadline,
    max_iterations: int,
) -> list[tuple[int, int]] | None:
    """UAV-j's shortest path (layer n, grid index) through eq. (4)'s graph, or None."""
    grid = ctx.grid
    q2 = leaders.lead
    n_layers = q2.size
    member = _Membership(ctx, q2, a, leaders.serve_bps)
    if not a[s] or member.layer(0, np.asarray([s])).size == 0:
        return None
    d1 = _destinations(ctx, int(q2[-1]), a_dest, leaders.dest_bps)
    if d1.size:
        d1 = d1[np.isin(d1, member.layer(n_layers - 1, d1))]
    if d1.size == 0:
        return None
    is_d1 = np.zeros(grid.n_points, dtype=bool)
    is_d1[d1] = True
    tree = cKDTree(grid.points[d1])
    d2 = leaders.steps(ctx)
    rest = np.concatenate([np.cumsum(d2[::-1])[::-1], [0.0]]) if weights == "time" else None
    h_d1 = np.full(grid.n_points, np.nan)  # distance (m) to D_j, filled as asked

    def h(n: int, q: np.ndarray) -> np.ndarray:
        miss = q[np.isnan(h_d1[q])]
        if miss.size:
            h_d1[miss] = tree.query(grid.points[miss])[0]
        return np.maximum(h_d1[q], rest[n]) if rest is not None else h_d1[q]

    invalid: set[tuple[int, int]] = set()
    valid: set[tuple[int, int]] = set()
    stage = f"UAV-{leaders.relay} path search"
    for _ in range(max_iterations):
        deadline.check(stage)
        path = _astar(ctx, member, q2, d2, s, is_d1, h, weights, invalid, deadline, leaders.relay)
        if path is None:
            return None
        nodes = [n * grid.n_points + q for n, q in path]
        edges = [(u, v) for u, v in itertools.pairwise(nodes)]
        unknown = [e for e in edges if e not in valid]
        if not unknown:
            return path
        eu = np.asarray([e[0] for e in unknown], dtype=np.int64)
        ev = np.asarray([e[1] for e in unknown], dtype=np.int64)
        npnt = grid.n_points
        pts = grid.points
        ok = leaders.edges_feasible(ctx, pts[eu % npnt], eu // npnt, pts[ev % npnt], ev // npnt)
        for e, good in zip(unknown, ok.tolist(), strict=True):
            (valid if good else invalid).add(e)
        if all(ok.tolist()):
            return path
    raise NoValidTrajectoryError(None, f"{stage}: edge checking did not settle")


def _astar(
    ctx: RequestContext,
    member: _Membership,
    q2: np.ndarray,
    d2: np.ndarray,
    s: int,
    is_d1: np.ndarray,
    h,
    weights: str,
    invalid: set[tuple[int, int]],
    deadline: Deadline,
    relay: int,
) -> list[tuple[int, int]] | None:
    grid = ctx.grid
    npnt = grid.n_points
    indptr, nbr, nlen = grid.neighbour_csr
    last = q2.size - 1
    time_w = weights == "time"
    start = s
    dist: dict[int, float] = {start: 0.0}
    pred: dict[int, int] = {start: -1}
    done: set[int] = set()
    heap = [(float(h(0, np.asarray([s]))[0]), 0.0, start)]
    pops = 0
    while heap:
        _f, g, node = heapq.heappop(heap)
        if node in done:
            continue
        done.add(node)
        n, q = divmod(node, npnt)
        if n == last and is_d1[q]:
            path = [node]
            while pred[path[-1]] >= 0:
                path.append(pred[path[-1]])
            return [divmod(x, npnt) for x in reversed(path)]
        pops += 1
        if pops % CHECK_EVERY == 0:
            deadline.check(f"UAV-{relay} path search")
            check_memory(
                "flight_grid",
                len(dist) * BYTES_PER_SEARCH_NODE,
                f"UAV-{relay}'s extended-graph search ({q2.size} layers, {len(dist):,} nodes held)",
                ctx.prepared.memory_limit_bytes,
            )
        lo, hi = indptr[q], indptr[q + 1]
        nb, ln = nbr[lo:hi], nlen[lo:hi]
        # within layer n (the leaders wait), then to layer n + 1 (they advance; or stay)
        keep = member.mask(n, nb)
        j0 = nb[keep]
        w0 = np.maximum(ln[keep], ZERO_WEIGHT)
        vs, ws, hs = [n * npnt + j0], [w0], [h(n, j0)]
        if n < last:
            cand = np.append(nb, q)
            keep = member.mask(n + 1, cand)
            j1 = cand[keep]
            w1 = np.append(ln, 0.0)[keep]
            if time_w:
                w1 = np.maximum(w1, d2[n])
            vs.append((n + 1) * npnt + j1)
            ws.append(np.maximum(w1, ZERO_WEIGHT))
            hs.append(h(n + 1, j1))
        gv_all = g + np.concatenate(ws)
        for v, gv, hv in zip(
            np.concatenate(vs).tolist(), gv_all.tolist(), np.concatenate(hs).tolist(), strict=True
        ):
            if v in done or (invalid and (node, v) in invalid):
                continue
            if gv < dist.get(v, np.inf):
                dist[v] = gv
                pred[v] = node
                heapq.heappush(heap, (gv + hv, gv, v))
    return None
