"""The Helsinki target of issue 10: preparation, median plan, memory, share planned (prints).

Usage: ``python benchmarks/helsinki_target.py [--draws 20] [--budget 60] [--scene helsinki]``

Scene ``config/scenes/helsinki.yaml`` (446 OpenStreetMap buildings as polygon prisms,
about 1.05 × 1.70 km) at its grid spacing (the paper's 8.33 × 8.33 × 8.75 m); 20 seeded
BS/UE pairs on the ground, outside the buildings padded by 5 m, 300–900 m apart, planned
with PRFI at 60 Mbit/s, each with a time budget (a plan that runs out counts as not
planned). Targets: preparation ≤ 10 s, median plan ≤ 1 s, peak RSS ≤ 2 GB, ≥ 90 % planned.
The paper city's figures of the same run are printed beside them.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import sys
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.prep_scaling import ground_pairs, plan_pairs
from prfi_ros.planning import Planner, PlanRequest, load_radio_profile, load_scene


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="helsinki")
    parser.add_argument("--draws", type=int, default=20)
    parser.add_argument("--budget", type=float, default=60.0, help="time budget per plan, s")
    parser.add_argument("--rate", type=float, default=60e6)
    parser.add_argument("--seed", type=int, default=2026)
    args = parser.parse_args()
    radio = load_radio_profile("paper")

    city = Planner(load_scene("paper_city"), radio)
    city_prep = city.prepare()
    city_pairs = ground_pairs(city.scene, args.draws, 30.0, 120.0, args.seed)
    city_res = plan_pairs(city, city_pairs, args.rate, args.budget)

    scene = load_scene(args.scene)
    planner = Planner(scene, radio)
    c0 = time.process_time()
    prep = planner.prepare()
    prep_cpu = time.process_time() - c0
    pairs = ground_pairs(scene, args.draws, 300.0, 900.0, args.seed)
    codes: Counter[str] = Counter()
    times, cpu = [], []
    for i, (bs, ue) in enumerate(pairs):
        c = time.process_time()
        t = time.perf_counter()
        res = planner.plan(
            PlanRequest(bs=bs, ue=ue, rate_bps=args.rate, seed=i, time_budget_s=args.budget)
        )
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
        codes[res.error_code.name] += 1
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        print(
            f"  draw {i:2d}: {float(((bs - ue)[:2] ** 2).sum()) ** 0.5:5.0f} m, "
            f"{times[-1]:7.2f} s (CPU {cpu[-1]:6.2f} s), {res.error_code.name}, "
            f"RSS so far {rss:.0f} MB",
            flush=True,
        )
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    median = statistics.median(times)
    print(f"{args.scene}: {planner.grid.n_points:,} flight-grid points, {len(pairs)} draws")
    print(f"  preparation              {prep:.2f} s (CPU {prep_cpu:.2f} s)   target <= 10 s")
    print(f"  planning time            median {median:.2f} s, max {max(times):.2f} s  (<= 1 s)")
    print(f"  planning CPU time        median {statistics.median(cpu):.2f} s")
    print(f"  planned                  {codes['SUCCESS']}/{len(pairs)}   target >= 90 %")
    print(f"  outcomes                 {dict(codes)}")
    print(f"  peak memory (max RSS)    {peak:.0f} MB (whole process)   target <= 2 GB")
    print(
        f"paper city, same run: preparation {city_prep:.3f} s, median plan "
        f"{city_res['median_s'] * 1e3:.1f} ms, planned {city_res['planned']}/{city_res['n']} "
        "(pairs 30-120 m apart)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
