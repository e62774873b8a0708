"""Judge any trajectory under any channel: rates over time, T_c and validity (eqs. 3b–3e).

A plan made on the LOS model can be evaluated on the tomographic one, as in the paper.
Rates are sampled on a uniform time grid (plus every waypoint time). Validity needs:
r_k >= r_CC at every sample (3d), no leg faster than v_max (3e), every position in F̄ (3b;
before a UAV first reaches F̄ it is taking off and need only stay out of obstacles and
no-fly zones) and every leg clear of obstacle and no-fly interiors (checked exactly), every
pair of UAVs at least ``min_separation_m`` apart at every time (exact closest approach,
:mod:`prfi_ros.planning.separation`), and a finite connection time.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from prfi_ros.planning.channels import Channel
from prfi_ros.planning.rates import hop_capacities, rates_from_capacities
from prfi_ros.planning.scene import Scene
from prfi_ros.planning.separation import Separation, closest_approach
from prfi_ros.planning.trajectory import Trajectory

#: Relative slack when comparing rates and speeds with their limits.
RELATIVE_TOLERANCE = 1e-9


@dataclass
class Evaluation:
    """What :func:`evaluate` finds; rates in bit/s, times in s."""

    times: np.ndarray
    relay_rates_bps: np.ndarray
    ue_rate_bps: np.ndarray
    connection_time_s: float
    feasible_rates: bool
    speed_ok: bool
    positions_ok: bool
    max_speed_mps: float
    final_ue_rate_bps: float
    problems: list[str] = field(default_factory=list)
    #: closest two UAVs come (m, exact; inf with one UAV)
    min_relay_distance_m: float = float("inf")
    #: every pair kept the required separation at every time
    separation_ok: bool = True

    @property
    def valid(self) -> bool:
        """Feasible (3b–3e), separated, with a finite connection time."""
        return (
            self.feasible_rates
            and self.speed_ok
            and self.positions_ok
            and self.separation_ok
            and bool(np.isfinite(self.connection_time_s))
        )


def sample_times(trajectories: list[Trajectory], dt_s: float) -> np.ndarray:
    """Uniform times 0, dt, … up to the last waypoint, merged with every waypoint time."""
    t_end = max(tr.duration_s for tr in trajectories)
    grid = np.arange(0.0, t_end + 0.5 * dt_s, dt_s) if t_end > 0 else np.zeros(1)
    allt = np.concatenate([grid, *[tr.times for tr in trajectories], [t_end]])
    return np.unique(np.clip(allt, 0.0, t_end))


def positions_at(trajectories: list[Trajectory], times: np.ndarray) -> np.ndarray:
    """(T, K, 3) positions of the K UAVs at the given times."""
    return np.stack([tr.position_at(times) for tr in trajectories], axis=1)


def evaluate(
    trajectories: list[Trajectory],
    channel: Channel,
    bs: np.ndarray,
    ue: np.ndarray,
    rate_bps: float,
    r_cc_bps: float,
    v_max_mps: float,
    dt_s: float = 0.1,
    scene: Scene | None = None,
    min_separation_m: Separation = 0.0,
) -> Evaluation:
    """Rates r_k(t), r_UE(t) on a uniform grid of step ``dt_s`` (s), T_c and validity.

    ``min_separation_m`` (m): the distance every pair of UAVs must keep (0: not required;
    the closest approach is reported either way), or a (K, K) matrix of each pair's
    (:func:`~prfi_ros.planning.separation.start_separation`).
    """
    scene = scene if scene is not None else channel.scene
    times = sample_times(trajectories, dt_s)
    pos = positions_at(trajectories, times)
    caps = hop_capacities(channel, bs, pos, ue)
    r, r_ue = rates_from_capacities(caps, r_cc_bps)
    problems: list[str] = []

    feasible = bool(np.all(r >= r_cc_bps * (1 - RELATIVE_TOLERANCE)))
    if not feasible:
        t_bad, k_bad = np.argwhere(r < r_cc_bps * (1 - RELATIVE_TOLERANCE))[0]
        problems.append(
            f"UAV-{k_bad + 1} rate {r[t_bad, k_bad]:.4g} bit/s < r_CC at t = {times[t_bad]:.2f} s"
        )
    reached = np.nonzero(r_ue >= rate_bps * (1 - RELATIVE_TOLERANCE))[0]
    t_c = float(times[reached[0]]) if reached.size else float("inf")
    if not reached.size:
        problems.append(f"UE rate never reaches {rate_bps:.4g} bit/s")

    speeds = [tr.leg_speeds() for tr in trajectories]
    max_speed = float(max((s.max() if s.size else 0.0) for s in speeds))
    speed_ok = max_speed <= v_max_mps * (1 + RELATIVE_TOLERANCE) + 1e-12
    if not speed_ok:
        problems.append(f"speed {max_speed:.4g} m/s exceeds v_max {v_max_mps} m/s")

    positions_ok = True
    for k, tr in enumerate(trajectories):
        in_fbar = scene.in_flight_region(pos[:, k, :])
        entered = np.maximum.accumulate(in_fbar)
        free = scene.in_free_space(pos[:, k, :])
        ok = np.where(entered, in_fbar, free)
        if not np.all(ok):
            positions_ok = False
            bad = int(np.argmin(ok))
            problems.append(f"UAV-{k + 1} leaves the flight region at t = {times[bad]:.2f} s")
        if tr.positions.shape[0] > 1:
            hit = scene.segments_blocked_flight(tr.positions[:-1], tr.positions[1:])
            if np.any(hit):
                positions_ok = False
                problems.append(f"UAV-{k + 1} leg {int(np.argmax(hit))} crosses an obstacle")
    closest = closest_approach(trajectories)
    worst = (
        closest
        if np.ndim(min_separation_m) == 0
        else closest_approach(trajectories, min_separation_m)
    )
    separation_ok = worst.keeps(min_separation_m)
    if not separation_ok:
        problems.append(worst.describe(min_separation_m))
    return Evaluation(
        times=times,
        relay_rates_bps=r,
        ue_rate_bps=r_ue,
        connection_time_s=t_c,
        feasible_rates=feasible,
        speed_ok=speed_ok,
        positions_ok=positions_ok,
        max_speed_mps=max_speed,
        final_ue_rate_bps=float(r_ue[-1]),
        problems=problems,
        min_relay_distance_m=closest.distance_m,
        separation_ok=separation_ok,
    )
