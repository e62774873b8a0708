"""Plans from the real planner, flown on paper: the replay keeps the link (paper eqs. 1-3).

For PRFI plans in the paper's city, each UAV's mission is replayed with the point-mass
model; the relay rates recomputed along the replays (tomographic channel, the paper's
evaluation channel) must keep r_k >= r_CC at every time, the replays must stay within 2 m
of the plan as flown (raised to the safe take-off height), and the UE must get its rate
once the relays hold their final positions.
"""

from __future__ import annotations

import numpy as np
import pytest

from prfi_ros.mission import (
    Origin,
    build_missions,
    max_deviation,
    parse_plan,
    replay_mission,
)
from prfi_ros.mission.flight_path import flight_path
from prfi_ros.planning import (
    Planner,
    PlanRequest,
    load_radio_profile,
    load_scene,
    make_channel,
    relay_rates,
)

ORIGIN = Origin(47.397742, 8.545594, 488.0)
REQUESTS = [
    ((5, 5, 0), (60, 95, 0), 1.6e8, 1),
    ((95, 5, 0), (30, 90, 0), 1.2e8, 2),
    ((30, 30, 0), (95, 95, 0), 1.6e8, 3),
]


@pytest.fixture(scope="module")
def world():
    scene = load_scene("paper_city")
    radio = load_radio_profile("paper")
    return Planner(scene, radio), make_channel("tomographic", scene, radio)


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
@pytest.mark.parametrize(("bs", "ue", "rate", "seed"), REQUESTS)
def test_rates_along_the_replay_keep_every_relay_connected(world, autopilot, bs, ue, rate, seed):
    planner, channel = world
    result = planner.plan(PlanRequest(bs=bs, ue=ue, rate_bps=rate, seed=seed)).to_json_dict()
    assert result["status"] == "success", result["message"]
    plan = parse_plan(result)
    r_cc = result["r_cc_bps"]
    missions = build_missions(plan, ORIGIN, autopilot)
    tracks = [replay_mission(m) for m in missions]
    for traj, track in zip(plan.trajectories, tracks, strict=True):
        gap, when = max_deviation(flight_path(traj), track)
        assert gap < 2.0, f"UAV {traj.uav}: {gap:.2f} m off the plan at {when:.1f} s"
    end = max(float(tr.t[-1]) for tr in tracks)
    times = np.union1d(np.concatenate([tr.t for tr in tracks]), np.arange(0.0, end + 0.05, 0.05))
    configs = np.stack([tr.position_at(times) for tr in tracks], axis=1)  # (T, K, 3)
    r, r_ue = relay_rates(channel, np.array(bs, float), configs, np.array(ue, float), r_cc)
    worst = np.unravel_index(np.argmin(r), r.shape)
    assert r.min() >= r_cc, f"UAV {worst[1] + 1} gets {r.min():.3g} bit/s at {times[worst[0]]}"
    assert r_ue[-1] >= rate * (1 - 1e-9)
    reached = times[np.argmax(r_ue >= rate * (1 - 1e-9))]
    assert reached <= result["connection_time_s"] + 1.0  # the missions keep the timing
