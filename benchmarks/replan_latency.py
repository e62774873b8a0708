"""From a UE move to new missions verified on every relay and switched, on loopback.

Starts the node set (paper city; map, planner, bridge, relay_mission_node) as processes and
a simulated relay fleet in this process (``prfi_ros.mission.sim_fleet``: loopback MAVLink,
the stand-in for SITL), sends one RelayMission goal (start, keep_serving, replan_on
distance) and, once the UE is first served, moves the UE by ``--step`` m every ``--every`` s
on ``ue/position``. Per move it measures the wall time from the publish to the feedback that
says the relays flew the new plan (phase flying, ``replans`` one more): plan from the
relays' positions in the air, upload and download-verify on every relay, MISSION_SET_CURRENT
to all at one moment. Target (issue 12): at most 1 s.

    .venv/bin/python benchmarks/replan_latency.py            # 6 moves
    .venv/bin/python benchmarks/replan_latency.py -n 10 --json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from prfi_ros.nodes.domains import pick_free_domain
from prfi_ros.nodes.processes import ros_environment

ORIGIN = "47.397742,8.545594,488.0"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-n", type=int, default=6, help="UE moves (6)")
    parser.add_argument("--step", type=float, default=6.0, help="UE move, m (6)")
    parser.add_argument("--every", type=float, default=3.0, help="between moves, s (3)")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args()

    lease = pick_free_domain()
    os.environ.update(ros_environment(lease.domain_id))
    from geometry_msgs.msg import PointStamped

    from prfi_interfaces.action import RelayMission
    from prfi_ros.geodetic import GeoPoint, enu_to_geodetic
    from prfi_ros.mission.sim_fleet import start_fleet
    from prfi_ros.nodes.node_set import NodeSet, relay_mission_nodes
    from prfi_ros.nodes.ros_client import RosClient

    origin = GeoPoint(*(float(v) for v in ORIGIN.split(",")))
    lat, lon, _ = enu_to_geodetic(5.0, 5.0, 0.0, origin)
    fleet = start_fleet(2, homes=[(float(lat), float(lon), origin.alt_m)] * 2)
    bridge = {
        "origin": ORIGIN,
        "autopilot": "ardupilot",
        "connections": "[" + ", ".join(f"'{c}'" for c in fleet.connections) + "]",
        "system_ids": "[1, 2]",
    }
    nodes = NodeSet(
        relay_mission_nodes(bridge_parameters=bridge),
        env=ros_environment(lease.domain_id),
        log_dir=tempfile.mkdtemp(prefix="prfi-replan-"),
    )
    latencies: list[float] = []
    notes: list[str] = []
    try:
        nodes.start()
        client = RosClient("replan_latency")
        pub = client.node.create_publisher(PointStamped, "ue/position", 10)
        goal = RelayMission.Goal()
        goal.bs.x, goal.bs.y = 5.0, 5.0
        goal.ue.x, goal.ue.y = 95.0, 95.0
        goal.min_ue_rate_bps = 100e6
        goal.start, goal.keep_serving, goal.replan_distance_m = True, True, 5.0
        goal.replan_on = "distance"  # every move replans (rate would keep a serving plan)
        call = client.send_goal(RelayMission, "relay_mission", goal, timeout_s=60.0)
        # From the first service on: in the take-off the relays fly closer than the
        # planner's min_separation_m (5 m), and a plan from there is refused.
        serving = RelayMission.Feedback.PHASE_SERVING
        call.wait_feedback(lambda f: f.phase == serving, 180.0, "serving")
        ue_y = 95.0
        for move in range(args.n):
            pause = time.monotonic() + args.every
            client.wait_for(lambda pause=pause: time.monotonic() > pause, args.every + 1, "pause")
            ue_y -= args.step
            msg = PointStamped()
            msg.header.frame_id = "map"
            msg.point.x, msg.point.y = 95.0, ue_y
            sent = time.monotonic()
            pub.publish(msg)
            arrived: list[float] = []

            def seen(move: int = move, arrived: list[float] = arrived) -> bool:
                done = [
                    f
                    for f in call.feedback
                    if f.replans == move + 1 and f.phase == RelayMission.Feedback.PHASE_FLYING
                ]
                if done and not arrived:
                    arrived.append(time.monotonic())
                return bool(done)

            client.wait_for(seen, 30.0, f"replan {move + 1}")
            latencies.append(arrived[0] - sent)
            if latencies[-1] > 1.0:  # say why
                notes.append(
                    f"move {move + 1}: "
                    + " | ".join(f"{f.phase_name}: {f.message}" for f in call.feedback[-6:])
                )
        call.cancel()
        call.result()
        client.close()
    finally:
        nodes.stop()
        fleet.close()
        lease.release()
    figures = {
        "moves": len(latencies),
        "median_s": statistics.median(latencies),
        "max_s": max(latencies),
        "all_s": [round(v, 3) for v in latencies],
        "target_s": 1.0,
        "slow": notes,
    }
    if args.json:
        print(json.dumps(figures))
    else:
        print(
            f"UE move -> new missions verified and switched on both relays: median "
            f"{figures['median_s']:.3f} s, max {figures['max_s']:.3f} s over {len(latencies)} "
            f"moves (target <= 1 s); each: {figures['all_s']}"
        )
        for note in notes:
            print(f"  slow {note}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
