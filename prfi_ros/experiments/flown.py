"""How well flown relays kept their plan: the UE rate along recorded positions, lag, speed.

Input: the plan (its trajectories as flown after the release, i.e. raised to the safe
take-off height, see :func:`prfi_ros.mission.flight_path.flight_path`) and per relay a
recording of times (s, 0 = the synchronised release), positions (m, the scene's ENU frame)
and velocities (m/s). The UE rate is evaluated with the planning library's own channel
along the recorded positions (the paper's evaluation: tomographic channel).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from prfi_ros.mission.plan_file import Trajectory
from prfi_ros.mission.telemetry import Recording
from prfi_ros.planning import Channel, relay_rates


@dataclass(frozen=True)
class FlownReport:
    """Figures of one flight (s, m, m/s); per-relay lists are in relay order."""

    connection_time_s: float | None
    max_distance_m: list[float]
    max_distance_at_s: list[float]
    leg_max_speed_mps: list[list[float]]
    speed_limit_mps: float

    @property
    def over_limit(self) -> bool:
        """True if any relay flew faster than the limit on some leg."""
        return any(v > self.speed_limit_mps for legs in self.leg_max_speed_mps for v in legs)


def connection_time(
    channel: Channel,
    bs: Sequence[float],
    ue: Sequence[float],
    rate_bps: float,
    r_cc_bps: float,
    recordings: Sequence[Recording],
    step_s: float = 0.1,
) -> float | None:
    """First time (s) from which the UE gets ``rate_bps`` until the recording ends, or None."""
    end = min(float(r.t[-1]) for r in recordings)
    times = np.arange(0.0, end + 1e-9, step_s)
    configs = np.stack([r.position_at(times) for r in recordings], axis=1)
    _, r_ue = relay_rates(
        channel, np.asarray(bs, float), configs, np.asarray(ue, float), float(r_cc_bps)
    )
    ok = r_ue >= rate_bps * (1 - 1e-9)
    if not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    return float(times[bad[-1] + 1]) if bad.size else 0.0


def flown_report(
    paths: Sequence[Trajectory],
    recordings: Sequence[Recording],
    speed_limit_mps: float,
    *,
    channel: Channel | None = None,
    bs: Sequence[float] = (),
    ue: Sequence[float] = (),
    rate_bps: float = 0.0,
    r_cc_bps: float = 0.0,
    until_s: float | None = None,
) -> FlownReport:
    """Compare each recording with its path over time (both from the release).

    Distances are taken at the recording's samples up to ``until_s`` (default: the end of
    the recording); a leg's speed is the largest recorded 3-D speed while the plan is on it.
    """
    dist, at, legs = [], [], []
    for path, rec in zip(paths, recordings, strict=True):
        keep = rec.t <= (until_s if until_s is not None else rec.t[-1])
        t = rec.t[keep]
        gap = np.linalg.norm(path.position_at(t) - rec.xyz[keep], axis=1)
        worst = int(np.argmax(gap))
        dist.append(float(gap[worst]))
        at.append(float(t[worst]))
        speed = np.linalg.norm(rec.velocity[keep], axis=1)
        leg = np.searchsorted(path.t, t, side="right") - 1
        legs.append(
            [
                float(speed[leg == k].max()) if np.any(leg == k) else 0.0
                for k in range(max(len(path.t) - 1, 1))
            ]
        )
    t_c = None
    if channel is not None:
        t_c = connection_time(channel, bs, ue, rate_bps, r_cc_bps, recordings)
    return FlownReport(t_c, dist, at, legs, float(speed_limit_mps))
