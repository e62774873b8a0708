"""PRFI's feasible initialisation T_W^V (paper Sec. III-A), for a chain of K relays.

With two relays (the paper's case): the tentative path of UAV-2 is the shortest grid path
(Dijkstra over N₂ = R(q_BS, 2r_CC, r_CC)) from the take-off point to the nearest point of
D₂; UAV-1's path is a shortest path through the extended, time-indexed graph of eq. (4),
where UAV-2 may wait while UAV-1 moves; if there is none, UAV-2's path is lifted
(L(q) = q + δz up to h_max) and UAV-1 is planned again. With one relay the tentative path
itself is T_W^V.

With K relays the same steps run along the chain (:mod:`.relay_chain`): UAV-K's tentative
path goes through A_K to D_K; then UAV-(K−1) is planned through the extended graph whose
layers are UAV-K's waypoints, so as to serve UAV-K throughout; then UAV-(K−2) through the
graph whose layers are the waypoints of the pair found (UAV-(K−1) and UAV-K move, or wait,
together), and so on down to UAV-1. If some UAV-j has no path, UAV-K's tentative path is
lifted and the chain below it planned again. For K = 2 these are exactly the paper's steps.

The UAVs take off from the BS (or the region's ground point nearest a BS outside the
region) and fly straight to the take-off grid point (the nearest point of R(q_BS, K·r_CC)
whose straight climb is clear). From their own take-off points (or in the air), or with a
minimum separation, each flies to its own grid point instead (:mod:`.takeoff`), and no
follower node is closer than the separation to a leader at its layer; the edge checks keep
the separation in continuous time. Every step of T_W^V is checked in continuous time (lazily,
on the shortest path found, edges failing are removed and the search repeated): for UAV-j,
the hops UAV-j → … → UAV-K; for UAV-1 the whole chain. So T_W^V is a valid trajectory, not
only valid at its waypoints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prfi_ros.planning.errors import NoValidTrajectoryError, UnreachableRateError
from prfi_ros.planning.extended_search import follower_path_on_demand, tentative_path_on_demand
from prfi_ros.planning.lazy_search import LazyGraph, lazy_shortest_path, shortest_path
from prfi_ros.planning.memory_guard import BYTES_PER_EXTENDED_EDGE, check_memory
from prfi_ros.planning.plan_types import Deadline
from prfi_ros.planning.prepared import RequestContext, limiting_hop_message
from prfi_ros.planning.relay_chain import ChainSets, Leaders, chain_sets
from prfi_ros.planning.separation import points_separated_from
from prfi_ros.planning.takeoff import separated_takeoff_points

#: Extended graphs with more (layer, point) nodes are searched on demand, not built.
ON_DEMAND_MIN_NODES = 200_000


@dataclass
class FeasibleInit:
    """T_W^V: ``nodes`` (Ñ, K) grid indices (row 0 is the take-off, -1) and their positions.

    ``tentative_path`` is UAV-K's final (possibly lifted) tentative path, ``takeoffs`` the
    (K,) grid points the relays climb to first.
    """

    nodes: np.ndarray
    configs: np.ndarray
    lifts: int
    tentative_path: np.ndarray
    takeoffs: np.ndarray


def takeoff_points(ctx: RequestContext, allowed: np.ndarray) -> np.ndarray:
    """(K,) grid points the relays climb to from ``ctx.starts``: the nearest allowed one
    whose straight climb (all relays together) is clear; with distinct starts or a minimum
    separation, each relay its own point
    (:func:`~prfi_ros.planning.takeoff.separated_takeoff_points`)."""
    cand = np.nonzero(allowed)[0]
    if cand.size == 0:
        raise UnreachableRateError(
            "bs",
            f"no flight-grid point has {ctx.thr_feasible[0]:.4g} bit/s from the BS "
            f"({ctx.relays} × r_CC): the BS→UAV-1 hop limits it",
        )
    starts = ctx.starts
    k = ctx.relays
    if np.all(starts == starts[0]) and ctx.min_separation_m <= 0:
        return np.full(k, _takeoff_point(ctx, cand, starts, np.arange(k)), dtype=np.int64)
    return separated_takeoff_points(ctx, allowed)


def _takeoff_point(
    ctx: RequestContext, cand: np.ndarray, starts: np.ndarray, relays: np.ndarray
) -> int:
    """The candidate nearest ``starts[0]`` that every UAV of ``relays`` (0-based) can climb
    to together from ``starts`` (m, 3): the whole chain, or one relay alone."""
    origin = starts[0]
    order = cand[np.argsort(np.linalg.norm(ctx.grid.points[cand] - origin, axis=1))]
    m = relays.size
    for start in range(0, order.size, 16):
        chunk = order[start : start + 16]
        a = np.broadcast_to(starts, (chunk.size, m, 3))
        b = np.repeat(ctx.grid.points[chunk][:, None, :], m, axis=1)
        if m == ctx.relays:
            ok = ctx.edges_feasible(a, b)
        elif ctx.prepared.scene.flight_solids.empty:
            ok = np.ones(chunk.size, dtype=bool)
        else:
            ok = ~ctx.prepared.scene.segments_blocked_flight(a[:, 0], b[:, 0])
        if np.any(ok):
            return int(chunk[np.argmax(ok)])
    raise NoValidTrajectoryError("bs", "no clear straight climb from the BS to the flight grid")


def _tentative_path(
    ctx: RequestContext,
    sets: ChainSets,
    s: int,
    deadline: Deadline,
    max_iterations: int,
) -> np.ndarray:
    """UAV-K's shortest grid path from ``s`` through A_K to the nearest point of D_K.

    With one relay it is the whole chain, so its steps are checked in continuous time.
    """
    grid = ctx.grid
    k = ctx.relays
    n_set = sets.allowed[-1]
    if k == 1:
        keep = n_set[grid.adj_src] & n_set[grid.adj_dst]
        graph = LazyGraph(grid.n_points, grid.adj_src[keep], grid.adj_dst[keep], grid.adj_len[keep])

        def check1(eu: np.ndarray, ev: np.ndarray) -> np.ndarray:
            return ctx.edges_feasible(grid.points[eu][:, None, :], grid.points[ev][:, None, :])

        path, _ = lazy_shortest_path(
            graph, s, sets.final, check1, deadline, max_iterations, "UAV path search"
        )
        if path is None:
            raise NoValidTrajectoryError(None, "the UAV cannot reach a destination grid point")
        return np.asarray(path, dtype=np.int64)
    if n_set is None:  # a large grid: A_K tested along the paths found
        path = tentative_path_on_demand(
            ctx,
            sets.in_last,
            s,
            sets.final,
            deadline,
            max_iterations,
            sets.in_final if sets.final_on_demand else None,
        )
    else:
        path, _ = shortest_path(grid.adjacency_matrix(n_set), s, sets.final)
    if path is None:
        if sets.final_on_demand and not np.any(sets.exact_final(ctx)):
            _no_destination(ctx)
        raise NoValidTrajectoryError(
            None,
            f"UAV-{k} cannot reach any destination grid point through N{k} "
            f"(points a UAV-{k - 1} position with {k - 1} × r_CC can serve)"
            if k > 2
            else "UAV-2 cannot reach any destination grid point through N2 "
            "(points a UAV-1 position with r_CC can serve)",
        )
    return np.asarray(path, dtype=np.int64)


def follower_path(
    ctx: RequestContext,
    leaders: Leaders,
    a: np.ndarray,
    a_dest: np.ndarray,
    s: int,
    weights: str,
    deadline: Deadline,
    max_iterations: int,
) -> list[tuple[int, int]] | None:
    """UAV-j's path through the extended graph serving ``leaders``: (layer n, grid index).

    UAV-j is always in A_j (``a``), so the graph is built over those points only,
    numbered in grid order (the same graph and search as over the whole grid). N_j[n] =
    A_j ∩ R(q_{j+1}[n], (K − j)·r_CC); the destinations are the last layer's points of
    ``a_dest`` (B_j) served with (K − j)·r_CC + r. Above ``ON_DEMAND_MIN_NODES`` layer ×
    point nodes the graph is searched without being built (:mod:`extended_search`; same
    costs, ties possibly broken otherwise).
    """
    grid = ctx.grid
    j = leaders.relay
    q2 = leaders.lead
    if q2.size * int(np.count_nonzero(a)) > ON_DEMAND_MIN_NODES:
        return follower_path_on_demand(
            ctx, leaders, a, a_dest, s, weights, deadline, max_iterations
        )
    cols = np.nonzero(a)[0]  # local index -> grid index
    g = cols.size
    local = np.full(grid.n_points, -1, dtype=np.int64)
    local[cols] = np.arange(g)
    n_layers = q2.size
    served = ctx.capacities.block(q2, cols)  # c(q_{j+1}[n], q_j) for q_j in A_j
    member = served >= leaders.serve_bps  # N_j[n], (N, g)
    if ctx.min_separation_m > 0:  # UAV-j too close to a leader at layer n: no node
        for col in range(leaders.nodes.shape[1]):
            lead_pts = grid.points[leaders.nodes[:, col]]
            member &= points_separated_from(lead_pts, grid.points[cols], ctx.min_separation_m)
    d1 = a_dest[cols] & (served[-1] >= leaders.dest_bps) & member[-1]
    if local[s] < 0 or not member[0, local[s]] or not np.any(d1):
        return None
    keep = a[grid.adj_src] & a[grid.adj_dst]
    src, dst, length = local[grid.adj_src[keep]], local[grid.adj_dst[keep]], grid.adj_len[keep]
    pts1 = grid.points[cols]
    d2 = leaders.steps(ctx)  # the leaders' step n -> n+1
    _check_extended_graph(ctx, member, src, dst, j)
    # within layer n: UAV-j moves, its leaders wait
    ln, le = np.nonzero(member[:, src] & member[:, dst])
    u = [ln * g + src[le]]
    v = [ln * g + dst[le]]
    w = [length[le]]
    if n_layers > 1:
        # layer n -> n+1: UAV-j moves to a neighbour (or stays), its leaders advance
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
        return leaders.edges_feasible(ctx, pts1[eu % g], eu // g, pts1[ev % g], ev // g)

    path, _ = lazy_shortest_path(
        graph, int(local[s]), targets, check, deadline, max_iterations, f"UAV-{j} path search"
    )
    if path is None:
        return None
    return [(node // g, int(cols[node % g])) for node in path]


def _check_extended_graph(
    ctx: RequestContext, member: np.ndarray, src: np.ndarray, dst: np.ndarray, relay: int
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
        f"UAV-{relay}'s extended graph ({member.shape[0]} layers, {edges:,} edges)",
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


def _chain_below(
    ctx: RequestContext,
    sets: ChainSets,
    tentative: np.ndarray,
    takeoffs: np.ndarray,
    weights: str,
    deadline: Deadline,
    max_iterations: int,
) -> tuple[np.ndarray | None, int]:
    """UAV-(K−1) … UAV-1 planned in turn below UAV-K's ``tentative`` path.

    Returns the (Ñ, K) nodes, or None and the relay j that found no path.
    """
    nodes = tentative[:, None]
    for j in range(ctx.relays - 1, 0, -1):
        deadline.check(f"UAV-{j} path search")
        leaders = Leaders.of(ctx, nodes)
        dest = sets.dest[j - 1]
        path = follower_path(
            ctx,
            leaders,
            sets.allowed[j - 1],
            dest,
            int(takeoffs[j - 1]),
            weights,
            deadline,
            max_iterations,
        )
        if path is None:
            return None, j
        nodes = leaders.with_follower(path)
    return nodes, 0


def _no_destination(ctx: RequestContext) -> None:
    """Raise the error of a request whose D_K is empty (which hop limits the rate)."""
    reachable, message = limiting_hop_message(ctx)
    if not reachable:
        raise UnreachableRateError("rate_bps", message)
    raise NoValidTrajectoryError(None, "no destination configuration on the flight grid")


def feasible_initialization(
    ctx: RequestContext,
    deadline: Deadline,
    weights: str = "paper",
    max_iterations: int = 1000,
) -> FeasibleInit:
    """Build T_W^V for ``ctx.relays`` relays; raises if the rate is out of reach."""
    k = ctx.relays
    grid = ctx.grid
    sets = chain_sets(ctx)
    if not np.any(sets.final):  # on demand: no candidate either
        _no_destination(ctx)
    deadline.check("take-off point")
    takeoffs = takeoff_points(ctx, sets.allowed[0])
    deadline.check("tentative path")
    path = _tentative_path(ctx, sets, int(takeoffs[-1]), deadline, max_iterations)
    lifts = 0
    nodes = path[:, None]
    while k > 1:
        below, failed = _chain_below(ctx, sets, path, takeoffs, weights, deadline, max_iterations)
        if below is not None:
            nodes = below
            break
        lifted = _lift_path(ctx, path)
        if lifted.size == path.size and np.all(lifted == path):
            raise NoValidTrajectoryError(
                None,
                f"no path for UAV-{failed} can serve UAV-{failed + 1}, even with UAV-{k}'s "
                f"path lifted to h_max = {grid.h_max:.2f} m",
            )
        path = lifted
        lifts += 1
    nodes = np.concatenate([np.full((1, k), -1, dtype=np.int64), nodes], axis=0)
    return FeasibleInit(nodes, ctx.positions(nodes), lifts, path, takeoffs)
