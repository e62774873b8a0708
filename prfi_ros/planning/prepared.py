"""Per-scene preparation and per-request context shared by the grid-based planners.

:class:`PreparedScene` holds what depends only on the scene, radio and grid: the flight
grid and its grid-to-grid capacities (:class:`~prfi_ros.planning.capacity_cache.GridCapacities`:
computed lazily for the pairs a plan touches, rows kept in a bounded cache; no N × N
structure beyond a small grid's). :class:`RequestContext` adds the BS and UE capacity
vectors of one request, the paper's sets R(q, r) and R(q, r, r′) it needs (radius queries
filtered by capacity) and checks straight Q-space edges.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass

import numpy as np

from prfi_ros.planning.capacity_cache import (
    DEFAULT_CACHE_MB,
    DEFAULT_DENSE_MAX_POINTS,
    GridCapacities,
)
from prfi_ros.planning.channels import Channel, FreeSpaceLosChannel
from prfi_ros.planning.grid import FlightGrid
from prfi_ros.planning.memory_guard import memory_limit_bytes as default_memory_limit
from prfi_ros.planning.rates import hop_capacities, hop_thresholds
from prfi_ros.planning.scene import Scene
from prfi_ros.planning.separation import edges_separated, start_separation, sub_separation

#: Grids with more points test A_K (N₂ for K = 2) point by point on demand.
ON_DEMAND_SET_MIN_POINTS = 20_000


class PreparedScene:
    """Flight grid and lazily computed grid capacities (bit/s) of one scene and channel."""

    def __init__(
        self,
        scene: Scene,
        channel: Channel,
        grid: FlightGrid,
        edge_check_spacing_m: float | None = None,
        cache_mb: float = DEFAULT_CACHE_MB,
        dense_max_points: int = DEFAULT_DENSE_MAX_POINTS,
        memory_limit_bytes: float | None = None,
    ) -> None:
        t0 = time.perf_counter()
        scene.build_solid_sets()  # the scene's one-off work, not the first plan's
        self.scene = scene
        self.channel = channel
        self.grid = grid
        #: per-plan allocations above this many bytes are refused (INVALID_CONFIG)
        self.memory_limit_bytes = (
            default_memory_limit(None) if memory_limit_bytes is None else memory_limit_bytes
        )
        #: capacities between enabled grid points (inf from a point to itself)
        self.capacities = GridCapacities(
            channel, grid.points, grid.kdtree, cache_mb * 1e6, dense_max_points
        )
        if edge_check_spacing_m is None:
            edge_check_spacing_m = 0.5 * min(min(grid.spacing), scene.smallest_feature_m)
        #: largest displacement (m) of any UAV between two checked intermediate CPs
        self.edge_check_spacing_m = float(edge_check_spacing_m)
        if grid.n_points > ON_DEMAND_SET_MIN_POINTS:
            # the on-demand searches' adjacency, built here rather than by the first plan
            _ = grid.neighbour_csr, grid.adjacency_csr
        self._bs_row: tuple[bytes, np.ndarray] | None = None
        self._row_lock = threading.Lock()
        self.preparation_time_s = time.perf_counter() - t0

    def bs_row(self, bs: np.ndarray) -> np.ndarray:
        """c(q_BS, q) (bit/s) for every grid point q, read-only; the latest BS's row is
        kept (replans of one mission share their BS)."""
        key = np.asarray(bs, dtype=float).tobytes()
        with self._row_lock:
            if self._bs_row is not None and self._bs_row[0] == key:
                return self._bs_row[1]
        row = self.channel.capacity(np.asarray(bs, dtype=float), self.grid.points)
        row.setflags(write=False)
        with self._row_lock:
            self._bs_row = (key, row)
        return row

    def radius_m(self, rate_bps: float) -> float:
        """Largest distance (m) of a link with capacity >= ``rate_bps`` (inf if unknown).

        Both channels of the library are at most free-space capacity, which decreases with
        distance: c⁻¹(r) of the radio profile bounds every set R(q, r).
        """
        radio = getattr(self.channel, "radio", None)
        if radio is None:
            return math.inf
        return float(radio.max_distance_m(rate_bps))


@dataclass
class RequestContext:
    """One request on a prepared scene: positions (m), rates (bit/s), speed (m/s).

    ``launch`` is where the relays take off (the BS unless it stands outside the region;
    see :func:`~prfi_ros.planning.validation.launch_point`). ``starts`` (K, 3) is where
    each relay's trajectory begins (its take-off point on the ring around ``launch``, or
    its position in the air; default: every relay at ``launch``); node index -1 in column
    k is UAV-(k+1) there. Every pair of relays keeps ``min_separation_m`` (m) on every
    edge (a pair of relays in the air that starts closer: its start distance).
    ``ue_stretch`` (N, 3) are further UE positions (m) a destination must serve too: the
    UE hop's capacity is then the least over ``ue`` and those points.
    """

    prepared: PreparedScene
    bs: np.ndarray
    ue: np.ndarray
    relays: int
    rate_bps: float
    r_cc_bps: float
    v_max_mps: float
    launch: np.ndarray | None = None
    starts: np.ndarray | None = None
    min_separation_m: float = 0.0
    ue_stretch: np.ndarray | None = None

    def __post_init__(self) -> None:
        pts = self.prepared.grid.points
        ch = self.prepared.channel
        self.bs = np.asarray(self.bs, dtype=float)
        self.ue = np.asarray(self.ue, dtype=float)
        self.launch = self.bs if self.launch is None else np.asarray(self.launch, dtype=float)
        if self.starts is None:
            self.starts = np.repeat(self.launch[None, :], self.relays, axis=0)
        self.starts = np.asarray(self.starts, dtype=float).reshape(self.relays, 3)
        #: what each pair keeps on every edge (m): min_separation_m, or a (K, K) matrix
        #: when relays in the air start closer (:func:`.separation.start_separation`)
        self.separation = start_separation(self.starts, self.min_separation_m)
        #: all relays start at the launch point (the paper's take-off): node -1 is "at the BS"
        self.starts_at_launch = bool(np.all(self.starts == self.launch))
        #: c(q_BS, q) for every grid point q (the same BS's row is kept for the next plans)
        self.c_bs = self.prepared.bs_row(self.bs)
        #: c(q, q_UE) where q is within c⁻¹(rate) of the UE (only there can it reach the
        #: rate), 0 elsewhere: what the destination tests need (:attr:`c_ue` is the full row)
        self.c_ue_near = np.zeros(pts.shape[0])
        near = self.prepared.capacities.ball(self.ue, self.prepared.radius_m(self.rate_bps))
        self.c_ue_near[near] = self.ue_capacity(ch, pts[near])
        self._c_ue = self.c_ue_near if near.size == pts.shape[0] else None
        self.c_bs_ue = float(ch.capacity(self.bs, self.ue)[0])
        if self.ue_stretch is not None:
            self.c_bs_ue = min(self.c_bs_ue, float(ch.capacity(self.bs, self.ue_stretch).min()))
        #: hop capacities needed for feasibility (r_k >= r_CC) and for connection
        self.thr_feasible = hop_thresholds(self.relays, self.r_cc_bps)
        self.thr_connect = hop_thresholds(self.relays, self.r_cc_bps, self.rate_bps)
        self.edges_checked = 0
        #: times the separated take-off search widened its candidates (takeoff.py)
        self.takeoff_widenings = 0
        self._sets: dict[tuple, np.ndarray] = {}
        self._members: dict[tuple, np.ndarray] = {}

    @property
    def grid(self) -> FlightGrid:
        """The flight grid."""
        return self.prepared.grid

    def ue_capacity(self, channel: Channel, points: np.ndarray) -> np.ndarray:
        """c(q, q_UE) (bit/s) of each of the (M, 3) ``points`` on ``channel``: the least
        over ``ue`` and the ``ue_stretch`` points when there are any."""
        caps = channel.capacity(points, self.ue)
        if self.ue_stretch is not None:
            for p in np.asarray(self.ue_stretch, dtype=float).reshape(-1, 3):
                live = np.nonzero(caps > 0)[0]  # a 0 stays the least: not computed again
                if live.size == 0:
                    break
                caps[live] = np.minimum(caps[live], channel.capacity(points[live], p))
        return caps

    @property
    def c_ue(self) -> np.ndarray:
        """c(q, q_UE) (bit/s) for every grid point q (computed on first use)."""
        if self._c_ue is None:
            self._c_ue = self.ue_capacity(self.prepared.channel, self.grid.points)
        return self._c_ue

    @property
    def capacities(self) -> GridCapacities:
        """Grid-to-grid capacities (bit/s), computed on demand."""
        return self.prepared.capacities

    # ------------------------------------------------------------- the sets R(·)
    def r_bs(self, rate_bps: float) -> np.ndarray:
        """R(q_BS, r): mask of the grid points with c(q_BS, q) >= ``rate_bps``."""
        return self.c_bs >= rate_bps

    def r_bs_two_hops(
        self, first_bps: float, second_bps: float, targets: np.ndarray | None = None
    ) -> np.ndarray:
        """R(q_BS, r, r′) (among ``targets``): points served at r′ from some point of R(q_BS, r)."""
        return self.reach_from(self.r_bs(first_bps), second_bps, targets)

    def reach_from(
        self, sources: np.ndarray, rate_bps: float, targets: np.ndarray | None = None
    ) -> np.ndarray:
        """Mask of the points (among ``targets``) served at ``rate_bps`` from a point of
        the mask ``sources`` (cached per request)."""
        key = (
            sources.tobytes(),
            rate_bps,
            None if targets is None else targets.tobytes(),
        )
        got = self._sets.get(key)
        if got is None:
            got = self.capacities.reach(
                sources, rate_bps, self.prepared.radius_m(rate_bps), targets
            )
            self._sets[key] = got
        return got

    @property
    def last_set_on_demand(self) -> bool:
        """Whether A_K (K >= 2; N₂ for K = 2) is tested point by point, never built.

        On a grid of more than :data:`ON_DEMAND_SET_MIN_POINTS` points: building it means
        line of sight from nearly every grid point, and a point outside it costs a link to
        every source; a plan needs it only along UAV-K's tentative path (the samples' chain
        test keeps only points of A_K, :mod:`.sampling`).
        """
        return self.relays >= 2 and self.grid.n_points > ON_DEMAND_SET_MIN_POINTS

    def within_reach(self, sources: np.ndarray, rate_bps: float, targets: np.ndarray) -> np.ndarray:
        """The points of the mask ``targets`` that are sources or within c⁻¹(``rate_bps``)
        of one: a superset of ``reach_from(sources, rate_bps, targets)`` (distances only)."""
        out = sources & targets
        cols = np.nonzero(targets & ~sources)[0]
        src = np.nonzero(sources)[0]
        radius = self.prepared.radius_m(rate_bps)
        if cols.size == 0 or src.size == 0 or not np.isfinite(radius):
            out[cols] = src.size > 0
            return out
        pts = self.grid.points
        dist, _ = self.capacities.tree_of(src).query(
            pts[cols], distance_upper_bound=radius * (1 + 1e-9) + 1e-9
        )
        out[cols[np.isfinite(dist)]] = True
        return out

    def reach_member(self, sources: np.ndarray, rate_bps: float, idx: np.ndarray) -> np.ndarray:
        """Whether grid points ``idx`` are in ``reach_from(sources, rate_bps)``, computed
        for those points only (and remembered for the request)."""
        idx = np.asarray(idx, dtype=np.int64).reshape(-1)
        full = self._sets.get((sources.tobytes(), rate_bps, None))
        if full is not None:
            return full[idx]
        state = self._members.setdefault(
            (sources.tobytes(), rate_bps), np.zeros(self.grid.n_points, dtype=np.int8)
        )
        todo = np.unique(idx[state[idx] == 0])
        if todo.size:
            targets = np.zeros(self.grid.n_points, dtype=bool)
            targets[todo] = True
            got = self.capacities.reach(
                sources, rate_bps, self.prepared.radius_m(rate_bps), targets
            )
            state[todo] = np.where(got[todo], 1, -1)
        return state[idx] > 0

    @property
    def n2(self) -> np.ndarray:
        """N₂ = R(q_BS, 2r_CC, r_CC) (K = 2): where UAV-2 may be while UAV-1 serves it."""
        return self.r_bs_two_hops(2 * self.r_cc_bps, self.r_cc_bps)

    def pair_capacities(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """c(q_i, q_j) (bit/s) for equal-length grid index arrays."""
        return self.capacities.pairs(i, j)

    # ------------------------------------------------------------- node lookups
    def positions(self, nodes: np.ndarray) -> np.ndarray:
        """(M, m, 3) positions of (M, m) node indices of UAV-(K−m+1) … UAV-K (m = K: all);
        -1 is the UAV's start (``starts``)."""
        idx = np.asarray(nodes)
        out = self.grid.points[np.clip(idx, 0, None)]
        at_start = idx < 0
        if np.any(at_start):
            own = self.starts[self.relays - idx.shape[-1] :]
            out[at_start] = np.broadcast_to(own, out.shape)[at_start]
        return out

    def node_hop_capacities(self, nodes: np.ndarray) -> np.ndarray:
        """(M, K+1) hop capacities of CPs given as (M, K) grid indices (-1: at the start).

        The UE hop is :attr:`c_ue_near`: exact wherever it can reach the rate, else 0. With
        every relay starting at the launch point (the paper), a relay there counts as at
        the BS; otherwise the hops of CPs holding a start are computed from the positions.
        """
        idx = np.asarray(nodes, dtype=np.int64)
        caps = self._grid_hop_capacities(idx)
        if not self.starts_at_launch:
            rows = np.nonzero(np.any(idx < 0, axis=1))[0]
            if rows.size:
                q = self.positions(idx[rows])
                caps[rows] = hop_capacities(self.prepared.channel, self.bs, q, self.ue)
                if self.ue_stretch is not None:
                    caps[rows, -1] = self.ue_capacity(self.prepared.channel, q[:, -1, :])
        return caps

    def _grid_hop_capacities(self, idx: np.ndarray) -> np.ndarray:
        m, k = idx.shape
        caps = np.empty((m, k + 1))
        first = idx[:, 0]
        caps[:, 0] = np.where(first < 0, np.inf, self.c_bs[np.clip(first, 0, None)])
        for j in range(1, k):
            a, b = idx[:, j - 1], idx[:, j]
            both = (a >= 0) & (b >= 0)
            grid_cap = np.full(m, np.inf)
            if np.any(both):
                grid_cap[both] = self.pair_capacities(a[both], b[both])
            c = np.where(
                both,
                grid_cap,
                np.where(
                    (a < 0) & (b < 0),
                    np.inf,
                    self.c_bs[np.clip(np.maximum(a, b), 0, None)],
                ),
            )
            caps[:, j] = c
        last = idx[:, k - 1]
        caps[:, k] = np.where(last < 0, self.c_bs_ue, self.c_ue_near[np.clip(last, 0, None)])
        return caps

    def is_destination(self, nodes: np.ndarray) -> np.ndarray:
        """Whether each CP (grid indices) gives r_UE >= rate with r_k >= r_CC."""
        caps = self.node_hop_capacities(nodes)
        return np.all(caps >= self.thr_connect, axis=1)

    def is_feasible(self, nodes: np.ndarray) -> np.ndarray:
        """Whether each CP (grid indices) has r_k >= r_CC for every UAV."""
        caps = self.node_hop_capacities(nodes)
        return np.all(caps[:, :-1] >= self.thr_feasible[:-1], axis=1)

    # ------------------------------------------------------------- edge checks
    def edges_feasible(self, a: np.ndarray, b: np.ndarray, first_relay: int = 1) -> np.ndarray:
        """Whether the UAVs can fly straight from CP ``a`` to CP ``b`` keeping r_k >= r_CC.

        ``a`` and ``b`` are (E, K, 3) positions. Every pair of UAVs must keep
        ``min_separation_m`` throughout (exact, :mod:`prfi_ros.planning.separation`), each
        UAV's segment must avoid obstacle and no-fly interiors (exact), and the hop
        capacities must meet their thresholds at intermediate CPs spaced so that no UAV
        moves more than ``edge_check_spacing_m`` between two of them. The end CPs are
        assumed feasible (they are roadmap nodes).
        With ``first_relay`` j > 1, ``a`` and ``b`` hold UAV-j … UAV-K only (E, K − j + 1, 3)
        and the hops from UAV-j on are checked (a part of the chain, planned first).
        """
        a = np.asarray(a, dtype=float)
        b = np.asarray(b, dtype=float)
        e, k = a.shape[0], a.shape[1]
        if e == 0:
            return np.zeros(0, dtype=bool)
        self.edges_checked += e
        ok = edges_separated(a, b, sub_separation(self.separation, first_relay - 1))
        scene = self.prepared.scene
        moving = np.any(a != b, axis=2) & ok[:, None]  # (E, K)
        if not scene.flight_solids.empty and np.any(moving):
            ei, ki = np.nonzero(moving)
            hit = scene.segments_blocked_flight(a[ei, ki], b[ei, ki])
            ok[ei[hit]] = False
        off = first_relay - 1  # hop off + c joins local columns c − 1 and c
        if isinstance(self.prepared.channel, FreeSpaceLosChannel):
            return self._los_edges(a, b, ok, off)
        disp = np.linalg.norm(b - a, axis=2).max(axis=1)
        n_seg = np.maximum(1, np.ceil(disp / self.prepared.edge_check_spacing_m - 1e-9)).astype(
            np.int64
        )
        n_int = n_seg - 1  # interior samples per edge
        todo = ok & (n_int > 0)
        if not np.any(todo):
            return ok
        edge_of = np.repeat(np.nonzero(todo)[0], n_int[todo])
        starts = np.cumsum(n_int[todo]) - n_int[todo]
        j = np.arange(edge_of.size) - np.repeat(starts, n_int[todo]) + 1
        s = (j / n_seg[edge_of])[:, None, None]
        q = (1 - s) * a[edge_of] + s * b[edge_of]  # (M, K, 3)
        m = q.shape[0]
        ch = self.prepared.channel
        bad = np.zeros(m, dtype=bool)
        # hop 0: BS -> UAV-1, then UAV-(j) -> UAV-(j+1); the UE hop is free for feasibility
        if off == 0:
            c0 = ch.capacity(np.broadcast_to(self.bs, (m, 3)), q[:, 0, :])
            bad |= c0 < self.thr_feasible[0]
        for hop in range(1, k):
            live = ~bad
            if not np.any(live):
                break
            c = ch.capacity(q[live, hop - 1, :], q[live, hop, :])
            bad[np.nonzero(live)[0][c < self.thr_feasible[off + hop]]] = True
        failed = np.unique(edge_of[bad])
        ok[failed] = False
        return ok

    def _los_edges(self, a: np.ndarray, b: np.ndarray, ok: np.ndarray, off: int) -> np.ndarray:
        """Exact-sound edge check on the LOS channel.

        Capacity there is free space (decreasing in distance) with line of sight; along a
        straight Q-space edge every hop length is convex in time, so it is largest at an
        end CP, which is feasible. What remains is line of sight throughout, checked on
        the swept link surfaces (:mod:`prfi_ros.planning.swept`). ``off`` > 0: the columns
        are UAV-(off+1) … UAV-K and the BS hop is not checked.
        """
        scene = self.prepared.scene
        k = a.shape[1]
        for hop in range(1 if off else 0, k):
            live = np.nonzero(ok)[0]
            if live.size == 0:
                break
            if hop == 0:
                p0 = p1 = np.broadcast_to(self.bs, (live.size, 3))
            else:
                p0, p1 = a[live, hop - 1], b[live, hop - 1]
            clear = scene.swept_line_of_sight(p0, p1, a[live, hop], b[live, hop])
            ok[live[~clear]] = False
        return ok


def hop_name(hop: int, k: int) -> str:
    """Name of hop ``hop`` (0 … K) of a chain of ``k`` relays: BS→UAV-1, …, UAV-K→UE."""
    if hop == 0:
        return "BS→UAV-1"
    if hop == k:
        return f"UAV-{k}→UE"
    return f"UAV-{hop}→UAV-{hop + 1}"


#: Grid pairs the unreachable-rate diagnosis may evaluate per threshold level.
CHAIN_PAIR_BUDGET = 20_000_000


#: Source points per batch of the chain search (times the grid size in pairs at most).
PAIR_CHUNK_SOURCES = 2_000_000


class _ChainBudgetExceeded(Exception):
    """The chain search at some level would evaluate more than its pair budget."""


def _chain_at_least(
    ctx: RequestContext, level: float, budget: int
) -> tuple[list[int], np.ndarray] | None:
    """The best chain if its r_UE bound is >= ``level`` (exact then), else None.

    The max-min dynamic programme restricted to what can reach ``level``: UAV-1 among the
    points with c(q_BS, q) − K·r_CC >= level, each next UAV within c⁻¹(level + …) of a
    previous candidate. Every chain of value >= level survives the restriction and ties
    are broken towards the lowest grid index, as the full programme does.
    """
    k = ctx.relays
    rcc = ctx.r_cc_bps
    caps = ctx.capacities
    n = caps.n
    idx = np.nonzero(ctx.c_bs - k * rcc >= level)[0]
    best = ctx.c_bs[idx] - k * rcc
    backs: list[np.ndarray] = []
    used = 0
    for hop in range(1, k):
        if idx.size == 0:
            return None
        sub = (k - hop) * rcc
        radius = ctx.prepared.radius_m(level + sub)
        limited = bool(np.isfinite(radius) and radius < caps.diameter_m)
        val = np.full(n, -np.inf)
        arg = np.full(n, -1, dtype=np.int64)
        best_of = np.full(n, -np.inf)
        best_of[idx] = best
        step = max(1, PAIR_CHUNK_SOURCES // max(n, 1))
        for s in range(0, idx.size, step):
            src = idx[s : s + step]
            if limited:
                near = caps.kdtree.query_ball_point(caps.points[src], radius * (1 + 1e-9) + 1e-9)
                counts = np.array([len(x) for x in near], dtype=np.int64)
                ii = np.repeat(src, counts)
                jj = np.concatenate([np.asarray(x, dtype=np.int64) for x in near])
            else:
                ii = np.repeat(src, n)
                jj = np.tile(np.arange(n), src.size)
            used += ii.size
            if used > budget:
                raise _ChainBudgetExceeded
            v = np.minimum(best_of[ii], caps.pairs(ii, jj) - sub)
            keep = v >= level
            ii, jj, v = ii[keep], jj[keep], v[keep]
            if ii.size == 0:
                continue
            order = np.lexsort((ii, -v, jj))
            ii, jj, v = ii[order], jj[order], v[order]
            first = np.ones(jj.size, dtype=bool)
            first[1:] = jj[1:] != jj[:-1]
            ii, jj, v = ii[first], jj[first], v[first]
            better = (v > val[jj]) | ((v == val[jj]) & (ii < arg[jj]))
            val[jj[better]] = v[better]
            arg[jj[better]] = ii[better]
        idx = np.nonzero(val >= level)[0]
        best = val[idx]
        backs.append(arg)
    # at the rate or above, the UE row near the UE is enough (elsewhere it is below the rate)
    c_ue = ctx.c_ue_near if level >= ctx.rate_bps else ctx.c_ue
    final = np.minimum(best, c_ue[idx])
    ok = final >= level
    if not np.any(ok):
        return None
    chain = [int(idx[ok][np.argmax(final[ok])])]
    for back in reversed(backs):
        chain.append(int(back[chain[-1]]))
    chain.reverse()
    margins = np.empty(k + 1)
    margins[0] = ctx.c_bs[chain[0]] - k * rcc
    for hop in range(1, k):
        pair = caps.pairs(np.array([chain[hop - 1]]), np.array([chain[hop]]))
        margins[hop] = float(pair[0]) - (k - hop) * rcc
    margins[k] = ctx.c_ue[chain[-1]]
    return chain, margins


def _levels(ctx: RequestContext, start: float) -> list[float]:
    """Descending thresholds for the chain search: ``start``, c(d) for d = 1, 2, 4, … m, −inf."""
    levels = [start] if np.isfinite(start) else []
    radio = getattr(ctx.prepared.channel, "radio", None)
    if ctx.relays > 1 and radio is not None:
        d = 1.0
        while d < 2 * ctx.capacities.diameter_m:
            c = float(radio.capacity_bps(d))
            if not levels or c < levels[-1]:
                levels.append(c)
            d *= 2.0
    return [*levels, -np.inf]


def best_chain(
    ctx: RequestContext, below_bps: float = np.inf, budget: int = CHAIN_PAIR_BUDGET
) -> tuple[list[int], np.ndarray] | None:
    """The grid chain q_1 … q_K that maximises r_UE, and its K + 1 hop margins (bit/s).

    Max-min dynamic programme over chains BS → q_1 → … → q_K → UE of grid points, with
    back-pointers: r_UE = min_j m_j where the margin of hop j is m_j = c_j − (K − j)·r_CC
    (what hop j leaves for the UE once the relays behind it took their r_CC). The hop with
    the smallest margin is the one that limits the chain. Searched at decreasing levels
    (:func:`_chain_at_least`), starting at ``below_bps`` when the caller knows no chain
    reaches it; None if a level needs more than ``budget`` grid pairs.
    """
    upper = min(float(np.max(ctx.c_bs)) - ctx.relays * ctx.r_cc_bps, float(np.max(ctx.c_ue)))
    for level in _levels(ctx, min(upper, below_bps)):
        try:
            found = _chain_at_least(ctx, level, budget)
        except _ChainBudgetExceeded:
            return None
        if found is not None:
            return found
    return None


def limiting_hop_message(ctx: RequestContext) -> tuple[bool, str]:
    """Whether some grid configuration reaches the rate and, if not, which hop limits it.

    If even the best grid point of the BS→UAV-1 hop or of the UAV-K→UE hop falls short,
    that hop is named; otherwise the weakest hop of the best chain (:func:`best_chain`).
    Returns ``(reachable, message)``.
    """
    k = ctx.relays
    rate = ctx.rate_bps
    hop0 = float(ctx.c_bs.max()) - k * ctx.r_cc_bps
    if hop0 >= rate and float(ctx.c_ue_near.max()) >= rate:
        try:
            if _chain_at_least(ctx, rate, CHAIN_PAIR_BUDGET) is not None:
                return True, ""
        except _ChainBudgetExceeded:
            return True, ""  # cannot tell cheaply: let the planner search
    hop_ue = float(ctx.c_ue.max())
    limits = []
    if hop0 < rate:
        limits.append(
            f"the BS→UAV-1 hop (the best grid point gets {max(hop0, 0):.4g} bit/s after {k} × r_CC)"
        )
    if hop_ue < rate:
        limits.append(f"the UAV-{k}→UE hop (the best grid point gets {hop_ue:.4g} bit/s)")
    if not limits:
        found = best_chain(ctx, below_bps=rate)
        if found is None:
            limits.append(
                f"the best chain of grid points, which is too large to search "
                f"(more than {CHAIN_PAIR_BUDGET:,} grid pairs)"
            )
        else:
            chain, margins = found
            top = float(max(margins.min(), 0.0))
            weakest = int(np.argmin(margins))
            where = ", ".join(
                f"UAV-{j + 1} at ({x:.1f}, {y:.1f}, {z:.1f}) m"
                for j, (x, y, z) in enumerate(ctx.grid.points[chain])
            )
            limits.append(
                f"the {hop_name(weakest, k)} hop of the best chain ({where}), which reaches "
                f"{top:.4g} bit/s"
            )
    return False, (
        f"no configuration of {k} relay(s) on the flight grid reaches {rate:.4g} bit/s; "
        f"limited by {' and '.join(limits)}"
    )


def path_cost_s(configs: np.ndarray, v_max_mps: float) -> float:
    """Eq. (5) time (s) to fly through (N, K, 3) configurations."""
    if configs.shape[0] < 2:
        return 0.0
    step = np.linalg.norm(np.diff(configs, axis=0), axis=2).max(axis=1)
    return float(step.sum() / v_max_mps) if math.isfinite(v_max_mps) else 0.0
