"""Planning-time benchmark on the paper city at the paper's settings (prints figures).

Usage: ``python benchmarks/plan_time.py [--draws 20] [--scaling-draws 10] [--no-scaling]``

Reports: per-scene preparation time; median and max planning time of PRFI over seeded
BS/UE draws at 100 Mbit/s (the paper's Fig. 4 draw,
``prfi_ros.experiments.draw_below_rate``); success count; peak memory (max RSS);
and a scaling table over flight grids of 1×, 2× and 4× the points and C = 500, 2000, 8000.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from prfi_ros.experiments.draws import draw_below_rate
from prfi_ros.planning import (
    Planner,
    PlannerSettings,
    PlanRequest,
    TomographicChannel,
    load_radio_profile,
    load_scene,
)

GRIDS = {"1x": (12, 12, 8), "2x": (17, 17, 8), "4x": (24, 24, 8)}
SAMPLES = (500, 2000, 8000)


def draws(scene, radio, n: int, rate: float, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` BS/UE pairs drawn as in the paper's Fig. 4 (seeded; ``draw_below_rate``)."""
    rng = np.random.default_rng(seed)
    channel = TomographicChannel(scene, radio)
    pairs = [draw_below_rate(rng, channel, rate) for _ in range(n)]
    return [(d.bs, d.ue) for d in pairs]


def run_case(scene, radio, settings, pairs, rate: float, planner_name: str = "prfi") -> dict:
    """Prepare once and plan every pair; returns timings (s) and the success count."""
    planner = Planner(scene, radio, settings)
    prep = planner.prepare()
    times, ok = [], 0
    for i, (bs, ue) in enumerate(pairs):
        t0 = time.perf_counter()
        res = planner.plan(PlanRequest(bs=bs, ue=ue, rate_bps=rate, seed=i, planner=planner_name))
        times.append(time.perf_counter() - t0)
        ok += res.ok
    return {
        "points": planner.grid.n_points,
        "prep": prep,
        "median": statistics.median(times),
        "max": max(times),
        "ok": ok,
        "n": len(pairs),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=20)
    parser.add_argument("--scaling-draws", type=int, default=10)
    parser.add_argument("--rate", type=float, default=100e6)
    parser.add_argument("--seed", type=int, default=2024)
    parser.add_argument("--no-scaling", action="store_true")
    args = parser.parse_args()

    scene = load_scene("paper_city")
    radio = load_radio_profile("paper")
    pairs = draws(scene, radio, args.draws, args.rate, args.seed)
    base = run_case(scene, radio, PlannerSettings(), pairs, args.rate)
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"paper city, paper settings (C=500, 50 neighbours), {args.rate / 1e6:g} Mbit/s")
    print(f"  flight grid points       {base['points']}")
    print(f"  preparation time         {base['prep']:.3f} s")
    print(
        f"  planning time            median {base['median'] * 1e3:.1f} ms, "
        f"max {base['max'] * 1e3:.1f} ms over {base['n']} draws"
    )
    print(f"  successes                {base['ok']}/{base['n']}")
    print(f"  peak memory (max RSS)    {peak_mb:.0f} MB")
    if args.no_scaling:
        return 0
    sp = pairs[: args.scaling_draws]
    print(f"\nscaling ({len(sp)} draws per cell): median / max planning time, preparation")
    print(
        f"  {'grid':>4} {'points':>6} {'C':>5} {'median ms':>10} {'max ms':>9} "
        f"{'prep s':>7} {'ok':>5}"
    )
    for gname, counts in GRIDS.items():
        for c in SAMPLES:
            r = run_case(
                scene, radio, PlannerSettings(grid_counts=counts, n_samples=c), sp, args.rate
            )
            print(
                f"  {gname:>4} {r['points']:>6} {c:>5} {r['median'] * 1e3:>10.1f} "
                f"{r['max'] * 1e3:>9.1f} {r['prep']:>7.2f} {r['ok']:>2}/{r['n']}",
                flush=True,
            )
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"\npeak memory over the whole run (max RSS): {peak_mb:.0f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
