"""PRFI against PRFI+ on the experiments' Fig. 4 draws (prints figures).

Usage: ``python benchmarks/sooner.py [--mc 10] [--rates 10 30 ... 210] [--seed 0] [--bound]``

Both planners plan the same draws (``prfi_ros.experiments`` Fig. 4: seeds, draw and
evaluation on the tomographic channel exactly as ``prfi experiment fig4``) with the same
planner seed. Per rate: mean T_c of each over PRFI's successes, their ratio (target
≤ 0.8), realizations where PRFI+ is later (expected 0), failures, median and max planning
time (CPU, ``time.process_time``; wall medians and the load average at the end); with
``--bound`` also the mean reachability lower bound (``lower_bound_s``).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from prfi_ros.experiments import ExperimentConfig, draw_request
from prfi_ros.experiments.figures import FIGURES
from prfi_ros.experiments.runner import Worker

METHODS = ("prfi", "prfi_plus")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mc", type=int, default=10, help="realizations per rate")
    ap.add_argument("--rates", type=float, nargs="+", default=FIGURES["fig4"].default_points)
    ap.add_argument("--seed", type=int, default=0, help="run seed (as prfi experiment --seed)")
    ap.add_argument("--bound", action="store_true", help="also the mean lower bound")
    args = ap.parse_args()
    worker = Worker(
        ExperimentConfig(figure="fig4", points=tuple(args.rates), mc=args.mc, seed=args.seed)
    )
    worker.planner.prepare(METHODS)  # PRFI+'s lattice too
    print(
        "| r_UE^min (Mbit/s) | PRFI E[T_c] (s) | PRFI+ E[T_c] (s) | ratio | PRFI+ later | "
        "failures PRFI / PRFI+ | median (max) plan CPU PRFI / PRFI+ (ms) |"
        + (" E[T_lb] (s) |" if args.bound else "")
    )
    print("|---|---|---|---|---|---|---|" + ("---|" if args.bound else ""))
    all_plan = {m: [] for m in METHODS}
    all_wall = {m: [] for m in METHODS}
    for rate in args.rates:
        tc = {m: [] for m in METHODS}
        plan = {m: [] for m in METHODS}
        wall = {m: [] for m in METHODS}
        fails = {m: 0 for m in METHODS}
        later = 0
        bounds = []
        for i in range(args.mc):
            seed, d = worker.draw(rate, i)
            got = {}
            for m in METHODS:
                t0, c0 = time.perf_counter(), time.process_time()
                res = worker.planner.plan(draw_request(d, seed, rate * 1e6, planner=m))
                plan[m].append(time.process_time() - c0)
                wall[m].append(time.perf_counter() - t0)
                ok = res.status == "success"
                fails[m] += not ok
                got[m] = res.connection_time_s if ok else math.inf
            if math.isfinite(got["prfi"]):
                for m in METHODS:
                    tc[m].append(got[m])
                later += got["prfi_plus"] > got["prfi"] + 1e-9
                if args.bound:
                    bounds.append(worker.lower_bound_s(d, 2, rate * 1e6))
        a = float(np.mean(tc["prfi"])) if tc["prfi"] else math.nan
        b = float(np.mean(tc["prfi_plus"])) if tc["prfi_plus"] else math.nan
        ratio = b / a if a > 0 else math.nan
        times = " / ".join(
            f"{1e3 * statistics.median(plan[m]):.0f} ({1e3 * max(plan[m]):.0f})" for m in METHODS
        )
        extra = f" {np.mean(bounds):.2f} |" if args.bound and bounds else ""
        print(
            f"| {rate:g} | {a:.2f} | {b:.2f} | {ratio:.2f} | {later} | "
            f"{fails['prfi']} / {fails['prfi_plus']} | {times} |{extra}",
            flush=True,
        )
        for m in METHODS:
            all_plan[m] += plan[m]
            all_wall[m] += wall[m]
    print(
        "median planning time over all plans, CPU (wall): "
        + ", ".join(
            f"{m} {1e3 * statistics.median(all_plan[m]):.0f} "
            f"({1e3 * statistics.median(all_wall[m]):.0f}) ms"
            for m in METHODS
        )
        + f"; load average {os.getloadavg()[0]:.1f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
