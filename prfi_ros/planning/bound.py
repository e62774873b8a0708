"""A lower bound on the connection time T_c of any trajectory (the reachability bound).

No relay can be farther from its take-off point than v_max·t at time t. So the UE cannot
be served before the earliest t at which *some* configuration with every relay within
v_max·t of the take-off point gives r_UE >= r_UE^min:

    T_lb = min { max_k ‖q_k − q_launch‖ / v_max : r_UE(q_1 … q_K) >= r_UE^min },

the minimum over configurations whose relays are in the region S, out of obstacle and
no-fly interiors and no higher than the maximum fly height. What makes it a bound
(relaxations of Problem 3): the relays fly straight at v_max (obstacles on the way are
ignored), the minimum fly height is ignored, r_k >= r_CC along the way (3d) is ignored,
and nothing ties consecutive times together. It is evaluated on the channel given (the
experiments use the evaluation channel, the tomographic one) with r_UE of eqs. (1)–(2).

The minimum is taken over a lattice of spacing ``h`` (m) over S. Each relay's distance is
reduced by h·√3/2 (the farthest a point of S is from its nearest lattice point), so for
an optimal configuration whose nearest lattice configuration also meets the rate the
result is ≤ its time: the bound stays valid against the lattice in the distance part.
The caveat is the rate part: r_UE is continuous but not Lipschitz (absorption along a
link grazing a building edge changes fast), so a configuration that meets the rate only
in a pocket smaller than the lattice could be missed, and then the value could exceed the
true infimum. Direct link: T_lb = 0 when the BS already serves the UE. With K >= 3 relays
the middle hops are relaxed too (a chain search over the lattice would cost |ball|² pairs
per hop): T_lb = max(earliest UAV-1 point with the BS hop, earliest UAV-K point with the
UE hop) / v_max, still a bound.

>>> from prfi_ros.planning import load_radio_profile, load_scene, TomographicChannel
>>> scene = load_scene("paper_city")
>>> ch = TomographicChannel(scene, load_radio_profile("paper"))
>>> lb = ReachabilityBound(scene, ch, lattice_m=5.0)
>>> round(lb.bound_s([5, 5, 0], [95, 95, 0], [5, 5, 0], 2, 100e6, 1e3, 2.5), 2)  # s
26.05
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from prfi_ros.planning.channels import Channel
from prfi_ros.planning.rates import hop_thresholds
from prfi_ros.planning.scene import Scene

#: Pairs of lattice points whose middle-hop capacity is evaluated at once.
_PAIR_CHUNK = 400_000


class ReachabilityBound:
    """The lattice of one scene (built once) and :meth:`bound_s` per request."""

    def __init__(self, scene: Scene, channel: Channel, lattice_m: float = 2.0) -> None:
        if not (math.isfinite(lattice_m) and lattice_m > 0):
            raise ValueError(f"lattice_m must be a positive number of metres, got {lattice_m}")
        self.scene = scene
        self.channel = channel
        self.lattice_m = float(lattice_m)
        lo = np.asarray(scene.region_lo, dtype=float)
        hi = np.asarray(scene.region_hi, dtype=float).copy()
        hi[2] = min(hi[2], float(scene.max_fly_height))
        axes = [np.arange(lo[i], hi[i] + 1e-9, lattice_m) for i in range(3)]
        pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        #: lattice points in S, out of obstacle and no-fly interiors, below the fly ceiling
        self.points = pts[scene.in_free_space(pts)]
        #: how far any point of the box is from its nearest lattice point (m)
        self.slack_m = 0.5 * math.sqrt(3.0) * lattice_m

    def bound_s(
        self,
        bs: np.ndarray,
        ue: np.ndarray,
        launch: np.ndarray,
        relays: int,
        rate_bps: float,
        r_cc_bps: float,
        v_max_mps: float,
    ) -> float:
        """T_lb (s) for ``relays`` relays taking off at ``launch`` (inf: no lattice CP serves)."""
        bs, ue, launch = (np.asarray(x, dtype=float).reshape(3) for x in (bs, ue, launch))
        ch = self.channel
        if float(ch.capacity(bs, ue)[0]) >= rate_bps:
            return 0.0
        thr = hop_thresholds(relays, r_cc_bps, rate_bps)
        pts = np.vstack([launch[None], self.points])
        rho = np.maximum(0.0, np.linalg.norm(pts - launch, axis=1) - self.slack_m)
        rho[0] = 0.0
        c_bs = ch.capacity(bs, pts)
        c_ue = ch.capacity(pts, ue)
        first = c_bs >= thr[0]
        last = c_ue >= thr[-1]
        if relays == 1:
            ok = first & last
            return float(rho[ok].min() / v_max_mps) if np.any(ok) else math.inf
        a_idx = np.nonzero(first)[0]
        b_idx = np.nonzero(last)[0]
        if a_idx.size == 0 or b_idx.size == 0:
            return math.inf
        if relays > 2:
            return float(max(rho[a_idx].min(), rho[b_idx].min()) / v_max_mps)
        mid_thr = float(thr[1])
        radius = float(ch.radio.max_distance_m(mid_thr)) if hasattr(ch, "radio") else math.inf
        radius = radius * (1 + 1e-9) + 1e-9

        def exists(t_m: float) -> bool:
            a = a_idx[rho[a_idx] <= t_m]
            b = b_idx[rho[b_idx] <= t_m]
            if a.size == 0 or b.size == 0:
                return False
            if np.intersect1d(a, b).size:
                return True  # both relays at one point: the middle hop is free
            tree = cKDTree(pts[b])
            step = max(1, _PAIR_CHUNK // max(b.size, 1))
            for s in range(0, a.size, step):
                src = a[s : s + step]
                near = tree.query_ball_point(pts[src], min(radius, 1e12))
                counts = np.array([len(x) for x in near], dtype=np.int64)
                if counts.sum() == 0:
                    continue
                ii = np.repeat(src, counts)
                jj = b[np.concatenate([np.asarray(x, dtype=np.int64) for x in near])]
                for c0 in range(0, ii.size, _PAIR_CHUNK):
                    cap = ch.capacity(
                        pts[ii[c0 : c0 + _PAIR_CHUNK]], pts[jj[c0 : c0 + _PAIR_CHUNK]]
                    )
                    if np.any(cap >= mid_thr):
                        return True
            return False

        # candidate values of max(rho_a, rho_b): the radii of A ∪ B, searched in order
        cands = np.unique(np.concatenate([rho[a_idx], rho[b_idx]]))
        lo_i = int(np.searchsorted(cands, max(rho[a_idx].min(), rho[b_idx].min())))
        hi_i = cands.size - 1
        if not exists(float(cands[hi_i])):
            return math.inf
        # exponential search from the smallest radius, then bisection
        step = 1
        probe = lo_i
        while probe < hi_i and not exists(float(cands[probe])):
            lo_i = probe + 1
            probe = min(hi_i, probe + step)
            step *= 2
        hi_i = probe
        while lo_i < hi_i:
            mid = (lo_i + hi_i) // 2
            if exists(float(cands[mid])):
                hi_i = mid
            else:
                lo_i = mid + 1
        return float(cands[lo_i] / v_max_mps)
