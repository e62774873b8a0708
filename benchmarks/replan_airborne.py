"""Replanning from the air, and what the take-off ring and separation cost (prints figures).

Usage: ``python benchmarks/replan_airborne.py [--draws 30] [--seed 1]``

On the paper city at the paper's planner settings (C = 500, 50 neighbours, LOS planning,
tomographic evaluation), over Fig. 4 draws (``draw_below_rate``) at 60, 100, 140 and
180 Mbit/s, two relays:

1. a plan from the ground, with the paper's take-off (all at the BS, no separation) and
   with the ring (6 m) and a 5 m separation: median / max planning time, successes, mean
   T_c;
2. a replan from the air: the configuration of the first plan at t = T_c / 2 is the new
   plan's ``start_config`` (same BS, UE, rate): median / max / 90th-percentile planning
   time, successes, mean T_c of the replan, the closest two relays come (exact).

Planning time is the CPU time of the planning process per plan (``time.process_time``;
on a shared machine wall time also counts other processes' load), per-scene preparation
excluded (done once before the loop); the wall-clock median (``planning_time_s``) is
printed beside it.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from prfi_ros.experiments.draws import draw_below_rate
from prfi_ros.planning import (
    PAPER_TAKEOFF,
    RING_TAKEOFF,
    Planner,
    PlannerSettings,
    PlanRequest,
    TomographicChannel,
    load_radio_profile,
    load_scene,
)

RATES = (60e6, 100e6, 140e6, 180e6)


def _plan(planner: Planner, request: PlanRequest, cpu: list[float]):
    t0 = time.process_time()
    result = planner.plan(request)
    cpu.append(time.process_time() - t0)
    return result


def _row(label: str, times: list[float], results: list) -> str:
    ok = [r for r in results if r.ok]
    wall = statistics.median(r.planning_time_s for r in results)
    tc = [r.connection_time_s for r in ok]
    closest = [r.min_relay_distance_m for r in ok]
    p90 = float(np.percentile(times, 90)) if times else float("nan")
    return (
        f"| {label} | {len(ok)}/{len(results)} | {statistics.median(times) * 1e3:.1f} | "
        f"{p90 * 1e3:.1f} | {max(times) * 1e3:.1f} | "
        f"{(statistics.mean(tc) if tc else float('nan')):.2f} | "
        f"{(min(closest) if closest else float('nan')):.2f} | {wall * 1e3:.1f} |"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=30, help="draws per rate (30)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--planner", default="prfi", help="prfi or prfi_plus (prfi)")
    args = parser.parse_args()
    scene = load_scene("paper_city")
    radio = load_radio_profile("paper")
    channel = TomographicChannel(scene, radio)
    rng = np.random.default_rng(args.seed)
    cases = [(draw_below_rate(rng, channel, r), r) for r in RATES for _ in range(args.draws)]
    print(
        "| case | successes | median plan (ms) | p90 (ms) | max (ms) | mean T_c (s) | "
        "closest relays (m) | median wall (ms) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for name, takeoff in (("paper take-off", PAPER_TAKEOFF), ("ring 6 m, 5 m apart", RING_TAKEOFF)):
        planner = Planner(scene, radio, PlannerSettings(**takeoff))
        planner.prepare()
        firsts, again, cpu_first, cpu_again = [], [], [], []
        for i, (d, rate) in enumerate(cases):
            req = dict(bs=d.bs, ue=d.ue, rate_bps=rate, seed=i, planner=args.planner)
            first = _plan(planner, PlanRequest(**req), cpu_first)
            firsts.append(first)
            if not first.ok or first.connection_time_s <= 0:
                continue
            t = 0.5 * first.connection_time_s
            config = [tr.position_at(t).tolist() for tr in first.trajectories]
            again.append(_plan(planner, PlanRequest(**req, start_config=config), cpu_again))
        print(_row(f"{name}: from the ground", cpu_first, firsts))
        print(_row(f"{name}: from the air at T_c/2", cpu_again, again))
    return 0


if __name__ == "__main__":
    sys.exit(main())
