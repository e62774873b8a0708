"""Where each relay takes off: a ring of ``takeoff_spacing_m`` around the launch point (m).

K relays cannot share one spot on the ground. By default they stand on a circle around
the launch point (:func:`~prfi_ros.planning.validation.launch_point`), neighbours
``takeoff_spacing_m`` apart (the chord), UAV-K on the side facing the UE, UAV-1 … UAV-(K−1)
around the circle from there. A ring point inside a building or a no-fly zone, or outside
the region, moves the ring: it is turned a little either way first, then its centre is
moved on rings of growing radius around the launch point (0.5 m steps, up to 100 m), as the launch
point itself is found. One relay, or a spacing of 0 (the paper's setting), takes off at the
launch point itself.

From their starts (take-off points, or positions in the air) the relays fly straight to
separate flight-grid points (:func:`separated_takeoff_points`), where PRFI's feasible
initialisation begins.

>>> import numpy as np
>>> offsets = ring_offsets(2, 6.0, 0.0)
>>> (offsets.round(6) + 0.0).tolist()  # UAV-1 west, UAV-2 east (towards a UE to the east)
[[-3.0, 0.0], [3.0, 0.0]]
>>> d = np.linalg.norm(ring_offsets(5, 6.0, 0.3) - np.roll(ring_offsets(5, 6.0, 0.3), 1, 0), axis=1)
>>> np.allclose(d, 6.0)
True
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from prfi_ros.planning.errors import InsideObstacleError, NoValidTrajectoryError
from prfi_ros.planning.scene import Scene
from prfi_ros.planning.separation import SEPARATION_TOLERANCE_M, edges_separated, pair_separation

if TYPE_CHECKING:
    from prfi_ros.planning.prepared import RequestContext

#: Step (m) of the rings of centres searched around the launch point.
CENTRE_STEP_M = 0.5

#: Farthest (m) the ring's centre may move from the launch point.
MAX_SHIFT_M = 100.0

#: Turns of the ring (rad) tried at each centre: 0, then ± multiples of this.
TURN_STEP_RAD = np.pi / 36

#: Largest turn tried either way (rad); beyond it the ring's centre moves instead.
MAX_TURN_RAD = np.pi / 2


def ring_radius_m(k: int, spacing_m: float) -> float:
    """Radius (m) of the circle on which ``k`` points are ``spacing_m`` apart (chord)."""
    if k < 2 or spacing_m <= 0:
        return 0.0
    return float(spacing_m / (2.0 * np.sin(np.pi / k)))


def ring_offsets(k: int, spacing_m: float, heading_rad: float) -> np.ndarray:
    """(K, 2) horizontal offsets (m) of the ring's points; UAV-K at ``heading_rad``.

    UAV-j (0-based) is at angle heading − 2π(K−1−j)/K, so the last UAV faces the heading
    (the UE) and the others follow around the circle.
    """
    r = ring_radius_m(k, spacing_m)
    angle = heading_rad - 2.0 * np.pi * (k - 1 - np.arange(k)) / max(k, 1)
    return np.column_stack([r * np.cos(angle), r * np.sin(angle)])


def free_takeoff(points: np.ndarray, scene: Scene) -> np.ndarray:
    """(N,) whether each (N, 3) point may be a take-off point: in the region, outside every
    building and no-fly zone (a ground-standing zone also holds the ground below it)."""
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    return scene.in_free_space(pts) & (scene.no_fly_index(pts) < 0)


def _turns() -> np.ndarray:
    steps = np.arange(1, round(MAX_TURN_RAD / TURN_STEP_RAD) + 1) * TURN_STEP_RAD
    return np.concatenate([[0.0], np.column_stack([steps, -steps]).ravel()])


def takeoff_ring(
    launch: np.ndarray, ue: np.ndarray, k: int, spacing_m: float, scene: Scene
) -> np.ndarray:
    """(K, 3) take-off points of ``k`` relays around ``launch`` (m), at its height.

    The ring faces ``ue`` (UAV-K nearest it); a blocked ring is turned, then moved (see
    the module text). Raises :class:`InsideObstacleError` on ``takeoff_spacing_m`` when no
    placement within the region is free.
    """
    launch = np.asarray(launch, dtype=float).reshape(3)
    if k < 2 or spacing_m <= 0:
        return np.repeat(launch[None, :], max(k, 1), axis=0)
    toward = np.asarray(ue, dtype=float)[:2] - launch[:2]
    heading = float(np.arctan2(toward[1], toward[0])) if np.any(toward != 0) else 0.0
    turns = _turns()
    # (R, K, 2) offsets for every turn of the ring
    offsets = np.stack([ring_offsets(k, spacing_m, heading + t) for t in turns])
    lo, hi = np.asarray(scene.region_lo), np.asarray(scene.region_hi)
    reach = min(float(np.linalg.norm(hi[:2] - lo[:2])), MAX_SHIFT_M)
    for radius in np.arange(0.0, reach + CENTRE_STEP_M, CENTRE_STEP_M):
        n = 1 if radius == 0 else max(8, int(np.ceil(2 * np.pi * radius / CENTRE_STEP_M)))
        angle = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
        centres = launch[:2] + radius * np.column_stack([np.cos(angle), np.sin(angle)])
        # (C, R, K, 3) candidate rings
        xy = centres[:, None, None, :] + offsets[None]
        pts = np.concatenate([xy, np.full((*xy.shape[:3], 1), launch[2])], axis=3)
        ok = free_takeoff(pts.reshape(-1, 3), scene).reshape(pts.shape[:3]).all(axis=2)
        if np.any(ok):
            r, c = np.argwhere(ok.T)[0]  # the smallest turn, then the first centre
            return pts[c, r]
    raise InsideObstacleError(
        "takeoff_spacing_m",
        f"no free ring of {k} take-off points {spacing_m:g} m apart fits in the region "
        f"within {reach:g} m of the launch point ({launch[0]:g}, {launch[1]:g}, {launch[2]:g}) m; "
        "give takeoff_points or a smaller spacing",
    )


#: Take-off grid points tried per relay (nearest to its start with a clear straight flight).
CANDIDATES_PER_RELAY = 48

#: Choices of UAV-K's take-off grid point from which the others are assigned.
ANCHORS = 12

#: When no assignment passes, the candidate lists and anchors are widened by this factor,
#: up to :data:`WIDENINGS` times, before failing (the next candidates farther away).
WIDEN_FACTOR = 4

#: Widenings tried (so at most 48·4² = 768 candidates per relay and 192 anchors).
WIDENINGS = 2


def _clear_nearest(
    ctx: RequestContext, cand: np.ndarray, start: np.ndarray, wanted: int = CANDIDATES_PER_RELAY
) -> np.ndarray:
    """Up to ``wanted`` grid indices nearest ``start`` reached straight."""
    pts = ctx.grid.points
    order = cand[np.argsort(np.linalg.norm(pts[cand] - start, axis=1), kind="stable")]
    scene = ctx.prepared.scene
    found: list[np.ndarray] = []
    n = 0
    for lo in range(0, order.size, 4 * wanted):
        chunk = order[lo : lo + 4 * wanted]
        if scene.flight_solids.empty:
            ok = np.ones(chunk.size, dtype=bool)
        else:
            a = np.broadcast_to(start, (chunk.size, 3))
            ok = ~scene.segments_blocked_flight(np.ascontiguousarray(a), pts[chunk])
        found.append(chunk[ok])
        n += int(ok.sum())
        if n >= wanted:
            break
    return np.concatenate(found)[:wanted] if found else np.zeros(0, np.int64)


def _assign(ctx: RequestContext, lists: list[np.ndarray], anchor: int) -> np.ndarray | None:
    """Grid points for UAV-(K−1) … UAV-1 given UAV-K's ``anchor``: each the nearest to its
    start whose point and straight flight keep the separation from those already chosen,
    and from which it serves the next UAV's point with its hop's threshold."""
    k, d = ctx.relays, ctx.min_separation_m
    pts, starts = ctx.grid.points, ctx.starts
    chosen = {k - 1: anchor}
    for j in range(k - 2, -1, -1):
        cand = lists[j]
        if cand.size == 0:
            return None
        ok = np.ones(cand.size, dtype=bool)
        for i, g in chosen.items():
            a = np.broadcast_to(np.stack([starts[j], starts[i]])[None], (cand.size, 2, 3))
            b = np.stack([pts[cand], np.broadcast_to(pts[g], (cand.size, 3))], axis=1)
            ok &= edges_separated(a, b, pair_separation(ctx.separation, j, i))
            if np.ndim(ctx.separation) != 0:  # a pair starting closer arrives d apart
                ok &= np.linalg.norm(pts[cand] - pts[g], axis=1) >= d - SEPARATION_TOLERANCE_M
        if np.any(ok):  # UAV-(j+1) must serve UAV-(j+2) there (r_CC for those behind it)
            live = np.nonzero(ok)[0]
            hop = ctx.pair_capacities(cand[live], np.full(live.size, chosen[j + 1]))
            ok[live[hop < ctx.thr_feasible[j + 1]]] = False
        if not np.any(ok):
            return None
        chosen[j] = int(cand[np.argmax(ok)])
    return np.array([chosen[j] for j in range(k)], dtype=np.int64)


def separated_takeoff_points(ctx: RequestContext, allowed: np.ndarray) -> np.ndarray:
    """(K,) grid points the relays fly to first, one each, from their own starts.

    Every relay flies straight from its start (``ctx.starts``) to its point; the joint
    flight (all arriving together, eq. 5) must pass the library's edge check, which keeps
    ``ctx.min_separation_m`` between every pair throughout, and the arrival configuration
    must keep r_k >= r_CC. UAV-K (which leads the tentative path) takes one of its
    :data:`ANCHORS` nearest clear points, the others the nearest compatible with it; the
    quickest joint flight that passes wins. If none does (near ones too close to each
    other, typically), the lists and anchors are widened by :data:`WIDEN_FACTOR`, up to
    :data:`WIDENINGS` times (``diagnostics["takeoff_widenings"]`` counts them). Raises
    :class:`NoValidTrajectoryError` on ``min_separation_m`` if none does then.
    """
    k = ctx.relays
    cand = np.nonzero(allowed)[0]
    for widen in range(WIDENINGS + 1):
        scale = WIDEN_FACTOR**widen
        found = _first_passing(ctx, cand, CANDIDATES_PER_RELAY * scale, ANCHORS * scale)
        if found is not None:
            ctx.takeoff_widenings = widen
            return found
        if cand.size <= ANCHORS * scale:
            break  # every candidate was tried, for every relay and as UAV-K's anchor
    raise NoValidTrajectoryError(
        "min_separation_m",
        f"no straight flights of the {k} relays from their starts to separate flight-grid "
        f"points keep {ctx.min_separation_m:g} m between them and r_CC to every relay "
        f"(up to {min(cand.size, CANDIDATES_PER_RELAY * scale)} points nearest each relay tried)",
    )


def _first_passing(
    ctx: RequestContext, cand: np.ndarray, per_relay: int, anchors: int
) -> np.ndarray | None:
    """The quickest assignment from ``per_relay`` candidates each and ``anchors`` choices
    of UAV-K's point whose joint flight passes the edge check, or None."""
    k = ctx.relays
    lists = [_clear_nearest(ctx, cand, ctx.starts[j], per_relay) for j in range(k)]
    combos = [c for g in lists[k - 1][:anchors] if (c := _assign(ctx, lists, int(g))) is not None]
    if not combos:
        return None
    nodes = np.unique(np.stack(combos), axis=0)
    nodes = nodes[ctx.is_feasible(nodes)]
    ends = ctx.grid.points[nodes]
    a = np.broadcast_to(ctx.starts, ends.shape)
    flight = np.linalg.norm(ends - a, axis=2).max(axis=1)
    order = np.argsort(flight, kind="stable")
    nodes, ends, a = nodes[order], ends[order], np.ascontiguousarray(a[order])
    ok = ctx.edges_feasible(a, ends)
    return nodes[int(np.argmax(ok))] if np.any(ok) else None
