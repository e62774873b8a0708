"""The relay-chain rates of eqs. (1)–(2), for any number K of relays, vectorised.

Hop 0 is BS→UAV-1, hop k is UAV-k→UAV-(k+1), hop K is UAV-K→UE. With decode-and-forward
and r_CC consumed by each UAV,

    r_1 = c_0,  r_k = max(0, min(r_{k-1} − r_CC, c_{k-1})),  r_UE = max(0, min(r_K − r_CC, c_K)).

>>> import numpy as np
>>> caps = np.array([[300.0, 200.0, 150.0]])  # BS→1, 1→2, 2→UE
>>> r, r_ue = rates_from_capacities(caps, r_cc_bps=10.0)
>>> r.tolist(), r_ue.tolist()
([[300.0, 200.0]], [150.0])
>>> hop_thresholds(2, r_cc_bps=1.0, rate_bps=100.0).tolist()
[102.0, 101.0, 100.0]
"""

from __future__ import annotations

import numpy as np

from prfi_ros.planning.channels import Channel


def rates_from_capacities(capacities: np.ndarray, r_cc_bps: float) -> tuple[np.ndarray, np.ndarray]:
    """Rates from hop capacities: (..., K+1) bit/s -> (r_k (..., K), r_UE (...)) bit/s."""
    caps = np.asarray(capacities, dtype=float)
    k_relays = caps.shape[-1] - 1
    r = np.empty((*caps.shape[:-1], k_relays))
    prev = caps[..., 0]
    r[..., 0] = prev
    for k in range(1, k_relays):
        prev = np.maximum(0.0, np.minimum(prev - r_cc_bps, caps[..., k]))
        r[..., k] = prev
    r_ue = np.maximum(0.0, np.minimum(prev - r_cc_bps, caps[..., k_relays]))
    return r, r_ue


def hop_capacities(
    channel: Channel, bs: np.ndarray, configs: np.ndarray, ue: np.ndarray
) -> np.ndarray:
    """Capacities (bit/s) of every hop of every configuration.

    ``configs`` is (M, K, 3): M configuration points of K UAVs. Returns (M, K+1).
    """
    q = np.asarray(configs, dtype=float)
    m, k_relays = q.shape[0], q.shape[1]
    bs = np.broadcast_to(np.asarray(bs, dtype=float), (m, 1, 3))
    ue = np.broadcast_to(np.asarray(ue, dtype=float), (m, 1, 3))
    chain = np.concatenate([bs, q, ue], axis=1)  # (M, K+2, 3)
    a = chain[:, :-1, :].reshape(-1, 3)
    b = chain[:, 1:, :].reshape(-1, 3)
    return channel.capacity(a, b).reshape(m, k_relays + 1)


def relay_rates(
    channel: Channel, bs: np.ndarray, configs: np.ndarray, ue: np.ndarray, r_cc_bps: float
) -> tuple[np.ndarray, np.ndarray]:
    """Eqs. (1)–(2) for (M, K, 3) configurations: (r_k (M, K), r_UE (M,)) in bit/s."""
    return rates_from_capacities(hop_capacities(channel, bs, configs, ue), r_cc_bps)


def hop_thresholds(k_relays: int, r_cc_bps: float, rate_bps: float = 0.0) -> np.ndarray:
    """Minimum capacity (bit/s) of each of the K+1 hops for r_k >= r_CC (and r_UE >= rate).

    Hop j (0-based, j < K) must carry ``(K − j)·r_CC + rate``; the UE hop carries ``rate``.
    The conditions are necessary and sufficient: r_k >= r_CC for all k and r_UE >= rate
    hold exactly when every hop meets its threshold. With ``rate = 0`` the UE hop is free.
    """
    j = np.arange(k_relays + 1)
    thr = (k_relays - j) * float(r_cc_bps) + float(rate_bps)
    return thr.astype(float)
