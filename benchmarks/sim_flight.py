"""Fly the demo plan on the simulated relay fleet and say how on time it was (vs SITL).

    python benchmarks/sim_flight.py [--autopilot ardupilot|px4] [--accel A] [--timed]
        [--takeoff-alt M] [--json FILE]

The same plan, start and figures as benchmarks/sitl_flight.py (paper city, BS 5,5,0, UE
90,92,0, 100 Mbit/s, seed 1, 2 relays; flown T_c, largest distance from the flown path,
largest speed per leg), flown on two simulated vehicles (prfi_ros.mission.sim_vehicle:
the stand-in for ArduCopter / PX4 SITL) in real time instead of SITL. The point: the
simulated vehicle's defaults (acceleration, take-off delay, climb rate) should give
figures near the SITL ones in docs/MISSION.md, so tests and the demo on it are realistic.
About 45 s.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from sitl_flight import BS, ORIGIN, RATE, UE, _plan, _print

from prfi_ros.experiments.flown import flown_report
from prfi_ros.mission import MavLink, MissionOptions, parse_origin, parse_plan
from prfi_ros.mission.flight_path import flight_path
from prfi_ros.mission.sim_fleet import start_fleet
from prfi_ros.mission.sim_vehicle import SimConfig
from prfi_ros.mission.sitl import fly, home_of


def run(args: argparse.Namespace) -> dict:
    """Fly the demo plan on a simulated fleet; the figures of sitl_flight.py."""
    doc, channel = _plan()
    plan = parse_plan(doc)
    origin = parse_origin(ORIGIN)
    config = SimConfig(autopilot=args.autopilot, accel_mps2=args.accel)
    with start_fleet(len(plan.trajectories), homes=home_of(plan, origin), config=config) as fleet:
        links = [MavLink(c) for c in fleet.connections]
        try:
            flight = fly(
                links,
                fleet.system_ids,
                plan,
                origin,
                args.autopilot,
                options=MissionOptions(takeoff_alt_m=args.takeoff_alt),
                timed=args.timed,
                on_status=lambda uav, text: print(f"  [sim] UAV {uav}: {text}"),
            )
        finally:
            for link in links:
                link.close()
    paths = [flight_path(t, args.takeoff_alt) for t in plan.trajectories]
    report = flown_report(
        paths,
        flight.recordings,
        doc["v_max_mps"],
        channel=channel,
        bs=BS,
        ue=UE,
        rate_bps=RATE,
        r_cc_bps=doc["r_cc_bps"],
    )
    return {
        "autopilot": f"simulated {args.autopilot} (accel {args.accel:g} m/s^2)",
        "mode": "timed" if args.timed else "mission",
        "planned_tc_s": doc["connection_time_s"],
        "flown_tc_s": report.connection_time_s,
        "max_distance_m": report.max_distance_m,
        "max_distance_at_s": report.max_distance_at_s,
        "leg_max_speed_mps": report.leg_max_speed_mps,
        "speed_limit_mps": report.speed_limit_mps,
        "start_command_to_release_s": flight.start_command_to_release_s,
        "holding_s": flight.start.holding_s,
        "release_lateness_s": flight.start.lateness_s,
        "samples": [len(r.t) for r in flight.recordings],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--autopilot", choices=("ardupilot", "px4"), default="ardupilot")
    parser.add_argument("--accel", type=float, default=SimConfig().accel_mps2)
    parser.add_argument("--takeoff-alt", type=float, default=5.0)
    parser.add_argument("--timed", action="store_true", help="the timed mode (streamed)")
    parser.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = parser.parse_args(argv)
    row = run(args)
    _print(row)
    if args.json is not None:
        args.json.write_text(json.dumps(row, indent=2, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
