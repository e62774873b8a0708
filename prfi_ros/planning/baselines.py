"""The paper's benchmarks 1–3 (Sec. IV), flown at a fixed height h.

h is 41 m in the paper city, i.e. 1 m above the tallest building in general (raised to the
minimum fly height if that is higher). All UAVs take off vertically at the BS to h (a BS
outside the flight region: at its take-off point, the region's nearest free ground point,
and "above the BS" below means above that point; "above the UE" is above the region's point
nearest a UE outside the region), then:

* benchmark 1 (one UAV): flies to the midpoint between [x_BS, y_BS, h] and [x_UE, y_UE, h];
* benchmark 2 (K UAVs; the paper's K = 2): UAV-k flies to the point a fraction k/(K+1) of
  the way from above the BS to above the UE (2/3·BS + 1/3·UE and 1/3·BS + 2/3·UE for K = 2);
* benchmark 3 (two UAVs): UAV-1 stays above the BS, UAV-2 flies to above the UE.

Each flies at v_max and stops where the UE rate (on the evaluation channel) is maximum along
its trajectory. The benchmarks ignore r_CC and no-fly zones by construction; their
evaluation says whether they stayed feasible.

**With a minimum separation** ``d`` (not in the paper: every UAV starts at the BS there),
fixed points closer than ``d`` are moved apart by the least amount, and the flights are
timed so that every pair keeps ``d`` at every time (:func:`separate_benchmark`):

* benchmark 2's points, a fraction k/(K+1) of the way along the BS–UE line, are spread
  along that line about their centre to ``d`` apart when they are closer (the least
  total squared shift that keeps their order), then shifted along the line, as little as
  possible, back into the region;
* benchmark 3's UAV-2 goes at least ``d`` beyond UAV-1 on the line from UAV-1 to above
  the UE (UAV-1 does not move);
* the UAVs fly at once, as in the paper, if that keeps ``d`` throughout (exact closest
  approach, :func:`~prfi_ros.planning.separation.closest_approach`); otherwise benchmark
  2's points are offset as the take-off ring is (its formation, or the spread points
  moved across the BS–UE line as the ring's points are), then the horizontal legs are
  flown one after another, the others hovering at h, and last benchmark 2 flies in lanes
  (all across the line to lanes ``d`` apart, then all along it: :func:`_in_lanes`,
  which keeps ``d`` from any ring at one height), benchmark 3's UAV-2 side-steps around
  UAV-1 (:func:`_side_step`). If all of that breaks ``d``, the benchmark has no
  trajectory:
  :class:`~prfi_ros.planning.errors.SeparationViolationError`, never a flown row.
"""

from __future__ import annotations

import itertools

import numpy as np

from prfi_ros.planning.channels import Channel
from prfi_ros.planning.errors import InvalidArgumentError, SeparationViolationError
from prfi_ros.planning.evaluation import positions_at, sample_times
from prfi_ros.planning.rates import relay_rates
from prfi_ros.planning.scene import Scene
from prfi_ros.planning.separation import closest_approach
from prfi_ros.planning.trajectory import Trajectory


def benchmark_height(scene: Scene, height_m: float | None = None) -> float:
    """The benchmarks' flight height (m): 1 m above the tallest obstacle by default."""
    h = scene.tallest_obstacle_m + 1.0 if height_m is None else float(height_m)
    h = max(h, scene.min_fly_height)
    if h > scene.max_fly_height:
        raise InvalidArgumentError(
            "benchmark_height_m",
            f"benchmark height {h:g} m is above the maximum fly height {scene.max_fly_height:g} m",
        )
    return h


def _straight(points: list[np.ndarray], v_max: float) -> Trajectory:
    pts = np.asarray(points, dtype=float)
    keep = np.ones(pts.shape[0], dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(pts, axis=0), axis=1) > 0
    pts = pts[keep]
    dt = np.linalg.norm(np.diff(pts, axis=0), axis=1) / v_max
    return Trajectory(np.concatenate([[0.0], np.cumsum(dt)]), pts)


def _spread_1d(x: np.ndarray, d: float, fixed: int | None = None) -> np.ndarray:
    """Increasing ``x`` (m) unchanged if ``d`` apart, else spread ``d`` apart about their
    mean (or from ``x[fixed]``, which stays)."""
    k = x.size
    if k < 2 or np.all(np.diff(x) >= d):
        return x
    if fixed is None:
        return (np.arange(k) - 0.5 * (k - 1)) * d + x.mean()
    return x[fixed] + (np.arange(k) - fixed) * d


def _spread_along(
    points: np.ndarray, u: np.ndarray, d: float, scene: Scene, fixed: int | None = None
) -> np.ndarray:
    """(K, 3) ``points``, in order on a line of direction ``u``, moved to be ``d`` (m) apart.

    When two consecutive points are closer than ``d`` all are spread about their centre
    (or away from point ``fixed``, which stays): the least total squared shift keeping
    their order for the equally spaced points of the benchmarks. Then, without a fixed
    point, they are shifted together along ``u`` as little as possible to lie in the
    region (x, y); with one they stay (their evaluation says if they left F̄).
    """
    k = points.shape[0]
    along = (points - points[0]) @ u
    if k < 2 or np.all(np.diff(along) >= d):
        return points
    pos = _spread_1d(along, d, fixed)
    out = points + np.outer(pos - along, u)
    if fixed is not None:
        return out  # shifting back into the region would bring them closer to ``fixed``
    moved = np.ones(k, dtype=bool)
    lo, hi = np.asarray(scene.region_lo[:2]), np.asarray(scene.region_hi[:2])
    t_lo, t_hi = -np.inf, np.inf
    for c in range(2):  # the shifts t along u that keep every moved point inside on axis c
        if abs(u[c]) < 1e-12:
            continue
        ends = np.stack([(lo[c] - out[moved, c]) / u[c], (hi[c] - out[moved, c]) / u[c]])
        t_lo = max(t_lo, float(ends.min(axis=0).max()))
        t_hi = min(t_hi, float(ends.max(axis=0).min()))
    if t_lo <= t_hi:
        out[moved] += float(np.clip(0.0, t_lo, t_hi)) * u
    return out


def _waypoints(times: np.ndarray, points: list[np.ndarray]) -> Trajectory:
    """The trajectory through ``points`` at ``times`` (s), without the zero-length steps
    (a phase of no duration, e.g. a hover the relay need not wait)."""
    keep = np.concatenate([[True], np.diff(times) > 0])
    return Trajectory(times[keep], np.stack(points)[keep])


def _direction(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Horizontal unit vector from ``a`` to ``b`` (x if they share x, y)."""
    v = np.array([b[0] - a[0], b[1] - a[1], 0.0])
    n = float(np.linalg.norm(v))
    return v / n if n > 0 else np.array([1.0, 0.0, 0.0])


def _one_after_another(
    own: np.ndarray, tops: np.ndarray, targets: np.ndarray, v_max: float, order: list[int]
) -> list[Trajectory]:
    """All climb to their tops at once; then, in ``order``, each flies its horizontal leg
    while the others hover (those before it at their targets, those after at their tops)."""
    climb = np.linalg.norm(tops - own, axis=1) / v_max
    leg = np.linalg.norm(targets - tops, axis=1) / v_max
    begin = np.full(own.shape[0], float(climb.max()))
    for n, j in enumerate(order):
        begin[j] += float(sum(leg[i] for i in order[:n]))
    out = []
    for j in range(own.shape[0]):
        times = np.array([0.0, climb[j], begin[j], begin[j] + leg[j]])
        out.append(_waypoints(times, [own[j], tops[j], tops[j], targets[j]]))
    return out


def _in_lanes(
    own: np.ndarray, tops: np.ndarray, targets: np.ndarray, u: np.ndarray, d: float, v_max: float
) -> list[Trajectory]:
    """Benchmark 2 in lanes: after the climb, all move across the BS–UE line (direction
    ``u``) to lanes ``d`` (m) apart, in their order across it; when all are there, along
    it to their targets' places on the line. Every phase starts when all finished the
    previous one, so no pair comes closer than ``d`` if the tops are ``d`` apart at one
    height (the order across the line is kept, then the lanes hold them apart)."""
    w = np.array([-u[1], u[0], 0.0])
    across = (tops - tops[0]) @ w
    order = np.argsort(across, kind="stable")
    lane = np.empty_like(across)
    lane[order] = _spread_1d(across[order], d)
    side = tops + np.outer(lane - across, w)
    ends = side + np.outer((targets - side) @ u, u)
    legs = [
        np.linalg.norm(b - a, axis=1) / v_max for a, b in ((own, tops), (tops, side), (side, ends))
    ]
    begin = np.concatenate([[0.0], np.cumsum([float(t.max()) for t in legs])])
    out = []
    for j in range(own.shape[0]):
        times = np.array(
            [0.0, legs[0][j], begin[1], begin[1] + legs[1][j], begin[2], begin[2] + legs[2][j]]
        )
        out.append(_waypoints(times, [own[j], tops[j], tops[j], side[j], side[j], ends[j]]))
    return out


def _side_step(
    own: np.ndarray, tops: np.ndarray, targets: np.ndarray, u: np.ndarray, d: float, v_max: float
) -> list[Trajectory]:
    """Benchmark 3 around UAV-1: UAV-2 steps across the line (direction ``u``) to ``d``
    (m) from UAV-1 on its side, flies along it to the target's place, then across onto the
    target (at least ``d`` beyond UAV-1 along ``u``); UAV-1 hovers at its top. Every leg
    moves away from UAV-1 or passes it ``d`` apart, so it keeps ``d``."""
    w = np.array([-u[1], u[0], 0.0])
    lat = float((tops[1] - tops[0]) @ w)
    lane = (1.0 if lat >= 0 else -1.0) * max(abs(lat), d)
    side = tops[1] + (lane - lat) * w
    along = side + float((targets[1] - side) @ u) * u
    return [
        _straight([own[0], tops[0]], v_max),
        _straight([own[1], tops[1], side, along, targets[1]], v_max),
    ]


def _orders(movers: list[int], targets: np.ndarray, u: np.ndarray) -> list[list[int]]:
    """Orders of the horizontal legs tried: farthest target first, nearest first, then
    (up to 4 movers) every other permutation."""
    front = sorted(movers, key=lambda j: -float(targets[j] @ u))
    out = [front, front[::-1]]
    if len(movers) <= 4:
        out += [list(p) for p in itertools.permutations(front) if list(p) not in out]
    return out


def separate_benchmark(
    name: str,
    own: np.ndarray,
    tops: np.ndarray,
    targets: np.ndarray,
    u: np.ndarray,
    v_max_mps: float,
    min_separation_m: float,
    scene: Scene,
    launch_top: np.ndarray,
) -> list[Trajectory]:
    """Benchmark trajectories keeping ``min_separation_m`` (m) in continuous time.

    Tries, in turn, until one keeps the separation at every time (exact closest approach):
    the fixed ``targets`` (K, 3) moved apart (benchmark 2: spread along ``u``; benchmark
    3: UAV-2 beyond UAV-1) flown at once; benchmark 2 in its take-off formation (each
    target offset as its top is from ``launch_top``, above the launch point), then its
    spread points offset across the BS–UE line as the tops are (1, 1.5 and 2 times),
    flown at once; then all of these with the horizontal legs one after another
    (:func:`_orders`); last benchmark 2 in lanes (:func:`_in_lanes`), benchmark 3 with
    UAV-2 side-stepping UAV-1 (:func:`_side_step`). Raises
    :class:`SeparationViolationError` on ``min_separation_m`` when none does.
    """
    d = min_separation_m
    if name == "benchmark2":
        spread = _spread_along(targets, u, d, scene)
        offset = tops - launch_top
        offset[:, 2] = 0.0
        side = offset - np.outer(offset @ u, u)  # the offsets across the BS–UE line
        sets = [spread, targets + offset] + [spread + f * side for f in (1.0, 1.5, 2.0)]
    else:
        sets = [_spread_along(targets, u, d, scene, fixed=0)]
    first = None
    for goal in sets:
        trajs = [_straight([own[j], tops[j], goal[j]], v_max_mps) for j in range(own.shape[0])]
        closest = closest_approach(trajs)
        if closest.keeps(d):
            return trajs
        first = first or closest
    for goal in sets:
        movers = [j for j in range(own.shape[0]) if np.any(goal[j] != tops[j])]
        for order in _orders(movers, goal, u):
            trajs = _one_after_another(own, tops, goal, v_max_mps, order)
            if closest_approach(trajs).keeps(d):
                return trajs
    last = _in_lanes if name == "benchmark2" else _side_step
    trajs = last(own, tops, sets[0], u, d, v_max_mps)
    if closest_approach(trajs).keeps(d):
        return trajs
    assert first is not None
    raise SeparationViolationError(
        "min_separation_m",
        f"{name}: no flight to its fixed points, moved apart, keeps the separation, at once "
        "or one after another; at once " + first.describe(d),
    )


def benchmark_trajectories(
    name: str,
    scene: Scene,
    bs: np.ndarray,
    ue: np.ndarray,
    relays: int,
    v_max_mps: float,
    height_m: float | None = None,
    launch: np.ndarray | None = None,
    starts: np.ndarray | None = None,
    min_separation_m: float = 0.0,
) -> list[Trajectory]:
    """Untruncated trajectories of benchmark ``name`` (``benchmark1`` … ``benchmark3``).

    They start at ``launch`` (m; default the BS), where the relays take off, or each UAV at
    its own point of ``starts`` (K, 3), climbing straight up above it to h (the targets
    stay those above ``launch``). A ``min_separation_m`` > 0 (m) moves fixed points apart
    and times the flights to keep it (:func:`separate_benchmark`).
    """
    h = benchmark_height(scene, height_m)
    bs = np.asarray(bs if launch is None else launch, dtype=float)
    ue = np.asarray(ue, dtype=float)
    top_bs = np.array([bs[0], bs[1], h])
    k_uavs = {"benchmark1": 1, "benchmark3": 2}.get(name, relays)
    own = (
        np.repeat(bs[None, :], k_uavs, axis=0)
        if starts is None
        else np.asarray(starts, dtype=float).reshape(-1, 3)
    )
    tops = own.copy()
    tops[:, 2] = h
    # UAVs stay in the region: "above the UE" is above the region's point nearest a UE outside
    xy_lo, xy_hi = np.asarray(scene.region_lo[:2]), np.asarray(scene.region_hi[:2])
    top_ue = np.array([*np.clip(ue[:2], xy_lo, xy_hi), h])
    if name == "benchmark1":
        return [_straight([own[0], tops[0], 0.5 * (top_bs + top_ue)], v_max_mps)]
    if name == "benchmark2":
        fractions = np.arange(1, relays + 1) / (relays + 1)
        targets = np.stack([(1 - f) * top_bs + f * top_ue for f in fractions])
        u = _direction(top_bs, top_ue)
    elif name == "benchmark3":
        targets = np.stack([tops[0], top_ue])
        u = _direction(tops[0], top_ue)
    else:
        raise InvalidArgumentError("planner", f"unknown benchmark {name!r}")
    if min_separation_m > 0:
        return separate_benchmark(
            name, own, tops, targets, u, v_max_mps, min_separation_m, scene, top_bs
        )
    return [_straight([own[j], tops[j], targets[j]], v_max_mps) for j in range(targets.shape[0])]


def stop_at_best_rate(
    trajectories: list[Trajectory],
    channel: Channel,
    bs: np.ndarray,
    ue: np.ndarray,
    r_cc_bps: float,
    dt_s: float,
) -> list[Trajectory]:
    """Truncate all UAVs at the (first) time of maximum UE rate along their trajectories."""
    times = sample_times(trajectories, dt_s)
    _, r_ue = relay_rates(channel, bs, positions_at(trajectories, times), ue, r_cc_bps)
    t_best = float(times[int(np.argmax(r_ue))])
    return [tr.truncated(t_best) for tr in trajectories]
