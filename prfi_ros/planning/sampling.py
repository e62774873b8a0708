"""Q-space sampling: PRFI's draws around T_W^V (paper Sec. III-B) and plain PR's uniform ones.

PRFI, two relays: for each CP Q = [q₁, q₂] of T_W^V, ⌊C/Ñ⌋ CPs Q̃ = [q̃₁, q̃₂] are drawn:
q̃₁ from R(q_BS, 2r_CC) − {q₁} with probability ∝ 1/‖q̃₁ − q₁‖, independently q̃₂ from
R(q_BS, 2r_CC, r_CC) − {q₂} ∝ 1/‖q̃₂ − q₂‖, redrawn until q̃₂ ∈ R(q̃₁, r_CC). When one
of the two sets has at most one element, that UAV's sample is its sole element. With one
relay, q̃₁ is drawn from R(q_BS, r_CC) the same way. With K relays each q̃_k is drawn from
A_k − {q_k} (:mod:`.relay_chain`: A₁ = R(q_BS, K·r_CC), A_k the points some point of
A_{k−1} serves at (K − k + 1)·r_CC), independently, redrawn until every hop of the chain
is feasible: c(q̃_{k−1}, q̃_k) >= (K − k + 1)·r_CC for k = 2 … K.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from prfi_ros.planning.plan_types import Deadline
from prfi_ros.planning.prepared import RequestContext


@dataclass
class SampleStats:
    """What the sampler did: draws made, CPs accepted, and sets with a single element."""

    draws: int = 0
    accepted: int = 0
    rounds: int = 0
    single_element_uavs: list[int] = field(default_factory=list)
    set_sizes: list[int] = field(default_factory=list)


#: Entries (CPs × set points) of the inverse-distance CDFs held or computed at once.
CDF_CHUNK_ENTRIES = 4_000_000


class _InverseDistanceDraws:
    """Draws from a set ∝ 1/‖q − c_i‖ for each centre c_i (the point itself excluded).

    The cumulative weights of all centres are those of one (n_centres, |set|) matrix
    flattened with row i offset by i, searched once per draw (inverse-CDF sampling). They
    are computed in chunks of rows, and kept only if the whole matrix is small, so memory
    stays bounded on a large grid; the draws are the same either way.
    """

    def __init__(self, set_points: np.ndarray, centres: np.ndarray) -> None:
        self.set_points = set_points
        self.centres = centres
        self.n_cols = set_points.shape[0]
        self.step = max(1, CDF_CHUNK_ENTRIES // max(self.n_cols, 1))
        self.keep = centres.shape[0] * self.n_cols <= CDF_CHUNK_ENTRIES
        self._chunks: dict[int, np.ndarray] = {}

    def _flat(self, start: int) -> np.ndarray:
        got = self._chunks.get(start)
        if got is not None:
            return got
        stop = min(self.centres.shape[0], start + self.step)
        d = np.linalg.norm(self.set_points[None, :, :] - self.centres[start:stop, None, :], axis=2)
        with np.errstate(divide="ignore"):
            w = np.where(d > 0, 1.0 / d, 0.0)
        cdf = np.cumsum(w, axis=1)
        cdf /= cdf[:, -1:]
        cdf[:, -1] = 1.0
        flat = (cdf + np.arange(start, stop)[:, None]).ravel()
        if self.keep:
            self._chunks[start] = flat
        return flat

    def draw(self, rng: np.random.Generator, rows: np.ndarray) -> np.ndarray:
        """For each entry of ``rows``, a set index drawn ∝ 1/distance to ``centres[row]``."""
        u = rng.random(rows.size) + rows
        col = np.empty(rows.size, dtype=np.int64)
        chunk_of = rows // self.step
        for c in np.unique(chunk_of):
            sel = np.nonzero(chunk_of == c)[0]
            start = int(c) * self.step
            pos = np.searchsorted(self._flat(start), u[sel], side="right")
            col[sel] = pos + start * self.n_cols - rows[sel] * self.n_cols
        return np.clip(col, 0, self.n_cols - 1)


#: Sets with more points are drawn from by rejection over blocks (:class:`_BlockDraws`).
BLOCK_DRAWS_MIN_POINTS = 20_000

#: Blocks per axis of the largest extent of the set (block edge = extent / this).
BLOCKS_PER_EXTENT = 32


class _BlockDraws:
    """Draws from a set ∝ 1/‖q − c_i‖ (the point itself excluded), exactly, by rejection.

    The set is cut into cubic blocks. For centre c, every point q ≠ c of block b has
    1/‖q − c‖ <= u_b = 1/max(dist(c, box_b), m_c), where m_c is the smallest non-zero
    distance from c to the set; a block is drawn ∝ count_b·u_b, a point uniformly in it,
    and kept with probability (1/‖q − c‖)/u_b. Costs (centres × blocks), not
    (centres × points) as the cumulative weights of :class:`_InverseDistanceDraws` do.
    """

    def __init__(self, set_points: np.ndarray, centres: np.ndarray) -> None:
        self.set_points = set_points
        self.centres = centres
        lo = set_points.min(axis=0)
        edge = max(float(np.ptp(set_points, axis=0).max()) / BLOCKS_PER_EXTENT, 1e-9)
        cell = np.floor((set_points - lo) / edge).astype(np.int64)
        key = (cell[:, 0] * (cell[:, 1].max() + 1) + cell[:, 1]) * (cell[:, 2].max() + 1)
        _, inv, self.count = np.unique(key + cell[:, 2], return_inverse=True, return_counts=True)
        self.order = np.argsort(inv, kind="stable")
        self.start = np.cumsum(self.count) - self.count
        pts = set_points[self.order]
        box_lo = np.minimum.reduceat(pts, self.start, axis=0)
        box_hi = np.maximum.reduceat(pts, self.start, axis=0)
        nearest, _ = cKDTree(set_points).query(centres, k=min(2, set_points.shape[0]))
        nearest = nearest.reshape(centres.shape[0], -1)
        m_c = np.where(nearest[:, 0] > 0, nearest[:, 0], nearest[:, -1])
        gap = np.maximum(box_lo[None] - centres[:, None], centres[:, None] - box_hi[None])
        #: (centres, blocks) the distance below which no point of the block lies (m)
        self.floor = np.maximum(np.linalg.norm(np.maximum(gap, 0.0), axis=2), m_c[:, None])
        mass = self.count[None, :] / self.floor
        cdf = np.cumsum(mass, axis=1)
        cdf /= cdf[:, -1:]
        cdf[:, -1] = 1.0
        self.n_blocks = self.count.size
        self.flat = (cdf + np.arange(centres.shape[0])[:, None]).ravel()

    def draw(self, rng: np.random.Generator, rows: np.ndarray) -> np.ndarray:
        """For each entry of ``rows``, a set index drawn ∝ 1/distance to ``centres[row]``."""
        out = np.empty(rows.size, dtype=np.int64)
        todo = np.arange(rows.size)
        while todo.size:
            r = rows[todo]
            pos = np.searchsorted(self.flat, rng.random(todo.size) + r, side="right")
            b = np.clip(pos - r * self.n_blocks, 0, self.n_blocks - 1)
            k = np.minimum(
                (rng.random(todo.size) * self.count[b]).astype(np.int64), self.count[b] - 1
            )
            i = self.order[self.start[b] + k]
            d = np.linalg.norm(self.set_points[i] - self.centres[r], axis=1)
            keep = (d > 0) & (rng.random(todo.size) * d < self.floor[r, b])
            out[todo[keep]] = i[keep]
            todo = todo[~keep]
        return out


def sampling_sets(ctx: RequestContext) -> list[np.ndarray]:
    """Grid indices each UAV samples from: A_1 … A_K (R(q_BS, K r_CC) and, for K = 2, N₂).

    Where A_K is tested on demand (:attr:`RequestContext.last_set_on_demand`, a large
    grid) UAV-K samples the whole grid instead: a draw is kept only if
    c(q̃_{K−1}, q̃_K) >= r_CC with q̃_{K−1} ∈ A_{K−1}, which puts q̃_K in A_K, so the
    kept CPs have the same distribution as when drawn from A_K (only more are drawn).
    """
    a = ctx.r_bs(ctx.relays * ctx.r_cc_bps)
    sets = [a]
    for hop in range(1, ctx.relays):
        if hop == ctx.relays - 1 and ctx.last_set_on_demand:
            sets.append(np.ones(ctx.grid.n_points, dtype=bool))
        else:
            sets.append(ctx.reach_from(sets[-1], float(ctx.thr_feasible[hop])))
    return [np.nonzero(s)[0] for s in sets]


def sample_around_path(
    ctx: RequestContext,
    configs: np.ndarray,
    n_samples: int,
    rng: np.random.Generator,
    deadline: Deadline,
    max_rounds: int = 200,
) -> tuple[np.ndarray, SampleStats]:
    """⌊C/Ñ⌋ CPs around each of the Ñ CPs ``configs`` (Ñ, K, 3); returns (M, K) grid indices."""
    k = ctx.relays
    n_tilde = configs.shape[0]
    per_cp = n_samples // n_tilde if n_tilde else 0
    stats = SampleStats()
    sets = sampling_sets(ctx)
    stats.set_sizes = [int(s.size) for s in sets]
    if per_cp == 0 or any(s.size == 0 for s in sets):
        return np.zeros((0, k), dtype=np.int64), stats
    pts = ctx.grid.points
    weights: list[_InverseDistanceDraws | _BlockDraws | None] = []
    for j, s in enumerate(sets):
        if s.size <= 1:
            stats.single_element_uavs.append(j + 1)
            weights.append(None)
            continue
        if s.size > BLOCK_DRAWS_MIN_POINTS:
            weights.append(_BlockDraws(pts[s], configs[:, j, :]))
        else:
            weights.append(_InverseDistanceDraws(pts[s], configs[:, j, :]))
    need = np.full(n_tilde, per_cp, dtype=np.int64)
    out: list[np.ndarray] = []
    factor = 1.5
    for _ in range(max_rounds):
        if not np.any(need > 0):
            break
        deadline.check("Q-space sampling")
        stats.rounds += 1
        rows = np.repeat(np.arange(n_tilde), np.ceil(need * factor).astype(np.int64))
        cand = np.empty((rows.size, k), dtype=np.int64)
        for j, s in enumerate(sets):
            draws = weights[j]
            cand[:, j] = s[0] if draws is None else s[draws.draw(rng, rows)]
        stats.draws += rows.size
        ok = np.ones(rows.size, dtype=bool)
        for hop in range(1, k):
            live = np.nonzero(ok)[0] if hop > 1 else slice(None)
            cap = ctx.pair_capacities(cand[live, hop - 1], cand[live, hop])
            if hop == 1:
                ok = cap >= ctx.thr_feasible[1]
            else:
                ok[live] = cap >= ctx.thr_feasible[hop]
        acc_rows, acc = rows[ok], cand[ok]
        # keep at most need[i] accepted samples per CP i (first ones in draw order)
        order = np.argsort(acc_rows, kind="stable")
        acc_rows, acc = acc_rows[order], acc[order]
        first = np.searchsorted(acc_rows, np.arange(n_tilde))
        rank = np.arange(acc_rows.size) - first[acc_rows]
        keep = rank < need[acc_rows]
        out.append(acc[keep])
        np.subtract.at(need, acc_rows[keep], 1)
        rate = ok.mean() if ok.size else 0.0
        factor = min(50.0, 1.2 / max(rate, 0.02))
    samples = np.concatenate(out) if out else np.zeros((0, k), dtype=np.int64)
    stats.accepted = int(samples.shape[0])
    return samples, stats


def sample_uniform(
    ctx: RequestContext,
    n_samples: int,
    rng: np.random.Generator,
    deadline: Deadline,
    max_rounds: int = 200,
) -> tuple[np.ndarray, SampleStats]:
    """Plain PR: ``n_samples`` feasible CPs drawn uniformly from the grid Q-space Q_G.

    Each UAV's position is uniform over the enabled grid points; CPs violating
    r_k >= r_CC are rejected (so the accepted ones are uniform over the feasible CPs).
    """
    k = ctx.relays
    n = ctx.grid.n_points
    stats = SampleStats(set_sizes=[n] * k)
    out: list[np.ndarray] = []
    need = int(n_samples)
    rate = 0.5
    for _ in range(max_rounds):
        if need <= 0:
            break
        deadline.check("Q-space sampling")
        stats.rounds += 1
        m = int(min(2_000_000, max(64, np.ceil(need * 1.2 / max(rate, 1e-4)))))
        cand = rng.integers(0, n, size=(m, k))
        ok = ctx.is_feasible(cand)
        stats.draws += m
        rate = max(float(ok.mean()), 1e-4)
        acc = cand[ok][:need]
        out.append(acc)
        need -= acc.shape[0]
    samples = np.concatenate(out) if out else np.zeros((0, k), dtype=np.int64)
    stats.accepted = int(samples.shape[0])
    return samples, stats
