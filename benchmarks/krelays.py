"""PRFI and benchmark 2 with K = 1 … 6 relays on the experiments' Fig. 4 draws (prints figures).

Usage: ``python benchmarks/krelays.py [--mc 10] [--rates 20 100 160 180 190 210] [--relays 1 2 3]
[--planners prfi benchmark2] [--seed 0]``

Every method plans the same draws (``prfi experiment kfig``: the Fig. 4 seeds and draws,
the tomographic evaluation) with the same planner seed. Per rate and K: P_fail, mean T_c
over the successes, and the median and max planning time; then per K the mean T_c over the
realizations where every K succeeds (the fair comparison of K against K) and the median
planning time over all rates. Targets (issue 11): K = 3 P_fail = 0 up to 180 Mbit/s and at
most half of K = 2's above; mean T_c not growing with K.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from prfi_ros.experiments import ExperimentConfig, draw_request
from prfi_ros.experiments.runner import Worker


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mc", type=int, default=10, help="realizations per rate")
    ap.add_argument("--rates", type=float, nargs="+", default=(20, 100, 160, 180, 190, 210))
    ap.add_argument("--relays", type=int, nargs="+", default=(1, 2, 3, 4, 5, 6))
    ap.add_argument("--planners", nargs="+", default=("prfi", "benchmark2"))
    ap.add_argument("--seed", type=int, default=0, help="run seed (as prfi experiment --seed)")
    args = ap.parse_args()
    cfg = ExperimentConfig(figure="kfig", points=tuple(args.rates), mc=args.mc, seed=args.seed)
    worker = Worker(cfg)
    methods = [(p, k) for p in args.planners for k in args.relays]
    tc: dict[tuple[str, int, float], dict[int, float]] = {}
    plan_s: dict[tuple[str, int], list[float]] = {m: [] for m in methods}
    print("| r_UE^min (Mbit/s) | planner | K | P_fail | E[T_c] (s) | median (max) plan (ms) |")
    print("|---|---|---|---|---|---|")
    for rate in args.rates:
        draws = [worker.draw(rate, i) for i in range(args.mc)]
        for p, k in methods:
            got: dict[int, float] = {}
            times = []
            for i, (seed, d) in enumerate(draws):
                res = worker.planner.plan(
                    draw_request(d, seed, rate * 1e6, k, p, cfg.time_budget_s)
                )
                times.append(res.planning_time_s)
                if res.status == "success" and math.isfinite(res.connection_time_s):
                    got[i] = res.connection_time_s
            tc[(p, k, rate)] = got
            plan_s[(p, k)] += times
            mean = f"{np.mean(list(got.values())):.1f}" if got else "–"
            print(
                f"| {rate:g} | {p} | {k} | {1 - len(got) / args.mc:.2f} | {mean} | "
                f"{1e3 * statistics.median(times):.0f} ({1e3 * max(times):.0f}) |",
                flush=True,
            )
    print("\nOver the realizations where every K of a planner succeeds: mean T_c (s)\n")
    print(
        "| planner | r_UE^min (Mbit/s) | n | " + " | ".join(f"K = {k}" for k in args.relays) + " |"
    )
    print("|---|---|---|" + "---|" * len(args.relays))
    for p in args.planners:
        for rate in args.rates:
            common = set.intersection(*(set(tc[(p, k, rate)]) for k in args.relays))
            cells = [
                f"{np.mean([tc[(p, k, rate)][i] for i in common]):.1f}" if common else "–"
                for k in args.relays
            ]
            print(f"| {p} | {rate:g} | {len(common)} | " + " | ".join(cells) + " |")
    print("\nMedian planning time over all rates (ms): ", end="")
    print(
        ", ".join(f"{p} K={k}: {1e3 * statistics.median(plan_s[(p, k)]):.0f}" for p, k in methods)
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
