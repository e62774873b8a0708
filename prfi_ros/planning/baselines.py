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
"""

from __future__ import annotations

import numpy as np

from prfi_ros.planning.channels import Channel
from prfi_ros.planning.errors import InvalidArgumentError
from prfi_ros.planning.evaluation import positions_at, sample_times
from prfi_ros.planning.rates import relay_rates
from prfi_ros.planning.scene import Scene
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
) -> list[Trajectory]:
    """Untruncated trajectories of benchmark ``name`` (``benchmark1`` … ``benchmark3``).

    They start at ``launch`` (m; default the BS), where the relays take off, or each UAV at
    its own point of ``starts`` (K, 3), climbing straight up above it to h (the targets
    stay those above ``launch``).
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
        return [
            _straight(
                [own[j], tops[j], (1 - f) * top_bs + f * top_ue],
                v_max_mps,
            )
            for j, f in enumerate(np.arange(1, relays + 1) / (relays + 1))
        ]
    if name == "benchmark3":
        return [
            _straight([own[0], tops[0]], v_max_mps),
            _straight([own[1], tops[1], top_ue], v_max_mps),
        ]
    raise InvalidArgumentError("planner", f"unknown benchmark {name!r}")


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
