"""PRFI+ destination search on a fine lattice: obstacle-aware reach, per-UAV shortest paths.

At high rates the configurations that serve the UE are few and lie off PRFI's coarse
flight grid (12 × 12 × 8 in the paper city), often down a street the relays cannot reach
in a straight line. This search spends the time PRFI leaves on them (K = 1, 2):

1. **Reach.** A lattice of spacing ``h`` over F̄ with its 26-neighbour flight edges (each
   segment checked exact against obstacle and no-fly interiors), built once per scene
   (:class:`FlightLattice`). Per request, Dijkstra from each relay's start (joined to the
   lattice points it reaches in one clear straight segment; from the ground a UAV enters F̄
   once, as in :func:`~prfi_ros.planning.refine._entry_ok`) gives g_k(p), the length of the
   shortest lattice flight to p. UAV-1's search stays on points in line of sight of the BS
   (it must keep r_1 >= r_CC on the LOS planning channel).
2. **Destinations.** UAV-1 candidates whose BS hop, UAV-K candidates whose UE hop carries
   the connection threshold on the judging channel, paired when the middle hop carries
   it on the judging channel and r_CC on the planning one (and the pair keeps
   ``min_separation_m``); ranked by max_k g_k / v_max, the arrival time of the relays
   flying their own shortest paths at v_max: the obstacle-aware form of the reachability
   bound (:mod:`prfi_ros.planning.bound`), minimised over the lattice.
3. **Paths.** For the best-ranked pairs each relay's lattice path is pulled tight (the
   farthest waypoint it reaches in a clear segment, repeatedly), and the relays fly them
   two ways: each at v_max on its own (waits none; the configuration path has breakpoints
   at every relay's waypoint times, so eq. (5) times it exactly so), and in lockstep
   (arrival together). Every step of the resulting configuration path is checked with the
   library's edge check (:meth:`~prfi_ros.planning.prepared.RequestContext.edges_feasible`),
   and the best by (T_c, end) on the judging channel is returned for the shortcuts of
   :mod:`prfi_ros.planning.refine` to polish.

Nothing here weakens a constraint: a returned path is a chain of straight Q-space steps
each of which passed the roadmap's edge check, from the relays' starts.
"""

from __future__ import annotations

import math
import weakref

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from prfi_ros.planning.channels import Channel
from prfi_ros.planning.grid import FlightGrid
from prfi_ros.planning.prepared import PreparedScene, RequestContext
from prfi_ros.planning.scene import Scene
from prfi_ros.planning.separation import configs_separated

#: Destination pairs whose paths are built and checked per request.
_PAIRS_TRIED = 24

#: UAV-1 destinations UAV-2 is kept in sight of, and its partners tried for each.
_LEADERS = 3
_FOLLOWERS = 4

#: CPs served on the way up tried, and hover CPs each is continued to.
_LOW_VIAS = 6
_LOW_HOVERS = 3

#: Largest lattice (slots over the region) built; the paper city at 2.5 m has 48,749.
MAX_LATTICE_SLOTS = 400_000

#: Relays' waypoint times closer than this (s) make one breakpoint.
_KNOT_MERGE_S = 1e-6

#: How much longer a 26-neighbour lattice path may be than the straight flight.
_LATTICE_DETOUR = 1.1

#: Pairs whose middle hop is evaluated at once.
_PAIR_CHUNK = 200_000


class FlightLattice:
    """Points of F̄ on a lattice of ``spacing_m`` (m) and their clear 26-neighbour edges."""

    def __init__(self, scene: Scene, spacing_m: float) -> None:
        # a flight grid of that spacing: points in F̄ off obstacle boundaries, clear edges
        grid = FlightGrid(scene, spacing=(spacing_m, spacing_m, spacing_m))
        self.spacing_m = float(spacing_m)
        #: lattice points in F̄ (m)
        self.points = grid.points
        #: (n, n) sparse edge lengths (m) of the clear 26-neighbour edges
        self.graph = grid.adjacency_csr
        self.tree = cKDTree(self.points)
        # free-space points below the minimum fly height (a take-off leg may pass there)
        z_low = grid.axes[2][
            (grid.axes[2] > float(scene.region_lo[2])) & (grid.axes[2] < scene.min_fly_height)
        ]
        low = np.stack(np.meshgrid(grid.axes[0], grid.axes[1], z_low, indexing="ij"), axis=-1)
        low = low.reshape(-1, 3)
        if low.size:
            low = low[scene.in_free_space(low)]
            solids = scene.flight_solids
            if not solids.empty:
                low = low[~solids.contains(low, closed=True)]
        #: lattice points in free space below F̄ (m), off obstacle boundaries
        self.low = low.reshape(-1, 3)


_LATTICES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def lattice_slots(scene: Scene, spacing_m: float) -> int:
    """How many lattice slots (points before the F̄ test) a lattice of ``spacing_m`` has."""
    extent = np.asarray(scene.region_hi, dtype=float) - np.asarray(scene.region_lo, dtype=float)
    return int(np.prod(np.floor(extent / spacing_m + 1e-9) + 1))


def lattice_of(prepared: PreparedScene, spacing_m: float) -> FlightLattice | None:
    """The scene's lattice of ``spacing_m`` (built on first use, kept with the scene), or
    None when it would exceed :data:`MAX_LATTICE_SLOTS` (a city-sized scene: the search
    is then skipped rather than building millions of points during a plan)."""
    per = _LATTICES.setdefault(prepared, {})
    if spacing_m not in per:
        big = lattice_slots(prepared.scene, spacing_m) > MAX_LATTICE_SLOTS
        per[spacing_m] = None if big else FlightLattice(prepared.scene, spacing_m)
    return per[spacing_m]


def prepare_lattice(prepared: PreparedScene, spacing_m: float) -> bool:
    """Build the scene's lattice of ``spacing_m`` now (see :func:`lattice_of`); True if it
    was not built before."""
    per = _LATTICES.get(prepared)
    if per is not None and spacing_m in per:
        return False
    lattice_of(prepared, spacing_m)
    return True


def _reach(
    lat: FlightLattice,
    scene: Scene,
    start: np.ndarray,
    allowed: np.ndarray,
    limit_m: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Shortest flight lengths (m) from ``start`` to the allowed lattice points.

    Returns (dist over all lattice points, inf where not reached; predecessor lattice
    index, -1 where the first step comes from the start; the start's joined points).
    """
    n = lat.points.shape[0]
    dist = np.full(n, np.inf)
    pred = np.full(n, -9999, dtype=np.int64)
    z_gap = max(0.0, float(scene.min_fly_height) - float(start[2]))
    near = np.asarray(lat.tree.query_ball_point(start, z_gap + 3.0 * lat.spacing_m), dtype=np.int64)
    near = near[allowed[near]] if near.size else near
    if near.size == 0:
        return dist, pred, near
    clear = ~scene.segments_blocked_flight(np.broadcast_to(start, (near.size, 3)), lat.points[near])
    near = near[clear]
    if near.size == 0:
        return dist, pred, near
    sub = np.nonzero(allowed)[0]
    local = np.full(n, -1, dtype=np.int64)
    local[sub] = np.arange(sub.size)
    g = lat.graph[sub][:, sub].tocoo()
    m = sub.size
    first = np.linalg.norm(lat.points[near] - start, axis=1)
    rows = np.concatenate([g.row, np.full(near.size, m)])
    cols = np.concatenate([g.col, local[near]])
    w = np.concatenate([g.data, np.maximum(first, 1e-9)])
    graph = csr_matrix((w, (rows, cols)), shape=(m + 1, m + 1))
    d, p = dijkstra(graph, directed=True, indices=m, return_predecessors=True, limit=limit_m)
    dist[sub] = d[:m]
    pp = p[:m]
    pred[sub] = np.where(pp == m, -1, np.where(pp >= 0, sub[np.clip(pp, 0, m - 1)], -9999))
    return dist, pred, near


def _lattice_path(pred: np.ndarray, end: int) -> list[int]:
    out = [end]
    while pred[out[-1]] >= 0:
        out.append(int(pred[out[-1]]))
    return out[::-1]


def _pull_tight(scene: Scene, pts: np.ndarray) -> np.ndarray:
    """The (N, 3) polyline with waypoints dropped while the flight segment stays clear."""
    out = [pts[0]]
    i = 0
    n = pts.shape[0]
    while i < n - 1:
        js = np.arange(i + 1, n)
        clear = ~scene.segments_blocked_flight(np.broadcast_to(pts[i], (js.size, 3)), pts[js])
        clear[0] = True  # lattice edges and the start's joins are clear by construction
        j = int(js[np.nonzero(clear)[0][-1]])
        out.append(pts[j])
        i = j
    return np.asarray(out)


def _timed(paths: list[np.ndarray], v: float, lockstep: bool) -> np.ndarray:
    """(N, K, 3) configuration path of relays flying ``paths`` (each (n_k, 3), from its start).

    Each relay flies its path at v_max (with ``lockstep``, all arrive together), with
    breakpoints at every relay's waypoint times, so eq. (5) times the result exactly.
    """
    times = []
    for p in paths:
        times.append(
            np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))]) / v
        )
    if lockstep:
        span = max(t[-1] for t in times)
        times = [t * (span / t[-1]) if t[-1] > 0 else t for t in times]
    knots = np.unique(np.concatenate(times))
    # knots closer than a microsecond would be steps of rounding noise (speeds off by %)
    knots = knots[np.concatenate([[True], np.diff(knots) > _KNOT_MERGE_S])]
    knots[-1] = max(t[-1] for t in times)
    cols = [
        np.stack([np.interp(knots, t, p[:, d]) for d in range(3)], axis=1)
        if t[-1] > 0
        else np.repeat(p[:1], knots.size, axis=0)
        for p, t in zip(paths, times, strict=True)
    ]
    return np.stack(cols, axis=1)


def retimed(configs: np.ndarray, v: float) -> np.ndarray:
    """The (N, K, 3) path with each relay flying its own polyline at v_max (no waits).

    Eq. (5) lockstep makes every relay arrive at each waypoint together, so a relay waits
    out the others' longer steps; flown on its own, each relay's arrival is its own path
    length / v_max. Same polylines, new configurations in between (to be checked again).
    """
    paths = []
    for k in range(configs.shape[1]):
        p = configs[:, k, :]
        keep = np.ones(p.shape[0], dtype=bool)
        keep[1:] = np.any(np.abs(np.diff(p, axis=0)) > 1e-12, axis=1)
        paths.append(p[keep])
    return _timed(paths, v, lockstep=False)


def _linked_pairs(
    ctx: RequestContext,
    pts: np.ndarray,
    d1: np.ndarray,
    d2: np.ndarray,
    a_idx: np.ndarray,
    b_idx: np.ndarray,
    judge: Channel,
    pairs: int,
) -> list[tuple[float, int, int]]:
    """The ``pairs`` cheapest (max(d1[a], d2[b]), a, b), a in ``a_idx`` and b in ``b_idx``,
    whose middle hop carries the connection threshold on ``judge`` and r_CC on the
    planning channel, and which keep the separation; sorted by cost."""
    prepared = ctx.prepared
    plan_ch = prepared.channel
    thr, thr_f = ctx.thr_connect, ctx.thr_feasible
    if a_idx.size == 0 or b_idx.size == 0:
        return []
    radius = prepared.radius_m(float(thr[1]))
    found: list[tuple[float, int, int]] = []
    # grow the cost threshold until enough linked pairs are found
    costs = np.unique(np.concatenate([d1[a_idx], d2[b_idx]]))
    t_lo = max(d1[a_idx].min(), d2[b_idx].min())
    costs = costs[costs >= t_lo]
    done = -np.inf
    step = max(1, costs.size // 16)
    ci = min(costs.size - 1, step - 1)
    while True:
        t = float(costs[ci])
        a = a_idx[d1[a_idx] <= t]
        b = b_idx[d2[b_idx] <= t]
        tree_b = cKDTree(pts[b])
        near = tree_b.query_ball_point(pts[a], radius)
        cnt = np.array([len(x) for x in near], dtype=np.int64)
        if cnt.sum():
            ii = np.repeat(a, cnt)
            jj = b[np.concatenate([np.asarray(x, dtype=np.int64) for x in near if len(x)])]
            cost = np.maximum(d1[ii], d2[jj])
            new = cost > done
            ii, jj, cost = ii[new], jj[new], cost[new]
            o = np.argsort(cost, kind="stable")[:_PAIR_CHUNK]
            ii, jj, cost = ii[o], jj[o], cost[o]
            for c0 in range(0, ii.size, 4096):
                sl = slice(c0, c0 + 4096)
                q = np.stack([pts[ii[sl]], pts[jj[sl]]], axis=1)
                ok = judge.capacity(q[:, 0], q[:, 1]) >= thr[1]
                ok[ok] &= plan_ch.capacity(q[ok, 0], q[ok, 1]) >= thr_f[1]
                ok[ok] &= configs_separated(q[ok], ctx.min_separation_m)
                for x in np.nonzero(ok)[0]:
                    found.append((float(cost[sl][x]), int(ii[sl][x]), int(jj[sl][x])))
                if len(found) >= pairs:
                    break
        done = t
        if len(found) >= pairs or ci == costs.size - 1:
            break
        ci = min(costs.size - 1, ci + step)
    found.sort()
    return found


def lattice_candidates(
    ctx: RequestContext,
    spacing_m: float,
    horizon_s: float,
    channel: Channel | None = None,
    pairs: int = _PAIRS_TRIED,
) -> list[np.ndarray]:
    """Configuration paths (each (N, K, 3), from ``ctx.starts``) to the best destinations.

    Only destinations the relays reach within ``horizon_s`` (s) on their lattice paths
    are considered. K = 1 or 2 (else none). Paths are not yet edge-checked.
    """
    k = ctx.relays
    if k not in (1, 2) or not math.isfinite(horizon_s) or horizon_s <= 0:
        return []
    prepared = ctx.prepared
    scene = prepared.scene
    lat = lattice_of(prepared, spacing_m)
    if lat is None:
        return []
    pts = lat.points
    judge = channel or prepared.channel
    plan_ch = prepared.channel
    thr, thr_f = ctx.thr_connect, ctx.thr_feasible
    v = ctx.v_max_mps
    # lattice paths are up to ~8 % longer than the flights they are pulled into
    limit = v * horizon_s * _LATTICE_DETOUR + 2.0 * spacing_m
    # candidates near enough to the take-off at all (straight-line reach)
    near0 = np.linalg.norm(pts - ctx.starts[0], axis=1) <= limit
    los_bs = np.zeros(pts.shape[0], dtype=bool)
    los_bs[near0] = plan_ch.capacity(ctx.bs, pts[near0]) >= thr_f[0]
    d1, p1, _ = _reach(lat, scene, ctx.starts[0], los_bs, limit)
    a_ok = np.isfinite(d1)
    a_ok[a_ok] = judge.capacity(ctx.bs, pts[a_ok]) >= thr[0]
    if k == 1:
        a_ok[a_ok] = ctx.ue_capacity(judge, pts[a_ok]) >= thr[-1]
        order = np.nonzero(a_ok)[0]
        order = order[np.argsort(d1[order], kind="stable")][:pairs]
        out = []
        for e in order:
            lp = pts[_lattice_path(p1, int(e))]
            out.append(_pull_tight(scene, np.vstack([ctx.starts[0][None], lp]))[:, None, :])
        return out
    near1 = np.linalg.norm(pts - ctx.starts[1], axis=1) <= limit
    d2, p2, _ = _reach(lat, scene, ctx.starts[1], near1, limit)
    b_ok = np.isfinite(d2)
    b_ok[b_ok] = ctx.ue_capacity(judge, pts[b_ok]) >= thr[-1]
    a_idx = np.nonzero(a_ok)[0]
    b_idx = np.nonzero(b_ok)[0]
    if a_idx.size == 0 or b_idx.size == 0:
        return []
    found = _linked_pairs(ctx, pts, d1, d2, a_idx, b_idx, judge, pairs)
    out = []
    seen = set()
    for _, i, j in found[:pairs]:
        if (i, j) in seen:
            continue
        seen.add((i, j))
        l1 = _pull_tight(scene, np.vstack([ctx.starts[0][None], pts[_lattice_path(p1, i)]]))
        l2 = _pull_tight(scene, np.vstack([ctx.starts[1][None], pts[_lattice_path(p2, j)]]))
        for lock in (False, True):
            out.append(_timed([l1, l2], v, lock))
    # UAV-2 kept in sight of UAV-1's destination: for the best few of those destinations,
    # its own search over the points in line of sight of it, and its best partners there
    firsts: list[int] = []
    for _, i, _ in found:
        if i not in firsts:
            firsts.append(i)
        if len(firsts) >= _LEADERS:
            break
    for i in firsts:
        allowed = near1.copy()
        allowed[allowed] = (
            plan_ch.capacity(np.broadcast_to(pts[i], (int(allowed.sum()), 3)), pts[allowed])
            >= thr_f[1]
        )
        d2a, p2a, _ = _reach(lat, scene, ctx.starts[1], allowed, limit)
        b = b_idx[np.isfinite(d2a[b_idx])]
        if b.size == 0:
            continue
        b = b[np.argsort(d2a[b], kind="stable")[: 8 * _FOLLOWERS]]
        q = np.stack([np.broadcast_to(pts[i], (b.size, 3)), pts[b]], axis=1)
        ok = judge.capacity(q[:, 0], q[:, 1]) >= thr[1]
        ok &= configs_separated(q, ctx.min_separation_m)
        l1 = _pull_tight(scene, np.vstack([ctx.starts[0][None], pts[_lattice_path(p1, i)]]))
        for j in b[ok][:_FOLLOWERS]:
            l2 = _pull_tight(
                scene, np.vstack([ctx.starts[1][None], pts[_lattice_path(p2a, int(j))]])
            )
            for lock in (False, True):
                out.append(_timed([l1, l2], v, lock))
    out += _served_on_the_way_up(ctx, lat, limit, judge, [(pts[i], pts[j]) for _, i, j in found])
    return out


def _served_on_the_way_up(
    ctx: RequestContext,
    lat: FlightLattice,
    limit_m: float,
    judge: Channel,
    hovers: list[tuple[np.ndarray, np.ndarray]],
) -> list[np.ndarray]:
    """Paths [start, Q, H]: straight take-off legs (lockstep) to a CP Q that serves the UE
    with a relay still below F̄, then on to a hover CP H (the best destinations found).

    T_c is defined by the rate alone; F̄ is only where the relays may fly once they have
    entered it. Q's relays are lattice points (in F̄ or below it) each reached from its
    start in one clear straight segment; Q ranked by max_k ‖q_k − start_k‖.
    """
    scene = ctx.prepared.scene
    if lat.low.shape[0] == 0 or not hovers:
        return []
    below = ctx.starts[:, 2] < float(scene.min_fly_height) - 1e-9
    if not np.any(below):
        return []
    pts = np.vstack([lat.points, lat.low])
    plan_ch = ctx.prepared.channel
    thr, thr_f = ctx.thr_connect, ctx.thr_feasible
    dist = []
    for k in range(2):
        d = np.linalg.norm(pts - ctx.starts[k], axis=1)
        live = np.nonzero(d <= limit_m)[0]
        if k == 0:
            live = live[plan_ch.capacity(ctx.bs, pts[live]) >= thr_f[0]]
            live = live[judge.capacity(ctx.bs, pts[live]) >= thr[0]]
        else:
            live = live[ctx.ue_capacity(judge, pts[live]) >= thr[-1]]
        start = np.broadcast_to(ctx.starts[k], (live.size, 3))
        live = live[~scene.segments_blocked_flight(start, pts[live])]
        out = np.full(pts.shape[0], np.inf)
        out[live] = d[live]
        dist.append(out)
    n_in = lat.points.shape[0]
    a_idx = np.nonzero(np.isfinite(dist[0]))[0]
    b_idx = np.nonzero(np.isfinite(dist[1]))[0]
    found = _linked_pairs(ctx, pts, dist[0], dist[1], a_idx, b_idx, judge, _PAIRS_TRIED)
    # only CPs with a relay below F̄ are new (the rest are direct flights to lattice CPs)
    found = [f for f in found if f[1] >= n_in or f[2] >= n_in][:_LOW_VIAS]
    seen_h: list[tuple[np.ndarray, np.ndarray]] = []
    for h in hovers:
        if not any(np.array_equal(h[0], x[0]) and np.array_equal(h[1], x[1]) for x in seen_h):
            seen_h.append(h)
        if len(seen_h) >= _LOW_HOVERS:
            break
    paths = []
    for _, i, j in found:
        via = np.stack([pts[i], pts[j]])
        for h in seen_h:
            paths.append(np.stack([ctx.starts, via, np.stack(h)]))
    return paths
