"""How much of a walk the live mission serves the UE (issue 12): several walks and seeds.

    .venv/bin/python benchmarks/live_walk.py                      # every walk, seed 1
    .venv/bin/python benchmarks/live_walk.py --walks south,west --seeds 1,2 --json
    .venv/bin/python benchmarks/live_walk.py -- --replan-on distance   # options for the demo

Each run is one ``prfi demo --live`` (paper city, BS (5, 5, 0), 100 Mbit/s, two relays on the
simulated fleet: loopback MAVLink vehicles in the demo's process, the stand-in for PX4 /
ArduPilot SITL, flown in real time; the node set as processes over loopback DDS): the UE
stands at the walk's first point until first served, then walks the street at 1.5 m/s;
the mission replans in flight. The figure is the demo's: the fraction of the time after
the first T_c (to 8 s after the walk's end) that the UE rate at the relays' flown
positions, tomographic channel, meets 100 Mbit/s. Target: at least 95 % on every walk.
About 2 min per run.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: Street walks in the paper city (x, y, z in m; the first point is the UE at the start).
WALKS = {
    "south": "95,95,0;95,30,0",  # the demo's: east street, southwards
    "west": "95,95,0;95,92,0;30,92,0",  # north street, westwards
    "middle": "60,95,0;60,30,0",  # the street between the 2nd and 3rd building columns
    "corner": "95,95,0;95,60,0;30,60,0",  # south, then west along y = 60
    "east": "30,30,0;95,30,0",  # along y = 30, eastwards
}


def run_one(walk: str, seed: int, extra: list[str], out: Path) -> dict:
    """One ``prfi demo --live`` run; its flown.json summary plus wall and CPU time."""
    prfi = Path(sys.executable).with_name("prfi")
    points = WALKS[walk]
    ue = points.split(";")[0]
    cmd = [
        str(prfi),
        "demo",
        "--live",
        "--ue",
        ue,
        "--walk",
        points,
        "--seed",
        str(seed),
        "--out",
        str(out),
        *extra,
    ]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.monotonic()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    wall = time.monotonic() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if proc.returncode != 0:
        return {"walk": walk, "seed": seed, "error": (proc.stderr or proc.stdout)[-800:]}
    summary = json.loads((out / "flown.json").read_text())
    return {
        "walk": walk,
        "seed": seed,
        "served_fraction": summary["served_fraction_after_tc"],
        "connection_time_s": summary["achieved_connection_time_s"],
        "replans": summary["replans"],
        "wall_s": wall,
        "cpu_s": cpu,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--walks", default=",".join(WALKS), help=f"of {', '.join(WALKS)}")
    parser.add_argument("--seeds", default="1", help="planner seeds, comma-separated (1)")
    parser.add_argument("--json", action="store_true", help="print the runs as JSON")
    parser.add_argument("demo_options", nargs="*", help="after --: more prfi demo options")
    args = parser.parse_args()
    walks = [w for w in args.walks.split(",") if w]
    unknown = [w for w in walks if w not in WALKS]
    if unknown:
        parser.error(f"unknown walk(s) {', '.join(unknown)}; choose from {', '.join(WALKS)}")
    seeds = [int(s) for s in args.seeds.split(",") if s]
    runs = []
    with tempfile.TemporaryDirectory(prefix="prfi-live-walk-") as tmp:
        for walk in walks:
            for seed in seeds:
                run = run_one(walk, seed, args.demo_options, Path(tmp) / f"{walk}-{seed}")
                run["load"] = os.getloadavg()[0]
                runs.append(run)
                if "error" in run:
                    print(f"{walk:7s} seed {seed}: FAILED {run['error']}", flush=True)
                    continue
                tc = run["connection_time_s"]
                print(
                    f"{walk:7s} seed {seed}: served {100 * run['served_fraction']:5.1f} % "
                    f"after T_c {tc if tc is None else round(tc, 1)} s, {run['replans']} "
                    f"replans; wall {run['wall_s']:.0f} s, CPU {run['cpu_s']:.0f} s, "
                    f"load {run['load']:.1f}",
                    flush=True,
                )
    ok = [r for r in runs if "error" not in r]
    if ok:
        fractions = [r["served_fraction"] for r in ok]
        print(
            f"served after T_c: mean {100 * statistics.mean(fractions):.1f} %, "
            f"min {100 * min(fractions):.1f} % over {len(ok)} run(s) "
            f"({len(runs) - len(ok)} failed); target >= 95 % on every walk: "
            + ("met" if len(ok) == len(runs) and min(fractions) >= 0.95 else "not met")
        )
    if args.json:
        print(json.dumps(runs, indent=1))
    return 0 if ok and len(ok) == len(runs) else 1


if __name__ == "__main__":
    sys.exit(main())
