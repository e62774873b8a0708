"""PRFI+ refinement of a roadmap path: the earliest connection and continuous shortcuts.

The roadmap path of PRFI (Sec. III-C) ends at a *grid* CP where the rate is met, and its
waypoints are grid CPs joined by straight Q-space steps timed by eq. (5). Two things make
it later than it needs to be, and both are repaired here without weakening a constraint:

* **Earliest connection.** r_UE usually reaches r_UE^min somewhere on the last steps,
  before their grid end. :func:`truncate_at_connection` samples the path densely (no UAV
  moves more than ``spacing_m`` between samples), finds the first sample that meets every
  hop threshold of the connection (``RequestContext.thr_connect``, which includes
  r_k >= r_CC) on the planning channel, bisects towards the previous sample, and ends the
  path at the earliest *verified* point. The UAVs hover there.
* **Shortcuts.** :func:`shortcut` replaces the part of the path between two times
  t_a < t_b (anywhere on the path, not only at waypoints) by the straight Q-space step
  from Q(t_a) to Q(t_b) when that step is shorter in eq. (5) time and passes the library's
  own edge check (:meth:`RequestContext.edges_feasible`: flight segments exact against
  obstacle and no-fly interiors; on the LOS channel line of sight on the swept links,
  :mod:`prfi_ros.planning.swept`, with hop lengths convex along the step; on the
  tomographic channel rates at intermediate CPs). Its end CPs lie on already checked
  steps, and their hop capacities are checked again here (r_k >= r_CC). A UAV still
  taking off (below F̄) may only shortcut to a point in F̄ (the segment then enters F̄
  once and stays, F̄'s box being convex), or stay put.

Every accepted change keeps (3b)–(3e) in continuous time: the new trajectory is a chain of
straight steps each of which passed the same check as a roadmap edge, flown at v_max by
the UAV that moves farthest (eq. 5). Candidates are evaluated in vectorised batches; the
best saving of each batch is applied and the path truncated again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from prfi_ros.planning.channels import Channel
from prfi_ros.planning.plan_types import Deadline
from prfi_ros.planning.prepared import RequestContext
from prfi_ros.planning.rates import hop_capacities
from prfi_ros.planning.separation import configs_separated

#: Relative slack for "shorter": a shortcut must save more than this fraction of a second.
_MIN_SAVING_S = 1e-6

#: Candidate shortcuts (those saving most time) settled per round: bounds the work.
_SETTLED_PER_ROUND = 16


def path_times(configs: np.ndarray, v_max_mps: float) -> np.ndarray:
    """Eq. (5) arrival times (s) at each of the (N, K, 3) CPs."""
    if configs.shape[0] < 2:
        return np.zeros(configs.shape[0])
    step = np.linalg.norm(np.diff(configs, axis=0), axis=2).max(axis=1) / v_max_mps
    return np.concatenate([[0.0], np.cumsum(step)])


def configs_at(configs: np.ndarray, times: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(M, K, 3) CPs at times ``t`` (s) on the lockstep path (held at its ends)."""
    t = np.clip(np.asarray(t, dtype=float), times[0], times[-1])
    if configs.shape[0] == 1:
        return np.repeat(configs, t.size, axis=0)
    idx = np.clip(np.searchsorted(times, t, side="right") - 1, 0, times.size - 2)
    span = times[idx + 1] - times[idx]
    w = np.where(span > 0, (t - times[idx]) / np.where(span > 0, span, 1.0), 1.0)
    w = np.clip(w, 0.0, 1.0)[:, None, None]
    return (1 - w) * configs[idx] + w * configs[idx + 1]


def _meets(
    channel: Channel, ctx: RequestContext, q: np.ndarray, thresholds: np.ndarray
) -> np.ndarray:
    """Whether every hop of each (M, K, 3) CP meets ``thresholds`` on ``channel``."""
    caps = hop_capacities(channel, ctx.bs, q, ctx.ue)
    return np.all(caps[:, : thresholds.size] >= thresholds, axis=1)


def feasible_configs(ctx: RequestContext, q: np.ndarray) -> np.ndarray:
    """Whether each (M, K, 3) CP has r_k >= r_CC for every UAV (planning channel) and
    every pair of UAVs ``ctx.min_separation_m`` apart (a pair of relays in the air
    that starts closer: its start distance)."""
    ok = configs_separated(q, ctx.separation)
    if np.any(ok):
        ok[ok] = _meets(ctx.prepared.channel, ctx, q[ok], ctx.thr_feasible[:-1])
    return ok


def connected_configs(
    ctx: RequestContext, q: np.ndarray, channel: Channel | None = None
) -> np.ndarray:
    """Whether each (M, K, 3) CP gives r_UE >= r_UE^min (and r_k >= r_CC) on ``channel``.

    ``channel`` is the one the connection is judged on (default: the planning channel).
    """
    return _meets(channel or ctx.prepared.channel, ctx, q, ctx.thr_connect)


def stretch_served(
    ctx: RequestContext, q: np.ndarray, channel: Channel | None = None
) -> np.ndarray:
    """(M,) whether UAV-K of each (M, K, 3) CP carries r_UE^min to every ``ue_stretch``
    point too, on ``channel`` (all True without a stretch): a walking UE's destination.
    T_c stays judged at ``ue`` (:func:`connected_configs`)."""
    if ctx.ue_stretch is None or q.shape[0] == 0:
        return np.ones(q.shape[0], dtype=bool)
    ch = channel or ctx.prepared.channel
    return ctx.ue_capacity(ch, q[:, -1, :]) >= ctx.thr_connect[-1]


def _in_fbar(ctx: RequestContext, q: np.ndarray) -> np.ndarray:
    """(M,) whether every UAV of each (M, K, 3) CP is in F̄."""
    scene = ctx.prepared.scene
    m, k = q.shape[0], q.shape[1]
    return scene.in_flight_region(q.reshape(-1, 3)).reshape(m, k).all(axis=1)


@dataclass
class Settled:
    """A path cut where it is done: T_c (s), the end time (s) and the (N, K, 3) path."""

    t_c: float
    t_end: float
    configs: np.ndarray

    def key(self) -> tuple[float, float]:
        """Lexicographic objective: connect first, then stop early."""
        return (self.t_c, self.t_end)


def settle(
    ctx: RequestContext,
    configs: np.ndarray,
    dt_s: float,
    channel: Channel | None = None,
    bisections: int = 12,
) -> Settled:
    """T_c of the eq. (5) timed path and the path cut at its earliest served hover.

    Samples at every multiple of ``dt_s`` (s) and at every waypoint time, exactly the
    times :func:`~prfi_ros.planning.evaluation.evaluate` samples, so ``t_c`` is the T_c
    the evaluation finds when ``channel`` is its channel. The path is then cut at the
    earliest time at or after T_c (scanned to 2^-bisections of a sample step, verified)
    where the rate is met with every UAV in F̄: the UAVs hover there serving the UE (a
    UAV may meet the rate while still climbing below the minimum fly height, but not
    hover there). A path that never
    meets the rate is returned whole with ``t_c`` = inf.
    """
    q = np.asarray(configs, dtype=float)
    times = path_times(q, ctx.v_max_mps)
    total = float(times[-1])
    ts = np.unique(np.concatenate([np.arange(0.0, total, dt_s), times]))
    at = configs_at(q, times, ts)
    met = connected_configs(ctx, at, channel)
    if not np.any(met):
        return Settled(math.inf, total, q)
    first = int(np.argmax(met))
    done = met & _in_fbar(ctx, at)
    done[:first] = False
    done[done] &= stretch_served(ctx, at[done], channel)
    if not np.any(done):
        return Settled(float(ts[first]), total, q)
    g = int(np.argmax(done))
    if g == 0:
        return Settled(0.0, 0.0, q[:1])
    lo, hi = float(ts[g - 1]), float(ts[g])
    # the earliest verified time: ``bisections`` halvings' resolution in two batched scans
    # of (lo, hi] (the first served sample of each; ``hi`` is served)
    per = max(2, math.ceil(2.0 ** (bisections / 2.0)))
    for _ in range(2):
        t = lo + (hi - lo) * np.arange(1, per + 1) / per
        p = configs_at(q, times, t)
        good = connected_configs(ctx, p, channel)
        good[good] &= _in_fbar(ctx, p[good])
        good[good] &= stretch_served(ctx, p[good], channel)
        good[-1] = True
        i = int(np.argmax(good))
        lo, hi = (lo if i == 0 else float(t[i - 1])), float(t[i])
    end = configs_at(q, times, np.array([hi]))
    cut = np.concatenate([q[times < hi], end], axis=0)
    return Settled(min(float(ts[first]), hi), hi, cut)


def _line_times(
    ctx: RequestContext,
    start: np.ndarray,
    targets: np.ndarray,
    dur: np.ndarray,
    dt_s: float,
    channel: Channel | None,
) -> tuple[np.ndarray, np.ndarray]:
    """T_c and the first served time in F̄ (s, inf if none) on straight steps to targets."""
    n = np.ceil(dur / dt_s - 1e-9).astype(np.int64)
    line = np.repeat(np.arange(dur.size), n)
    step = np.arange(line.size) - np.repeat(np.cumsum(n) - n, n) + 1
    t = np.minimum(step * dt_s, dur[line])
    frac = (t / dur[line])[:, None, None]
    pts = (1 - frac) * start[None] + frac * targets[line]
    met = connected_configs(ctx, pts, channel)
    t_c = np.full(dur.size, np.inf)
    t_end = np.full(dur.size, np.inf)
    np.minimum.at(t_c, line[met], t[met])
    done = met & (t >= t_c[line])
    done[done] &= _in_fbar(ctx, pts[done])
    done[done] &= stretch_served(ctx, pts[done], channel)
    np.minimum.at(t_end, line[done], t[done])
    return t_c, t_end


def sampled_keys(
    ctx: RequestContext, paths: list[np.ndarray], dt_s: float, channel: Channel | None = None
) -> list[tuple[float, float]]:
    """(T_c, end) of each path as :func:`settle` without bisection finds them, batched.

    One capacity evaluation for the samples of all paths (the per-call cost of a channel
    dominates small batches).
    """
    if not paths:
        return []
    v = ctx.v_max_mps
    samples, spans, totals = [], [], []
    for q in paths:
        times = path_times(q, v)
        total = float(times[-1])
        ts = np.unique(np.concatenate([np.arange(0.0, total, dt_s), times]))
        samples.append(configs_at(q, times, ts))
        spans.append(ts)
        totals.append(total)
    at = np.concatenate(samples, axis=0)
    met_all = connected_configs(ctx, at, channel)
    fbar_all = np.zeros(at.shape[0], dtype=bool)
    if np.any(met_all):
        fbar_all[met_all] = _in_fbar(ctx, at[met_all])
        fbar_all[fbar_all] &= stretch_served(ctx, at[fbar_all], channel)
    keys = []
    start = 0
    for ts, total in zip(spans, totals, strict=True):
        met = met_all[start : start + ts.size]
        done = met & fbar_all[start : start + ts.size]
        start += ts.size
        if not np.any(met):
            keys.append((math.inf, total))
            continue
        first = int(np.argmax(met))
        done[:first] = False
        if not np.any(done):
            keys.append((float(ts[first]), total))
            continue
        g = int(np.argmax(done))
        keys.append((0.0, 0.0) if g == 0 else (float(ts[first]), float(ts[g])))
    return keys


def direct_flights(
    ctx: RequestContext,
    start: np.ndarray,
    targets: np.ndarray,
    best: tuple[float, float],
    dt_s: float,
    channel: Channel | None = None,
    checks: int = 64,
) -> np.ndarray | None:
    """The best single straight step from ``start`` towards one of ``targets``, or None.

    Each target CP (M, K, 3) must be in F̄, feasible and served (on ``channel``). Along
    each step from ``start`` (K, 3), sampled every ``dt_s``, T_c is the first served
    sample and the end the first served sample in F̄; the ``checks`` steps best by
    (T_c, end), and better than ``best``, are checked up to their end with the library's
    edge check. Returns the (2, K, 3) path of the best that passes.
    """
    v = ctx.v_max_mps
    if targets.shape[0] == 0:
        return None
    keep = _in_fbar(ctx, targets) & feasible_configs(ctx, targets)
    keep[keep] &= connected_configs(ctx, targets[keep], channel)
    keep[keep] &= stretch_served(ctx, targets[keep], channel)
    targets = targets[keep]
    dur = np.linalg.norm(targets - start[None], axis=2).max(axis=1) / v
    cand = np.nonzero((dur > 0) & (dur < best[1] + dt_s))[0]
    if cand.size == 0:
        return None
    targets, dur = targets[cand], dur[cand]
    coarse = max(dt_s, best[1] / 12.0)
    if coarse > dt_s and cand.size > 2 * checks:
        # rank the steps on a coarse time grid first; refine the most promising
        t_c, t_end = _line_times(ctx, start, targets, dur, coarse, channel)
        fin = np.nonzero(np.isfinite(t_end))[0]
        fin = fin[np.lexsort((t_end[fin], t_c[fin]))][: 2 * checks]
        targets, dur = targets[fin], dur[fin]
    t_c, t_end = _line_times(ctx, start, targets, dur, dt_s, channel)
    score = np.nonzero(np.isfinite(t_end))[0]
    better = (t_c[score] < best[0] - 1e-9) | (
        (t_c[score] <= best[0] + 1e-9) & (t_end[score] < best[1] - 1e-6)
    )
    score = score[better]
    if score.size == 0:
        return None
    order = score[np.lexsort((t_end[score], t_c[score]))][:checks]
    ends = start[None] + (t_end[order] / dur[order])[:, None, None] * (targets[order] - start[None])
    a = np.ascontiguousarray(np.broadcast_to(start, ends.shape))
    ok = _entry_ok(ctx, a, ends) & feasible_configs(ctx, ends)
    if not np.any(ok):
        return None
    live = np.nonzero(ok)[0]
    passed = ctx.edges_feasible(a[live], ends[live])
    if not np.any(passed):
        return None
    win = int(live[int(np.argmax(passed))])
    return np.stack([start, ends[win]])


def _served_pairs(
    ctx: RequestContext,
    pts: np.ndarray,
    origin: np.ndarray,
    k: int,
    channel: Channel | None,
    nearest: int,
) -> np.ndarray:
    """(M, K, 3) CPs from candidate points ``pts`` (K = 1 or 2; else none).

    UAV-1 among the ``nearest`` points closest to ``origin`` whose BS hop carries the
    connection threshold on ``channel``, UAV-K likewise for the UE hop; all pairs.
    """
    if k not in (1, 2) or pts.shape[0] == 0:
        return np.zeros((0, k, 3))
    ch = channel or ctx.prepared.channel
    thr = ctx.thr_connect
    dist = np.linalg.norm(pts - origin, axis=1)
    first = np.nonzero(ch.capacity(ctx.bs, pts) >= thr[0])[0]
    last = np.nonzero(ctx.ue_capacity(ch, pts) >= thr[-1])[0]
    first = first[np.argsort(dist[first], kind="stable")[:nearest]]
    last = last[np.argsort(dist[last], kind="stable")[:nearest]]
    if k == 1:
        return pts[np.intersect1d(first, last)][:, None, :]
    ii, jj = np.meshgrid(first, last, indexing="ij")
    return np.stack([pts[ii.ravel()], pts[jj.ravel()]], axis=1)


def grid_targets(
    ctx: RequestContext, start: np.ndarray, channel: Channel | None = None, nearest: int = 16
) -> np.ndarray:
    """Target CPs for :func:`direct_flights` from the flight grid (:func:`_served_pairs`)."""
    return _served_pairs(ctx, ctx.grid.points, start[0], start.shape[0], channel, nearest)


def ball_targets(
    ctx: RequestContext,
    start: np.ndarray,
    radius_m: float,
    channel: Channel | None = None,
    lattice_m: float = 2.0,
    nearest: int = 24,
) -> np.ndarray:
    """Served CPs in F̄ with every UAV within ``radius_m`` of the take-off (K = 1, 2).

    Candidate points: a lattice of spacing ``lattice_m`` (at least radius/12) in F̄ within
    the ball around the take-off point ``start[0]`` (:func:`_served_pairs`).
    """
    k = start.shape[0]
    if not math.isfinite(radius_m) or radius_m <= 0:
        return np.zeros((0, k, 3))
    h = max(lattice_m, radius_m / 12.0)
    c0 = start[0]
    ax = np.arange(-radius_m, radius_m + 1e-9, h)
    g = np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), axis=-1).reshape(-1, 3) + c0
    g = g[np.linalg.norm(g - c0, axis=1) <= radius_m]
    g = g[ctx.prepared.scene.in_flight_region(g)]
    return _served_pairs(ctx, g, c0, k, channel, nearest)


def _entry_ok(ctx: RequestContext, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(E,) whether each UAV that starts outside F̄ stays put, ends in F̄, or ends in free
    space still below the minimum fly height (a take-off leg in parts; the segment then
    stays below F̄, the fly-height slab and the region being convex)."""
    scene = ctx.prepared.scene
    e, k = a.shape[0], a.shape[1]
    ok = np.ones(e, dtype=bool)
    z_min = float(scene.min_fly_height) - 1e-9
    for j in range(k):
        start_in = scene.in_flight_region(a[:, j, :])
        end_in = scene.in_flight_region(b[:, j, :])
        still = np.all(a[:, j, :] == b[:, j, :], axis=1)
        below = (a[:, j, 2] < z_min) & (b[:, j, 2] < z_min)
        below[below] &= scene.in_free_space(b[below, j, :])
        ok &= start_in & end_in | ~start_in & (end_in | still | below)
    return ok


def paths_feasible(ctx: RequestContext, paths: list[np.ndarray]) -> np.ndarray:
    """Whether each (N, K, 3) path keeps every constraint: each waypoint feasible
    (r_k >= r_CC, separation), each step entering F̄ properly and passing the library's
    edge check (:meth:`RequestContext.edges_feasible`). One batch for all paths."""
    if not paths:
        return np.zeros(0, dtype=bool)
    owner = np.concatenate([np.full(p.shape[0] - 1, i) for i, p in enumerate(paths)])
    a = np.concatenate([p[:-1] for p in paths], axis=0)
    b = np.concatenate([p[1:] for p in paths], axis=0)
    ok = np.ones(len(paths), dtype=bool)
    if owner.size == 0:
        return ok
    good = _entry_ok(ctx, a, b) & feasible_configs(ctx, b)
    ok[np.unique(owner[~good])] = False
    live = ok[owner]
    if np.any(live):
        passed = ctx.edges_feasible(a[live], b[live])
        ok[np.unique(owner[live][~passed])] = False
    return ok


def _splice(
    configs: np.ndarray, times: np.ndarray, ta: float, a: np.ndarray, tb: float, b: np.ndarray
) -> np.ndarray:
    """The path with its part between times ``ta`` and ``tb`` replaced by the step a → b."""
    before = configs[times < ta]
    after = configs[times > tb]
    return np.concatenate([before, a[None], b[None], after], axis=0)


def _dedupe(configs: np.ndarray) -> np.ndarray:
    keep = np.ones(configs.shape[0], dtype=bool)
    keep[1:] = np.any(np.abs(np.diff(configs, axis=0)) > 1e-12, axis=(1, 2))
    return configs[keep]


def shortcut(
    ctx: RequestContext,
    configs: np.ndarray,
    rng: np.random.Generator,
    deadline: Deadline,
    rounds: int = 12,
    batch: int = 32,
    dt_s: float = 0.1,
    channel: Channel | None = None,
) -> Settled:
    """Shortcut the (N, K, 3) path; returns it settled, never worse than the input's.

    Each round draws ``batch`` candidate pairs of times (the first round also tries every
    pair of waypoints), keeps the candidates that improve (T_c, end) and pass every check,
    and applies the best. Stops after ``rounds`` rounds, after two rounds without
    improvement, or when less than a tenth of the time budget is left.
    """
    v = ctx.v_max_mps
    cur = settle(ctx, configs, dt_s, channel)
    idle = 0
    for r in range(rounds):
        if deadline.budget_s is not None and deadline.remaining_s() < 0.1 * deadline.budget_s:
            break
        q = cur.configs
        times = path_times(q, v)
        total = float(times[-1])
        if total <= 0 or q.shape[0] < 3:
            break
        cand = [np.sort(rng.uniform(0.0, total, size=(batch, 2)), axis=1)]
        cand.append(np.column_stack([np.zeros(batch // 4), rng.uniform(0, total, batch // 4)]))
        if r == 0:
            ii, jj = np.triu_indices(times.size, k=2)
            cand.append(np.column_stack([times[ii], times[jj]]))
        pairs = np.concatenate(cand, axis=0)
        ta, tb = pairs[:, 0], pairs[:, 1]
        a = configs_at(q, times, ta)
        b = configs_at(q, times, tb)
        saving = (tb - ta) - np.linalg.norm(b - a, axis=2).max(axis=1) / v
        keep = saving > _MIN_SAVING_S
        keep[keep] &= _entry_ok(ctx, a[keep], b[keep])
        if np.any(keep):
            n = int(keep.sum())
            fe = feasible_configs(ctx, np.concatenate([a[keep], b[keep]], axis=0))
            keep[np.nonzero(keep)[0][~(fe[:n] & fe[n:])]] = False
        found = False
        if np.any(keep):
            idx = np.nonzero(keep)[0]
            idx = idx[np.argsort(-saving[idx], kind="stable")[:_SETTLED_PER_ROUND]]
            trials = []
            spliced = [_dedupe(_splice(q, times, ta[i], a[i], tb[i], b[i])) for i in idx]
            # ranked without bisection (the sampled end); the winner is bisected below
            for i, path, key in zip(
                idx, spliced, sampled_keys(ctx, spliced, dt_s, channel), strict=True
            ):
                if key < cur.key() and (key[0] < cur.t_c - 1e-9 or key[1] < cur.t_end - 1e-6):
                    trials.append((key, int(i), path))
            trials.sort(key=lambda x: x[:2])
            if trials:
                order = np.array([i for _, i, _ in trials])
                ok = ctx.edges_feasible(a[order], b[order])
                if np.any(ok):
                    cur = settle(ctx, trials[int(np.argmax(ok))][2], dt_s, channel)
                    found = True
        idle = 0 if found else idle + 1
        if idle >= 2:
            break
    return cur
