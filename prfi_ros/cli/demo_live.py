"""``prfi demo --live``: the demo flown on a simulated relay fleet through the RelayMission action.

The simulated vehicles (:mod:`prfi_ros.mission.sim_fleet`, a loopback MAVLink stand-in for
PX4/ArduPilot SITL, ArduCopter flavour) run in this process at the BS. The node set (map,
planner, bridge connected to the fleet, relay_mission_node) runs as processes. One goal
(``start``, ``keep_serving``) plans, uploads, starts and flies; once the UE is first served
it walks along ``--walk`` at ``--walk-speed`` (published on ``ue/position``), and the
mission replans when it has moved ``--replan-distance``. At the end the goal is cancelled
(the relays hold). Written to ``--out``:

- ``flown.json``: per sample (every 0.2 s of the flight) the time since the start, each
  relay's flown position (read from the simulated vehicles), the UE's and r_UE there;
  the goal's result (achieved T_c, replans) and the served fraction after the first T_c;
- ``flown_top_view.png`` (the flown paths, the walk, the replans) and ``rate_live.png``
  (r_UE(t) at the flown positions, tomographic channel).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # numpy is imported where it is used: `prfi --help` stays light
    import numpy as np

#: The paper city's walk: along the street east of the last building column, southwards.
DEFAULT_WALK = "95,95,0;95,30,0"
#: Sampling period of the flown positions, s.
SAMPLE_S = 0.2
#: How often the UE's position is published, s.
UE_PERIOD_S = 0.2
#: The flight goes on this long after the walk ends, s.
SETTLE_S = 8.0


def add_options(p: argparse.ArgumentParser) -> None:
    """The ``--live`` options of ``prfi demo``."""
    p.add_argument(
        "--live",
        action="store_true",
        help="fly the demo on a simulated relay fleet (loopback MAVLink, a stand-in for "
        "SITL) through the RelayMission action while the UE walks; replans in flight",
    )
    p.add_argument(
        "--walk",
        default=None,
        help=f"with --live: the UE's walk X,Y,Z;X,Y,Z;... in m (paper city: {DEFAULT_WALK}; "
        "the first point is --ue)",
    )
    p.add_argument("--walk-speed", type=float, default=1.5, help="with --live: UE speed, m/s (1.5)")
    p.add_argument(
        "--replan-on",
        choices=("rate", "distance"),
        default="rate",
        help="with --live: replan when the relays' destination is predicted not to serve the "
        "walking UE (rate), or whenever it moved --replan-distance (distance) (rate)",
    )
    p.add_argument(
        "--replan-distance",
        type=float,
        default=5.0,
        help="with --live --replan-on distance: replan when the UE moved this far, m (5)",
    )
    p.add_argument(
        "--lookahead",
        type=float,
        default=10.0,
        help="with --live: the UE's walk is checked this far ahead, s (10)",
    )
    p.add_argument(
        "--plan-ahead",
        type=float,
        default=30.0,
        help="with --live: a replan serves the UE's predicted walk this long, s (30)",
    )
    p.add_argument(
        "--serve-radius",
        type=float,
        default=20.0,
        help="with --live: the first plan also serves a ring this far around the UE, m (20; "
        "0: the UE's point only, as the paper)",
    )


def walk_points(args: argparse.Namespace, ue: list[float]) -> np.ndarray:
    """The walk's points (N x 3, m), starting at ``ue``; exit 2 on a bad ``--walk``."""
    import numpy as np

    from prfi_ros.cli.demo import _point, _usage

    text = args.walk or DEFAULT_WALK
    points = [_point(part, "walk") for part in text.split(";") if part.strip()]
    if not (math.isfinite(args.walk_speed) and args.walk_speed > 0):
        _usage(f"prfi demo: --walk-speed must be > 0 m/s, got {args.walk_speed}")
    if not (math.isfinite(args.replan_distance) and args.replan_distance > 0):
        _usage(f"prfi demo: --replan-distance must be > 0 m, got {args.replan_distance}")
    for flag, value in (
        ("--lookahead", args.lookahead),
        ("--plan-ahead", args.plan_ahead),
        ("--serve-radius", args.serve_radius),
    ):
        if not (math.isfinite(value) and value >= 0):
            _usage(f"prfi demo: {flag} must be >= 0, got {value}")
    if args.autopilot:
        _usage("prfi demo: --live flies a simulated fleet; leave out --autopilot")
    if np.linalg.norm(np.subtract(points[0], ue)) > 1e-9:
        points.insert(0, list(ue))
    return np.asarray(points, dtype=float)


def start_fleet_at(args: argparse.Namespace, bs: list[float]) -> Any:
    """The simulated fleet: ``args.relays`` vehicles on the ground at the BS."""
    from prfi_ros.geodetic import GeoPoint, enu_to_geodetic
    from prfi_ros.mission.sim_fleet import start_fleet

    origin = GeoPoint(*(float(v) for v in args.origin.split(",")))
    lat, lon, _ = enu_to_geodetic(bs[0], bs[1], 0.0, origin)
    home = (float(lat), float(lon), origin.alt_m)
    return start_fleet(args.relays, homes=[home] * args.relays)


def _goal(args: argparse.Namespace, bs: list[float], ue: list[float]) -> Any:
    from prfi_interfaces.action import RelayMission
    from prfi_ros.cli.demo import plan_fields

    goal = plan_fields(RelayMission.Goal(), args, bs, ue)
    goal.start = True
    goal.keep_serving = True
    goal.replan_distance_m = float(args.replan_distance)
    goal.replan_on = args.replan_on
    goal.lookahead_s = float(args.lookahead)
    goal.plan_ahead_s = float(args.plan_ahead)
    goal.serve_radius_m = float(args.serve_radius)
    return goal


class _Flight:
    """What the demo saw: samples of the flown positions, the UE, replans."""

    def __init__(self) -> None:
        self.t: list[float] = []
        self.positions: list[np.ndarray] = []
        self.ue: list[np.ndarray] = []
        self.replans: list[tuple[float, np.ndarray]] = []


def live_mission(
    args: argparse.Namespace,
    bs: list[float],
    ue: list[float],
    fleet: Any,
    out: Path,
    started: float,
) -> int:
    """Fly the goal on the fleet while the UE walks; write the files; the exit status."""
    from geometry_msgs.msg import PointStamped

    from prfi_interfaces.action import RelayMission
    from prfi_ros.cli.exit_codes import EXIT_FAILED, exit_code_for
    from prfi_ros.geodetic import GeoPoint
    from prfi_ros.live.walk import walk_trajectory
    from prfi_ros.nodes.ros_client import RosClient

    walk = walk_trajectory(walk_points(args, ue), args.walk_speed)
    origin = GeoPoint(*(float(v) for v in args.origin.split(",")))
    client = RosClient("prfi_demo_live")
    ue_pub = client.node.create_publisher(PointStamped, "ue/position", 10)
    flight = _Flight()
    try:
        print(
            f"prfi demo --live: RelayMission BS {tuple(bs)} -> UE {tuple(ue)} at "
            f"{args.rate / 1e6:g} Mbit/s on {args.relays} simulated relays ..."
        )
        call = client.send_goal(
            RelayMission, "relay_mission", _goal(args, bs, ue), timeout_s=args.timeout
        )
        _fly(args, call, client, ue_pub, fleet, origin, walk, flight)
        if not call.done():
            call.cancel(timeout_s=args.timeout)
        _, result = call.result(timeout_s=args.timeout)
        if result.error_code not in (RelayMission.Result.SUCCESS, RelayMission.Result.CANCELED):
            print(f"prfi demo --live: the mission failed: {result.error_msg}", file=sys.stderr)
            return exit_code_for(result.error_code) or EXIT_FAILED
        summary = _write(args, bs, walk, flight, result, out)
        _print(summary, call, out, time.monotonic() - started)
        return 0
    finally:
        client.close()


def _fly(
    args: argparse.Namespace,
    call: Any,
    client: Any,
    ue_pub: Any,
    fleet: Any,
    origin: Any,
    walk: Any,
    flight: _Flight,
) -> None:
    """Spin until the walk is over (and SETTLE_S more); sample the flight meanwhile."""
    import numpy as np
    from geometry_msgs.msg import PointStamped

    from prfi_interfaces.action import RelayMission

    serving = RelayMission.Feedback.PHASE_SERVING
    deadline = time.monotonic() + max(args.timeout, 180.0) + walk.duration_s
    start_wall = walk_t0 = None
    last_pub = last_sample = -math.inf
    replans = 0
    while time.monotonic() < deadline and not call.done():
        client.executor.spin_once(timeout_sec=0.02)
        now = time.monotonic()
        fb = call.feedback[-1] if call.feedback else None
        if fb is not None and start_wall is None and fb.elapsed_s > 0:
            start_wall = now - fb.elapsed_s
            print("prfi demo --live: the relays are flying")
        if walk_t0 is None and any(f.phase == serving for f in call.feedback):
            walk_t0 = now
            print(f"prfi demo --live: the UE is served; it walks {walk.duration_s:.0f} s")
        here = walk.position_at(now - walk_t0) if walk_t0 is not None else walk.positions[0]
        if now - last_pub >= UE_PERIOD_S:
            msg = PointStamped()
            msg.header.frame_id = "map"
            msg.point.x, msg.point.y, msg.point.z = (float(v) for v in here)
            ue_pub.publish(msg)
            last_pub = now
        if start_wall is not None and now - last_sample >= SAMPLE_S:
            last_sample = now
            positions = np.stack([v.position_enu(origin) for v in fleet.vehicles])
            flight.t.append(now - start_wall)
            flight.positions.append(positions)
            flight.ue.append(np.asarray(here, dtype=float))
            if fb is not None and fb.replans > replans:
                replans = fb.replans
                flight.replans.append((now - start_wall, positions))
                print(f"prfi demo --live: replanned ({fb.message})")
        if walk_t0 is not None and now - walk_t0 > walk.duration_s + SETTLE_S:
            return


def _write(
    args: argparse.Namespace,
    bs: list[float],
    walk: Any,
    flight: _Flight,
    result: Any,
    out: Path,
) -> dict[str, Any]:
    """flown.json and the two pictures; the summary figures."""
    import numpy as np

    from prfi_ros.live import RatePredictor
    from prfi_ros.live.walk import served_fraction
    from prfi_ros.planning import Trajectory, load_radio_profile, load_scene
    from prfi_ros.viz.live_figures import plot_flown_top_view, plot_live_rate

    scene = load_scene(args.scene)
    predictor = RatePredictor(scene, load_radio_profile(args.radio))
    rates = [
        predictor.ue_rate(bs, p, u, args.r_cc)
        for p, u in zip(flight.positions, flight.ue, strict=True)
    ]
    t = np.asarray(flight.t)
    served = [i for i, r in enumerate(rates) if r >= args.rate]
    t_c = float(t[served[0]]) if served else math.inf
    fraction = served_fraction(t, rates, args.rate, t_c) if served else 0.0
    summary = {
        "achieved_connection_time_s": t_c if math.isfinite(t_c) else None,
        "mission_connection_time_s": (
            float(result.connection_time_s) if math.isfinite(result.connection_time_s) else None
        ),
        "replans": int(result.replans),
        "served_fraction_after_tc": fraction,
        "result": result.error_msg,
        "samples": [
            {
                "t": float(ti),
                "relays": p.tolist(),
                "ue": u.tolist(),
                "ue_rate_bps": float(r),
            }
            for ti, p, u, r in zip(t, flight.positions, flight.ue, rates, strict=True)
        ],
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / "flown.json").write_text(json.dumps(summary, indent=1) + "\n")
    pos = np.stack(flight.positions) if flight.positions else np.zeros((1, args.relays, 3))
    flown = [Trajectory(t if t.size else np.zeros(1), pos[:, k]) for k in range(pos.shape[1])]
    replan_points = (
        np.concatenate([p for _, p in flight.replans]) if flight.replans else np.zeros((0, 3))
    )
    summary["pictures"] = [
        plot_flown_top_view(
            scene, bs, walk.positions, flown, replan_points, out / "flown_top_view.png"
        ),
        plot_live_rate(
            t, rates, args.rate, [r for r, _ in flight.replans], t_c, out / "rate_live.png"
        ),
    ]
    return summary


def _print(summary: dict[str, Any], call: Any, out: Path, elapsed_s: float) -> None:
    t_c = summary["achieved_connection_time_s"]
    print()
    print(
        "  connection time  "
        + (f"{t_c:.1f} s" if t_c is not None else "never")
        + " (flown positions, tomographic channel)"
    )
    print(f"  replans          {summary['replans']}")
    print(f"  served after T_c {100 * summary['served_fraction_after_tc']:.1f} % of the time")
    print(f"  mission          {summary['result']}")
    print(f"  files in {out}/:")
    for name in ("flown.json", *(Path(p).name for p in summary["pictures"])):
        print(f"    {name}")
    print(f"prfi demo --live: done in {elapsed_s:.1f} s.")
