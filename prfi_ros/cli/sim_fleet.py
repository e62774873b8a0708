"""``prfi sim-fleet``: simulated relay vehicles on loopback MAVLink until interrupted.

``prfi sim-fleet --count 2 --base-port 14700`` starts vehicles 1 and 2 (systems 1, 2) on
UDP 127.0.0.1:14700 and :14701 (connect with ``udpout:127.0.0.1:14700``; ``--tcp``:
``tcp:127.0.0.1:14700``), ArduCopter-like by default (``--autopilot px4``). They stand in
for PX4/ArduPilot SITL where those are not installed (prfi_ros.mission.sim_vehicle): a
point mass with speed, climb-rate and acceleration limits, not a flight simulator.
"""

from __future__ import annotations

import argparse
import sys
import time

from prfi_ros.cli.exit_codes import EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_OK


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``sim-fleet`` subcommand."""
    parser = subparsers.add_parser(
        "sim-fleet",
        help="run simulated relay vehicles on loopback MAVLink (SITL stand-ins)",
        description=__doc__.split("\n\n", 1)[1],
    )
    parser.add_argument("--count", type=int, default=2, help="number of vehicles (default 2)")
    parser.add_argument(
        "--base-port",
        type=int,
        default=14700,
        help="vehicle k listens on BASE_PORT + k - 1 (default 14700; 0: free ports)",
    )
    parser.add_argument(
        "--home",
        default="47.397742,8.545594,488.0",
        help="take-off point of vehicle 1: LAT,LON,ALT (deg, deg, m AMSL); the others "
        "stand --spacing metres east of each other",
    )
    parser.add_argument("--spacing", type=float, default=5.0, help="take-off spacing, m")
    parser.add_argument("--autopilot", choices=("ardupilot", "px4"), default="ardupilot")
    parser.add_argument(
        "--speedup", type=float, default=1.0, help="simulated time per wall-clock second"
    )
    parser.add_argument(
        "--ready-after", type=float, default=0.0, help="GPS/EKF ready this long after start, s"
    )
    parser.add_argument("--tcp", action="store_true", help="listen on TCP instead of UDP")
    parser.add_argument(
        "--duration",
        type=float,
        default=0.0,
        help="stop after this many seconds (0: run until Ctrl-C)",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Start the fleet, print each vehicle's connection, run until interrupted."""
    from prfi_ros.mission.errors import MissionConfigError
    from prfi_ros.mission.geodesy import parse_origin
    from prfi_ros.mission.sim_fleet import start_fleet
    from prfi_ros.mission.sim_vehicle import SimConfig

    try:
        home = parse_origin(args.home)
        config = SimConfig(
            autopilot=args.autopilot, speedup=args.speedup, ready_after_s=args.ready_after
        )
        fleet = start_fleet(
            args.count,
            (home.lat_deg, home.lon_deg, home.alt_m),
            base_port=args.base_port,
            config=config,
            spacing_m=args.spacing,
            tcp=args.tcp,
        )
    except MissionConfigError as err:
        print(f"prfi sim-fleet: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    with fleet:
        for vehicle in fleet.vehicles:
            lat, lon, _ = vehicle.geodetic()
            print(
                f"UAV {vehicle.system_id}: system {vehicle.system_id}, {vehicle.connection}, "
                f"home {lat:.7f},{lon:.7f},{vehicle.home.alt_m:.1f} ({args.autopilot}, simulated)",
                flush=True,
            )
        try:
            end = time.monotonic() + args.duration if args.duration > 0 else float("inf")
            while time.monotonic() < end:
                time.sleep(min(0.5, max(end - time.monotonic(), 0.0)))
        except KeyboardInterrupt:
            return EXIT_INTERRUPTED
    return EXIT_OK
