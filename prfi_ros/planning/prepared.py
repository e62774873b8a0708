"""Per-scene preparation and per-request context shared by the grid-based planners.

:class:`PreparedScene` holds what depends only on the scene, radio and grid: the flight
grid and the grid-to-grid capacity matrix (all pairs, vectorised slab tests), so that the
sets R(q, r) of the paper become boolean lookups. :class:`RequestContext` adds the BS and
UE capacity vectors of one request and checks straight Q-space edges.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from prfi_ros.planning.channels import Channel, FreeSpaceLosChannel
from prfi_ros.planning.geometry import segments_blocked
from prfi_ros.planning.grid import FlightGrid
from prfi_ros.planning.rates import hop_thresholds
from prfi_ros.planning.scene import Scene
from prfi_ros.planning.swept import swept_links_clear

#: Pairs per chunk when filling the capacity matrix.
_PAIR_CHUNK = 200_000


class PreparedScene:
    """Flight grid and grid capacity matrix (bit/s) of one scene under one channel."""

    def __init__(
        self,
        scene: Scene,
        channel: Channel,
        grid: FlightGrid,
        edge_check_spacing_m: float | None = None,
    ) -> None:
        t0 = time.perf_counter()
        self.scene = scene
        self.channel = channel
        self.grid = grid
        n = grid.n_points
        iu, ju = np.triu_indices(n, k=1)
        cap = np.empty(iu.size)
        pts = grid.points
        for s in range(0, iu.size, _PAIR_CHUNK):
            e = min(iu.size, s + _PAIR_CHUNK)
            cap[s:e] = channel.capacity(pts[iu[s:e]], pts[ju[s:e]])
        matrix = np.full((n, n), np.inf)
        matrix[iu, ju] = cap
        matrix[ju, iu] = cap
        #: (n, n) capacity between enabled grid points (inf on the diagonal)
        self.capacity = matrix
        if edge_check_spacing_m is None:
            edge_check_spacing_m = 0.5 * min(min(grid.spacing), scene.smallest_feature_m)
        #: largest displacement (m) of any UAV between two checked intermediate CPs
        self.edge_check_spacing_m = float(edge_check_spacing_m)
        self.preparation_time_s = time.perf_counter() - t0


@dataclass
class RequestContext:
    """One request on a prepared scene: positions (m), rates (bit/s), speed (m/s)."""

    prepared: PreparedScene
    bs: np.ndarray
    ue: np.ndarray
    relays: int
    rate_bps: float
    r_cc_bps: float
    v_max_mps: float

    def __post_init__(self) -> None:
        pts = self.prepared.grid.points
        ch = self.prepared.channel
        self.bs = np.asarray(self.bs, dtype=float)
        self.ue = np.asarray(self.ue, dtype=float)
        #: c(q_BS, q) and c(q, q_UE) for every grid point q
        self.c_bs = ch.capacity(self.bs, pts)
        self.c_ue = ch.capacity(pts, self.ue)
        self.c_bs_ue = float(ch.capacity(self.bs, self.ue)[0])
        #: hop capacities needed for feasibility (r_k >= r_CC) and for connection
        self.thr_feasible = hop_thresholds(self.relays, self.r_cc_bps)
        self.thr_connect = hop_thresholds(self.relays, self.r_cc_bps, self.rate_bps)
        self.edges_checked = 0

    @property
    def grid(self) -> FlightGrid:
        """The flight grid."""
        return self.prepared.grid

    @property
    def capacity(self) -> np.ndarray:
        """Grid-to-grid capacity matrix (bit/s)."""
        return self.prepared.capacity

    # ------------------------------------------------------------- node lookups
    def positions(self, nodes: np.ndarray) -> np.ndarray:
        """(M, K, 3) positions of (M, K) node indices (-1 is the BS)."""
        idx = np.asarray(nodes)
        out = self.grid.points[np.clip(idx, 0, None)]
        out[idx < 0] = self.bs
        return out

    def node_hop_capacities(self, nodes: np.ndarray) -> np.ndarray:
        """(M, K+1) hop capacities of CPs given as (M, K) grid indices (-1: at the BS)."""
        idx = np.asarray(nodes, dtype=np.int64)
        m, k = idx.shape
        caps = np.empty((m, k + 1))
        first = idx[:, 0]
        caps[:, 0] = np.where(first < 0, np.inf, self.c_bs[np.clip(first, 0, None)])
        for j in range(1, k):
            a, b = idx[:, j - 1], idx[:, j]
            both = (a >= 0) & (b >= 0)
            c = np.where(
                both,
                self.capacity[np.clip(a, 0, None), np.clip(b, 0, None)],
                np.where(
                    (a < 0) & (b < 0),
                    np.inf,
                    self.c_bs[np.clip(np.maximum(a, b), 0, None)],
                ),
            )
            caps[:, j] = c
        last = idx[:, k - 1]
        caps[:, k] = np.where(last < 0, self.c_bs_ue, self.c_ue[np.clip(last, 0, None)])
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
    def edges_feasible(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Whether the UAVs can fly straight from CP ``a`` to CP ``b`` keeping r_k >= r_CC.

        ``a`` and ``b`` are (E, K, 3) positions. Each UAV's segment must avoid obstacle and
        no-fly interiors (exact), and the hop capacities must meet their thresholds at
        intermediate CPs spaced so that no UAV moves more than ``edge_check_spacing_m``
        between two of them. The end CPs are assumed feasible (they are roadmap nodes).
        """
        a = np.asarray(a, dtype=float)
        b = np.asarray(b, dtype=float)
        e, k = a.shape[0], a.shape[1]
        if e == 0:
            return np.zeros(0, dtype=bool)
        self.edges_checked += e
        ok = np.ones(e, dtype=bool)
        lo, hi = self.prepared.scene.flight_block_arrays
        moving = np.any(a != b, axis=2)  # (E, K)
        if lo.shape[0] and np.any(moving):
            ei, ki = np.nonzero(moving)
            hit = segments_blocked(a[ei, ki], b[ei, ki], lo, hi)
            ok[ei[hit]] = False
        if isinstance(self.prepared.channel, FreeSpaceLosChannel):
            return self._los_edges(a, b, ok)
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
        c0 = ch.capacity(np.broadcast_to(self.bs, (m, 3)), q[:, 0, :])
        bad |= c0 < self.thr_feasible[0]
        for hop in range(1, k):
            live = ~bad
            if not np.any(live):
                break
            c = ch.capacity(q[live, hop - 1, :], q[live, hop, :])
            bad[np.nonzero(live)[0][c < self.thr_feasible[hop]]] = True
        failed = np.unique(edge_of[bad])
        ok[failed] = False
        return ok

    def _los_edges(self, a: np.ndarray, b: np.ndarray, ok: np.ndarray) -> np.ndarray:
        """Exact-sound edge check on the LOS channel.

        Capacity there is free space (decreasing in distance) with line of sight; along a
        straight Q-space edge every hop length is convex in time, so it is largest at an
        end CP, which is feasible. What remains is line of sight throughout, checked on
        the swept link surfaces (:mod:`prfi_ros.planning.swept`).
        """
        lo, hi = self.prepared.scene.los_block_arrays
        k = a.shape[1]
        for hop in range(k):
            live = np.nonzero(ok)[0]
            if live.size == 0:
                break
            if hop == 0:
                p0 = p1 = np.broadcast_to(self.bs, (live.size, 3))
            else:
                p0, p1 = a[live, hop - 1], b[live, hop - 1]
            clear = swept_links_clear(p0, p1, a[live, hop], b[live, hop], lo, hi)
            ok[live[~clear]] = False
        return ok


def hop_name(hop: int, k: int) -> str:
    """Name of hop ``hop`` (0 … K) of a chain of ``k`` relays: BS→UAV-1, …, UAV-K→UE."""
    if hop == 0:
        return "BS→UAV-1"
    if hop == k:
        return f"UAV-{k}→UE"
    return f"UAV-{hop}→UAV-{hop + 1}"


def best_chain(ctx: RequestContext) -> tuple[list[int], np.ndarray]:
    """The grid chain q_1 … q_K that maximises r_UE, and its K + 1 hop margins (bit/s).

    Max-min dynamic programme over chains BS → q_1 → … → q_K → UE of grid points, with
    back-pointers: r_UE = min_j m_j where the margin of hop j is m_j = c_j − (K − j)·r_CC
    (what hop j leaves for the UE once the relays behind it took their r_CC). The hop with
    the smallest margin is the one that limits the chain.
    """
    k = ctx.relays
    rcc = ctx.r_cc_bps
    cap = ctx.capacity
    best = ctx.c_bs - k * rcc  # best r_UE bound with UAV-1 at each grid point
    back = []
    cols = np.arange(best.size)
    for hop in range(1, k):
        cand = np.minimum(best[:, None], cap - (k - hop) * rcc)  # (UAV-hop, UAV-hop+1)
        arg = np.argmax(cand, axis=0)
        back.append(arg)
        best = cand[arg, cols]
    final = np.minimum(best, ctx.c_ue)
    chain = [int(np.argmax(final))]
    for arg in reversed(back):
        chain.append(int(arg[chain[-1]]))
    chain.reverse()
    margins = np.empty(k + 1)
    margins[0] = ctx.c_bs[chain[0]] - k * rcc
    for hop in range(1, k):
        margins[hop] = cap[chain[hop - 1], chain[hop]] - (k - hop) * rcc
    margins[k] = ctx.c_ue[chain[-1]]
    return chain, margins


def limiting_hop_message(ctx: RequestContext) -> tuple[bool, str]:
    """Whether some grid configuration reaches the rate and, if not, which hop limits it.

    If even the best grid point of the BS→UAV-1 hop or of the UAV-K→UE hop falls short,
    that hop is named; otherwise the weakest hop of the best chain (:func:`best_chain`).
    Returns ``(reachable, message)``.
    """
    k = ctx.relays
    rate = ctx.rate_bps
    chain, margins = best_chain(ctx)
    top = float(max(margins.min(), 0.0))
    if top >= rate:
        return True, ""
    hop0 = float(ctx.c_bs.max()) - k * ctx.r_cc_bps
    hop_ue = float(ctx.c_ue.max())
    limits = []
    if hop0 < rate:
        limits.append(
            f"the BS→UAV-1 hop (the best grid point gets {max(hop0, 0):.4g} bit/s after {k} × r_CC)"
        )
    if hop_ue < rate:
        limits.append(f"the UAV-{k}→UE hop (the best grid point gets {hop_ue:.4g} bit/s)")
    if not limits:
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
