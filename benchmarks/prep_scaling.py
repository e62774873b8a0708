"""Preparation cost against area: the paper's 100 m tile repeated n × n (prints a table).

Usage: ``python benchmarks/prep_scaling.py [--tiles 1 5 10 13] [--plans 0] [--prisms]``

Each scene is the paper city's tile (9 buildings, 40 m) repeated n × n at the paper's grid
spacing (100/12 × 100/12 × 70/8 m, fly heights 10–70 m): 0.01, 0.25, 1 and 1.69 km² for
n = 1, 5, 10, 13. Every scene is prepared in a fresh process (``Planner.prepare``: flight
grid, adjacency, KD-tree and capacity cache), which reports its preparation time and its
peak memory (max RSS, whole process). With ``--plans K`` the process then plans K seeded
BS/UE pairs on the ground 300–900 m apart (closer on a small scene) at 60 Mbit/s, with a
``--budget`` per plan, and reports the median planning time and how many were planned.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from prfi_ros.experiments.draws import draw_ground_points
from prfi_ros.planning import Planner, PlanRequest, load_radio_profile
from prfi_ros.planning.scene import Scene

TILE_BLOCKS = ((10.0, 20.0), (40.0, 50.0), (70.0, 85.0))


def _building(name: str, x0: float, y0: float, x1: float, y1: float, prisms: bool) -> dict:
    if prisms:
        footprint = [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
        return {"name": name, "footprint": footprint, "height": 40.0}
    return {"name": name, "min": [x0, y0, 0], "max": [x1, y1, 40]}


def tile_scene(n: int, prisms: bool = False) -> Scene:
    """The paper city's 100 m tile repeated ``n`` × ``n`` times, 12n × 12n × 8 grid.

    With ``prisms`` the buildings are written as polygon prisms (4-vertex footprints)
    instead of boxes: the same city through the prism geometry, which is spatially indexed.
    """
    buildings = [
        _building(
            f"t{tx}_{ty}_b{i}{j}",
            x0 + 100 * tx,
            y0 + 100 * ty,
            x1 + 100 * tx,
            y1 + 100 * ty,
            prisms,
        )
        for tx in range(n)
        for ty in range(n)
        for i, (x0, x1) in enumerate(TILE_BLOCKS)
        for j, (y0, y1) in enumerate(TILE_BLOCKS)
    ]
    return Scene.from_dict(
        {
            "name": f"paper_tiles_{n}x{n}",
            "region": {"min": [0, 0, 0], "max": [100 * n, 100 * n, 70]},
            "fly_heights": {"min": 10, "max": 70},
            "flight_grid": {"counts": [12 * n, 12 * n, 8]},
            "default_absorption_db_per_m": 1.0,
            "buildings": buildings,
        }
    )


def ground_pairs(
    scene: Scene, n: int, lo_m: float, hi_m: float, seed: int
) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` seeded BS/UE ground pairs ``lo_m``–``hi_m`` apart, outside padded buildings."""
    rng = np.random.default_rng(seed)
    pairs = []
    while len(pairs) < n:
        p = draw_ground_points(rng, scene, 2)
        if lo_m <= float(np.linalg.norm(p[0, :2] - p[1, :2])) <= hi_m:
            pairs.append((p[0], p[1]))
    return pairs


def plan_pairs(planner: Planner, pairs, rate_bps: float, budget_s: float) -> dict:
    """Plan every pair; median/max planning time (s) and the number planned."""
    times, ok = [], 0
    for i, (bs, ue) in enumerate(pairs):
        t0 = time.perf_counter()
        res = planner.plan(
            PlanRequest(bs=bs, ue=ue, rate_bps=rate_bps, seed=i, time_budget_s=budget_s)
        )
        times.append(time.perf_counter() - t0)
        ok += res.ok
    return {
        "median_s": statistics.median(times) if times else None,
        "max_s": max(times) if times else None,
        "planned": ok,
        "n": len(pairs),
    }


def child(n: int, plans: int, budget_s: float, seed: int, prisms: bool) -> dict:
    """Prepare (and plan on) one tiled scene in this process; figures as a dict."""
    scene = tile_scene(n, prisms)
    planner = Planner(scene, load_radio_profile("paper"))
    c0 = time.process_time()
    prep = planner.prepare()
    out = {
        "prep_cpu_s": time.process_time() - c0,
        "tiles": n,
        "area_km2": (100 * n) ** 2 / 1e6,
        "points": planner.grid.n_points,
        "prep_s": prep,
        "prep_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }
    if plans:
        side = 100.0 * n
        pairs = ground_pairs(scene, plans, min(300.0, 0.3 * side), 900.0, seed)
        out.update(plan_pairs(planner, pairs, 60e6, budget_s))
    out["rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tiles", type=int, nargs="+", default=[1, 5, 10, 13])
    parser.add_argument("--plans", type=int, default=0, help="plans per scene (default 0)")
    parser.add_argument("--budget", type=float, default=120.0, help="time budget per plan, s")
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--prisms", action="store_true", help="buildings as polygon prisms")
    parser.add_argument("--child", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child is not None:
        print(json.dumps(child(args.child, args.plans, args.budget, args.seed, args.prisms)))
        return 0
    kind = "polygon prisms" if args.prisms else "boxes"
    print(f"paper tile repeated n x n ({kind}), paper grid spacing; one process per scene")
    head = (
        f"{'tiles':>6} {'km2':>5} {'points':>8} {'prep s':>7} {'CPU s':>6} {'CPU ms/kpt':>10} "
        f"{'prep RSS MB':>11}"
    )
    if args.plans:
        head += f" {'plan med s':>10} {'planned':>7} {'RSS MB':>7}"
    print(head)
    for n in args.tiles:
        cmd = [sys.executable, __file__, "--child", str(n), "--plans", str(args.plans)]
        cmd += ["--budget", str(args.budget), "--seed", str(args.seed)]
        cmd += ["--prisms"] if args.prisms else []
        run = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if run.returncode != 0:
            print(f"{n:>4}x{n}: failed: {run.stderr.strip().splitlines()[-1:]}")
            continue
        r = json.loads(run.stdout.strip().splitlines()[-1])
        line = (
            f"{n:>4}x{n} {r['area_km2']:>5.2f} {r['points']:>8,} {r['prep_s']:>7.2f} "
            f"{r['prep_cpu_s']:>6.2f} {1e6 * r['prep_cpu_s'] / r['points']:>10.1f} "
            f"{r['prep_rss_mb']:>11.0f}"
        )
        if args.plans:
            line += f" {r['median_s']:>10.2f} {r['planned']:>3}/{r['n']:<3} {r['rss_mb']:>7.0f}"
        print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
