"""The chain of K relays behind PRFI's feasible initialisation: its sets and its leaders.

Hop j (0 … K) of a configuration carries ``thr_feasible[j] = (K − j)·r_CC`` for r_k >= r_CC
and ``thr_connect[j] = (K − j)·r_CC + r`` for r_UE >= r (:func:`~.rates.hop_thresholds`).
The sets a UAV may be in follow from the BS side:

* A₁ = R(q_BS, K·r_CC), A_k = {q : c(q′, q) >= thr_feasible[k−1] for some q′ ∈ A_{k−1}}:
  where UAV-k may be in a feasible chain (necessary, not sufficient);
* B₁ = R(q_BS, K·r_CC + r), B_k likewise with thr_connect, within A_k: where UAV-k may be
  in a connecting chain; D_K = B_K ∩ R(q_UE, r) are the destinations of UAV-K.

For K = 2 these are the paper's R(q_BS, 2r_CC), N₂ = R(q_BS, 2r_CC, r_CC),
R(q_BS, 2r_CC + r) and D₂ (Sec. III-A). A follower UAV-j is planned to serve its leaders
UAV-(j+1) … UAV-K along their (already planned) path: :class:`Leaders`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prfi_ros.planning.prepared import RequestContext

#: Test D_K on demand where A_K is (:attr:`RequestContext.last_set_on_demand`).
FINAL_ON_DEMAND = True


@dataclass(frozen=True)
class ChainSets:
    """Masks over the grid: ``allowed[k−1]`` = A_k, ``dest[k−1]`` = B_k (k < K), D_K.

    On a large grid A_K (K >= 2) is not built (``allowed[-1]`` is None): membership is
    tested on demand (:meth:`in_last`; :attr:`RequestContext.last_set_on_demand`).
    """

    allowed: list[np.ndarray | None]
    dest: list[np.ndarray]
    final: np.ndarray
    #: on a large grid ``final`` holds candidates only (a superset of D_K: near the UE and
    #: within reach of B_{K−1}); :meth:`in_final` tells the members
    final_on_demand: bool = False

    def in_final(self, ctx: RequestContext, idx: np.ndarray) -> np.ndarray:
        """Whether grid points ``idx`` are in D_K."""
        idx = np.asarray(idx, dtype=np.int64)
        if not self.final_on_demand:
            return self.final[idx]
        k = ctx.relays
        thr = float(ctx.thr_connect[k - 1])
        return self.final[idx] & ctx.reach_member(self.dest[-1], thr, idx)

    def exact_final(self, ctx: RequestContext) -> np.ndarray:
        """D_K as a mask (built from the candidates when it is tested on demand)."""
        if not self.final_on_demand:
            return self.final
        out = np.zeros_like(self.final)
        cand = np.nonzero(self.final)[0]
        out[cand] = self.in_final(ctx, cand)
        return out

    def in_last(self, ctx: RequestContext, idx: np.ndarray) -> np.ndarray:
        """Whether grid points ``idx`` are in A_K."""
        last = self.allowed[-1]
        if last is not None:
            return last[np.asarray(idx, dtype=np.int64)]
        prev = self.allowed[-2]
        assert prev is not None
        return ctx.reach_member(prev, float(ctx.thr_feasible[ctx.relays - 1]), idx)


def chain_sets(ctx: RequestContext) -> ChainSets:
    """A_1 … A_K, B_1 … B_{K−1} and D_K of ``ctx`` (the K = 1, 2 sets are the paper's)."""
    k = ctx.relays
    rcc, rate = ctx.r_cc_bps, ctx.rate_bps
    near_ue = ctx.c_ue_near >= rate
    a1 = ctx.r_bs(k * rcc)
    b1 = ctx.r_bs(k * rcc + rate)
    if k == 1:
        return ChainSets([a1], [], b1 & near_ue)
    allowed: list[np.ndarray | None] = [a1]
    for hop in range(1, k):
        if hop == k - 1 and ctx.last_set_on_demand:
            allowed.append(None)
        else:
            allowed.append(ctx.reach_from(allowed[-1], float(ctx.thr_feasible[hop])))
    dest = [b1]
    for hop in range(1, k - 1):
        dest.append(ctx.reach_from(dest[-1], float(ctx.thr_connect[hop]), allowed[hop]))
    # D_K lies in A_K (B_{K−1} ⊆ A_{K−1}, thr_connect >= thr_feasible): no need to ask
    thr = float(ctx.thr_connect[k - 1])
    if ctx.last_set_on_demand and FINAL_ON_DEMAND:  # tested nearest first by the search
        return ChainSets(allowed, dest, ctx.within_reach(dest[-1], thr, near_ue), True)
    final = ctx.reach_from(dest[-1], thr, near_ue)
    return ChainSets(allowed, dest, final)


@dataclass(frozen=True)
class Leaders:
    """UAV-(j+1) … UAV-K along their path, which the follower UAV-j must serve.

    ``nodes`` is (N, K − j) grid indices, one row per layer n of the extended graph of
    eq. (4); column 0 is UAV-(j+1), which UAV-j serves with ``serve_bps`` = (K − j)·r_CC
    throughout and ``dest_bps`` = (K − j)·r_CC + r at the last layer.
    """

    nodes: np.ndarray
    relay: int
    serve_bps: float
    dest_bps: float

    @classmethod
    def of(cls, ctx: RequestContext, nodes: np.ndarray) -> Leaders:
        """The leaders ``nodes`` (N, m) or (N,) of the follower UAV-(K − m)."""
        nodes = np.asarray(nodes, dtype=np.int64)
        if nodes.ndim == 1:
            nodes = nodes[:, None]
        j = ctx.relays - nodes.shape[1]
        return cls(nodes, j, float(ctx.thr_feasible[j]), float(ctx.thr_connect[j]))

    @property
    def lead(self) -> np.ndarray:
        """(N,) grid indices of UAV-(j+1), the one UAV-j serves."""
        return self.nodes[:, 0]

    @property
    def n_layers(self) -> int:
        """Layers N of the extended graph."""
        return int(self.nodes.shape[0])

    def steps(self, ctx: RequestContext) -> np.ndarray:
        """(N − 1,) distance (m) the farthest-moving leader flies from layer n to n + 1."""
        pts = ctx.grid.points[self.nodes]
        return np.linalg.norm(np.diff(pts, axis=0), axis=2).max(axis=1)

    def edges_feasible(
        self,
        ctx: RequestContext,
        qa: np.ndarray,
        la: np.ndarray,
        qb: np.ndarray,
        lb: np.ndarray,
    ) -> np.ndarray:
        """Whether the follower at ``qa`` (E, 3) in layers ``la`` flies to ``qb`` in ``lb``
        with its leaders, keeping every hop from UAV-j on feasible in continuous time.

        For UAV-1 this is the whole chain (:meth:`RequestContext.edges_feasible`); above it,
        the hops UAV-j → … → UAV-K (the BS side is planned afterwards).
        """
        pts = ctx.grid.points
        a = np.concatenate([qa[:, None, :], pts[self.nodes[la]]], axis=1)
        b = np.concatenate([qb[:, None, :], pts[self.nodes[lb]]], axis=1)
        return ctx.edges_feasible(a, b, first_relay=self.relay)

    def with_follower(self, path: list[tuple[int, int]]) -> np.ndarray:
        """(Ñ, K − j + 1) nodes of UAV-j … UAV-K along the follower's (layer, grid) path."""
        return np.array([[q, *self.nodes[n]] for n, q in path], dtype=np.int64)
