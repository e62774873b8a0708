"""PRFI's feasible initialisation T_W^V (paper Sec. III-A), for one or two relays.

With two relays: the tentative path of UAV-2 is the shortest grid path (Dijkstra over
N₂ = R(q_BS, 2r_CC, r_CC)) from the take-off point to the nearest point of D₂; UAV-1's path
is a shortest path through the extended, time-indexed graph of eq. (4), where UAV-2 may wait
while UAV-1 moves; if there is none, UAV-2's path is lifted (L(q) = q + δz up to h_max) and
UAV-1 is planned again. With one relay the tentative path itself is T_W^V.

Both UAVs take off from the BS (or the region's ground point nearest a BS outside the
region) and fly straight to the take-off grid point (the nearest
point of R(q_BS, K·r_CC) whose straight climb is clear). Every step of T_W^V is checked in
continuous time (lazily, on the shortest path found, edges failing are removed and the
search repeated), so T_W^V is a valid trajectory, not only valid at its waypoints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prfi_ros.planning.errors import NoValidTrajectoryError, UnreachableRateError
from prfi_ros.planning.extended_search import uav1_path_on_demand
from prfi_ros.planning.lazy_search import LazyGraph, lazy_shortest_path, shortest_path
from prfi_ros.planning.memory_guard import BYTES_PER_EXTENDED_EDGE, check_memory
from prfi_ros.planning.plan_types import Deadline
from prfi_ros.planning.prepared import RequestContext, limiting_hop_message

#: Extended graphs with more (layer, point) nodes are searched on demand, not built.
ON_DEMAND_MIN_NODES = 200_000


@dataclass
class FeasibleInit:
    """T_W^V: ``nodes`` (Ñ, K) grid indices (row 0 is the BS, -1) and their positions."""

    nodes: np.ndarray
    configs: np.ndarray
    lifts: int
    uav2_path: np.ndarray
    takeoff: int


def takeoff_point(ctx: RequestContext, allowed: np.ndarray) -> int:
    """The grid point the UAVs climb to from take-off: nearest allowed one with a clear climb."""
    cand = np.nonzero(allowed)[0]
    if cand.size == 0:
        raise UnreachableRateError(
            "bs",
            f"no flight-grid point has {ctx.thr_feasible[0]:.4g} bit/s from the BS "
            f"({ctx.relays} × r_CC): the BS→UAV-1 hop limits it",
        )
    order = cand[np.argsort(np.linalg.norm(ctx.grid.points[cand] - ctx.launch, axis=1))]
    k = ctx.relays
    for start in range(0, order.size, 16):
        chunk = order[start : start + 16]
        a = np.broadcast_to(ctx.launch, (chunk.size, k, 3))
        b = np.repeat(ctx.grid.points[chunk][:, None, :], k, axis=1)
        ok = ctx.edges_feasible(a, b)
        if np.any(ok):
            return int(chunk[np.argmax(ok)])
    raise NoValidTrajectoryError("bs", "no clear straight climb from the BS to the flight grid")


def _uav2_tentative_path(ctx: RequestContext, n2: np.ndarray, d2: np.ndarray, s: int) -> list[int]:
    grid = ctx.grid
    path, _ = shortest_path(grid.adjacency_matrix(n2), s, d2)
    if path is None:
        raise NoValidTrajectoryError(
            None,
            "UAV-2 cannot reach any destination grid point through N2 "
            "(points a UAV-1 position with r_CC can serve)",
        )
    return path


def _uav1_path(
    ctx: RequestContext,
    q2: np.ndarray,
    a: np.ndarray,
    a_dest: np.ndarray,
    s: int,
    weights: str,
    deadline: Deadline,
    max_iterations: int,
) -> list[tuple[int, int]] | None:
    """UAV-1's path through the extended graph: a list of (layer n, grid index).

    UAV-1 is always in R(q_BS, 2r_CC) (``a``), so the graph is built over those points
    only, numbered in grid order (the same graph and search as over the whole grid).
    Above ``ON_DEMAND_MIN_NODES`` layer × point nodes the graph is searched without
    being built (:mod:`extended_search`; same costs, ties possibly broken otherwise).
    """
    grid = ctx.grid
    if q2.size * int(np.count_nonzero(a)) > ON_DEMAND_MIN_NODES:
        return uav1_path_on_demand(ctx, q2, a, a_dest, s, weights, deadline, max_iterations)
    cols = np.nonzero(a)[0]  # local index -> grid index
    g = cols.size
    local = np.full(grid.n_points, -1, dtype=np.int64)
    local[cols] = np.arange(g)
    n_layers = q2.size
    rcc, rate = ctx.r_cc_bps, ctx.rate_bps
    served = ctx.capacities.block(q2, cols)  # c(q2[n], q1) for q1 in R(q_BS, 2 r_CC)
    member = served >= rcc  # N1[n], (N, g)
    d1 = a_dest[cols] & (served[-1] >= rcc + rate) & member[-1]
    if local[s] < 0 or not member[0, local[s]] or not np.any(d1):
        return None
    keep = a[grid.adj_src] & a[grid.adj_dst]
    src, dst, length = local[grid.adj_src[keep]], local[grid.adj_dst[keep]], grid.adj_len[keep]
    pts1 = grid.points[cols]
    pts2 = grid.points[q2]
    d2 = np.linalg.norm(np.diff(pts2, axis=0), axis=1)  # UAV-2's step n -> n+1
    _check_extended_graph(ctx, member, src, dst)
    # within layer n: UAV-1 moves, UAV-2 waits
    ln, le = np.nonzero(member[:, src] & member[:, dst])
    u = [ln * g + src[le]]
    v = [ln * g + dst[le]]
    w = [length[le]]
    if n_layers > 1:
        # layer n -> n+1: UAV-1 moves to a neighbour (or stays), UAV-2 advances
        cn, ce = np.nonzero(member[:-1, src] & member[1:, dst])
        sn, sg = np.nonzero(member[:-1] & member[1:])
        u += [cn * g + src[ce], sn * g + sg]
        v += [(cn + 1) * g + dst[ce], (sn + 1) * g + sg]
        if weights == "time":
            w += [np.maximum(length[ce], d2[cn]), d2[sn]]
        else:
            w += [length[ce], np.zeros(sn.size)]
    uu, vv, ww = (np.concatenate(x) for x in (u, v, w))
    graph = LazyGraph(n_layers * g, uu, vv, ww)
    targets = np.zeros(n_layers * g, dtype=bool)
    targets[(n_layers - 1) * g + np.nonzero(d1)[0]] = True

    def check(eu: np.ndarray, ev: np.ndarray) -> np.ndarray:
        qa = np.stack([pts1[eu % g], pts2[eu // g]], axis=1)
        qb = np.stack([pts1[ev % g], pts2[ev // g]], axis=1)
        return ctx.edges_feasible(qa, qb)

    path, _ = lazy_shortest_path(
        graph, int(local[s]), targets, check, deadline, max_iterations, "UAV-1 path search"
    )
    if path is None:
        return None
    return [(node // g, int(cols[node % g])) for node in path]


def _check_extended_graph(
    ctx: RequestContext, member: np.ndarray, src: np.ndarray, dst: np.ndarray
) -> None:
    """Refuse (INVALID_CONFIG on ``flight_grid``) an extended graph that would not fit."""
    edges = 0
    for n in range(member.shape[0]):
        row = member[n]
        edges += int(np.count_nonzero(row[src] & row[dst]))
        if n:
            prev = member[n - 1]
            edges += int(np.count_nonzero(prev[src] & row[dst]) + np.count_nonzero(prev & row))
    check_memory(
        "flight_grid",
        edges * BYTES_PER_EXTENDED_EDGE,
        f"UAV-1's extended graph ({member.shape[0]} layers, {edges:,} edges)",
        ctx.prepared.memory_limit_bytes,
    )


def _lift_path(ctx: RequestContext, path: np.ndarray) -> np.ndarray:
    lifted = ctx.grid.lift(path)
    out = list(lifted)
    if lifted[0] != path[0]:
        out.insert(0, path[0])
    if lifted[-1] != path[-1]:
        out.append(path[-1])
    arr = np.asarray(out, dtype=np.int64)
    keep = np.ones(arr.size, dtype=bool)
    keep[1:] = arr[1:] != arr[:-1]
    return arr[keep]


def feasible_initialization(
    ctx: RequestContext,
    deadline: Deadline,
    weights: str = "paper",
    max_iterations: int = 1000,
) -> FeasibleInit:
    """Build T_W^V for ``ctx.relays`` in {1, 2}; raises if the rate is out of reach."""
    k = ctx.relays
    rcc, rate = ctx.r_cc_bps, ctx.rate_bps
    grid = ctx.grid
    a = ctx.r_bs(k * rcc)  # R(q_BS, K r_CC)
    a_dest = ctx.r_bs(k * rcc + rate)
    if k == 1:
        n_set, d_set = a, a_dest & (ctx.c_ue_near >= rate)
    else:
        n_set = ctx.n2
        d_set = ctx.r_bs_two_hops(k * rcc + rate, rcc + rate, (ctx.c_ue_near >= rate) & n_set)
    if not np.any(d_set):
        reachable, message = limiting_hop_message(ctx)
        if not reachable:
            raise UnreachableRateError("rate_bps", message)
        raise NoValidTrajectoryError(None, "no destination configuration on the flight grid")
    deadline.check("take-off point")
    s = takeoff_point(ctx, a)
    deadline.check("tentative path")
    if k == 1:
        keep = n_set[grid.adj_src] & n_set[grid.adj_dst]
        graph = LazyGraph(grid.n_points, grid.adj_src[keep], grid.adj_dst[keep], grid.adj_len[keep])

        def check1(eu: np.ndarray, ev: np.ndarray) -> np.ndarray:
            return ctx.edges_feasible(grid.points[eu][:, None, :], grid.points[ev][:, None, :])

        path, _ = lazy_shortest_path(
            graph, s, d_set, check1, deadline, max_iterations, "UAV path search"
        )
        if path is None:
            raise NoValidTrajectoryError(None, "the UAV cannot reach a destination grid point")
        nodes = np.concatenate([[[-1]], np.asarray(path)[:, None]], axis=0)
        return FeasibleInit(nodes, ctx.positions(nodes), 0, np.asarray(path), s)

    q2 = np.asarray(_uav2_tentative_path(ctx, n_set, d_set, s), dtype=np.int64)
    lifts = 0
    while True:
        deadline.check("UAV-1 path search")
        path1 = _uav1_path(ctx, q2, a, a_dest, s, weights, deadline, max_iterations)
        if path1 is not None:
            break
        lifted = _lift_path(ctx, q2)
        if lifted.size == q2.size and np.all(lifted == q2):
            raise NoValidTrajectoryError(
                None,
                "no path for UAV-1 can serve UAV-2, even with UAV-2's path lifted to "
                f"h_max = {grid.h_max:.2f} m",
            )
        q2 = lifted
        lifts += 1
    nodes = np.array([[-1, -1]] + [[g1, q2[n]] for n, g1 in path1], dtype=np.int64)
    return FeasibleInit(nodes, ctx.positions(nodes), lifts, q2, s)
