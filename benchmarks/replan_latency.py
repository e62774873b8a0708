"""From a UE move to new missions verified on every relay and switched, on loopback.

Starts the node set (paper city; map, planner, bridge, relay_mission_node) as processes and
a simulated relay fleet in this process (``prfi_ros.mission.sim_fleet``: loopback MAVLink,
the stand-in for SITL), sends one RelayMission goal (start, keep_serving, replan_on
distance) and, once the UE is first served (``--from takeoff``: once the relays fly, in
their take-off), moves the UE by ``--step`` m every ``--every`` s on ``ue/position``. Per
move it measures the wall time from the publish to the feedback that says the relays flew
the new plan (phase flying, ``replans`` one more): plan from the
relays' positions in the air, upload and download-verify on every relay, MISSION_SET_CURRENT
to all at one moment. Target (issue 12): at most 1 s.

    .venv/bin/python benchmarks/replan_latency.py            # 6 moves
    .venv/bin/python benchmarks/replan_latency.py -n 10 --json
    .venv/bin/python benchmarks/replan_latency.py --from takeoff   # replans in the take-off

Each move's latency is split (the runner's figures in its feedback): trigger, plan (the
plan_relays call(s) and the latched plan; planner: the planner's own time), switch, rest.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from prfi_ros.nodes.domains import pick_free_domain
from prfi_ros.nodes.processes import ros_environment

ORIGIN = "47.397742,8.545594,488.0"


#: The parts of a move's latency: trigger (publish to the replan phase's feedback), plan
#: (plan_relays calls and the latched plan; planner: the planner's own time in it), switch
#: (upload, verify, MISSION_SET_CURRENT), rest (the feedback's way back, the runner's ticks).
PARTS = ("trigger", "plan", "planner", "switch", "rest", "total")
_SPLIT = re.compile(
    r"planned in ([0-9.]+) s, ([0-9]+) plan_relays call\(s\), planner ([0-9.]+) s, "
    r"stretch ([0-9]+); switched in ([0-9.]+) s"
)


#: How often (s) a walking UE (``--walk``) reports its position.
WALK_PERIOD_S = 0.25


def _closest_pair(points: list) -> float:
    """The least distance (m) between two of the feedback's relay positions (inf: < 2)."""
    xyz = [(p.x, p.y, p.z) for p in points]
    return min((math.dist(a, b) for i, a in enumerate(xyz) for b in xyz[i + 1 :]), default=math.inf)


def _cpu_s() -> float:
    """CPU seconds of this process (the fleet) and its ended children (the node set)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _parts(feedback: list, replans: int, total_s: float, trigger_s: float) -> dict[str, float]:
    """A move's latency split by the runner's figures in its feedback messages
    (``trigger_s``: when the replanning feedback arrived after the publish)."""
    from prfi_interfaces.action import RelayMission

    done = next(
        f
        for f in feedback
        if f.replans == replans and f.phase == RelayMission.Feedback.PHASE_FLYING
    )
    got = _SPLIT.search(done.message)
    if got is None:
        raise RuntimeError(f"no replan figures in {done.message!r}")
    plan_s, calls, planner_s, part, switch_s = (
        float(got[1]),
        int(got[2]),
        float(got[3]),
        int(got[4]),
        float(got[5]),
    )
    if math.isnan(trigger_s):
        trigger_s = total_s - plan_s - switch_s
    return {
        "trigger": trigger_s,
        "plan": plan_s,
        "switch": switch_s,
        "rest": total_s - trigger_s - plan_s - switch_s,
        "total": total_s,
        "calls": calls,
        "planner": planner_s,
        "stretch": part,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-n", type=int, default=6, help="UE moves (6)")
    parser.add_argument("--step", type=float, default=6.0, help="UE move, m (6)")
    parser.add_argument("--every", type=float, default=3.0, help="between moves, s (3)")
    parser.add_argument(
        "--from",
        dest="moves_from",
        choices=("takeoff", "serving"),
        default="serving",
        help="start the moves once the relays fly (takeoff: in their take-off, where they "
        "may fly closer than min_separation_m) or once the UE is first served (default)",
    )
    parser.add_argument(
        "--rate",
        type=float,
        default=100.0,
        help="min UE rate, Mbit/s (100; 160: the walk's "
        "stretches often cannot be served, so the planner falls back to shorter ones)",
    )
    parser.add_argument(
        "--walk",
        action="store_true",
        help=f"the UE walks at step/every m/s, reported every {WALK_PERIOD_S} s (its velocity "
        "is known: each replan asks for the walk ahead, then shorter stretches); each move is "
        "a replan, timed from the report that triggered it",
    )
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
    parts: list[dict[str, float]] = []
    notes: list[str] = []
    refused: list[str] = []  # moves whose replan was refused or failed to switch
    gaps: list[float] = []  # the closest two relays were at each replan's start, m
    cpu0 = _cpu_s()
    try:
        nodes.start()
        client = RosClient("replan_latency")
        pub = client.node.create_publisher(PointStamped, "ue/position", 10)
        goal = RelayMission.Goal()
        goal.bs.x, goal.bs.y = 5.0, 5.0
        goal.ue.x, goal.ue.y = 95.0, 95.0
        goal.min_ue_rate_bps = float(args.rate) * 1e6
        goal.start, goal.keep_serving, goal.replan_distance_m = True, True, 5.0
        goal.replan_on = "distance"  # every move replans (rate would keep a serving plan)
        call = client.send_goal(RelayMission, "relay_mission", goal, timeout_s=60.0)
        # From the first service on, or in the take-off (the relays' flown positions may be
        # closer than the planner's min_separation_m there: a replan must plan all the same).
        wanted = (
            RelayMission.Feedback.PHASE_SERVING
            if args.moves_from == "serving"
            else RelayMission.Feedback.PHASE_FLYING
        )
        call.wait_feedback(lambda f: f.phase == wanted, 180.0, args.moves_from)
        ue_y = 95.0
        replans = 0
        msg = PointStamped()
        msg.header.frame_id = "map"
        msg.point.x = 95.0
        for move in range(args.n):
            first = len(call.feedback)
            seen_at: dict[str, float] = {}
            if not args.walk:
                pause = time.monotonic() + args.every
                client.wait_for(lambda p=pause: time.monotonic() > p, args.every + 1, "pause")

            def seen(
                first: int = first, seen_at: dict[str, float] = seen_at, replans: int = replans
            ) -> bool:
                new = call.feedback[first:]
                now = time.monotonic()
                for f in new:
                    if f.phase == RelayMission.Feedback.PHASE_REPLANNING:
                        seen_at.setdefault("replanning", now)
                        seen_at.setdefault("gap", _closest_pair(f.relay_positions))
                for f in new:
                    if f.phase != RelayMission.Feedback.PHASE_FLYING or "replanning" not in seen_at:
                        continue
                    if f.replans == replans + 1:
                        seen_at.setdefault("done", now)
                    elif f.message.startswith(("replan failed", "switch to plan")):
                        seen_at.setdefault("failed", now)
                        seen_at["why"] = f.message  # type: ignore[assignment]
                return "done" in seen_at or "failed" in seen_at

            if args.walk:  # walk on, a report every WALK_PERIOD_S, until a replan begins
                speed = args.step / args.every
                while "replanning" not in seen_at:
                    ue_y -= speed * WALK_PERIOD_S
                    msg.point.y = ue_y
                    sent = time.monotonic()
                    pub.publish(msg)
                    client.wait_for(
                        lambda t=sent + WALK_PERIOD_S: seen() or time.monotonic() > t,
                        WALK_PERIOD_S + 30.0,
                        "walking",
                    )
            else:
                ue_y -= args.step
                msg.point.y = ue_y
                sent = time.monotonic()
                pub.publish(msg)
            client.wait_for(seen, 30.0, f"replan of move {move + 1}")
            if "done" not in seen_at:
                refused.append(f"move {move + 1}: {seen_at['why']}")
                continue
            replans += 1
            gaps.append(seen_at["gap"])
            latencies.append(seen_at["done"] - sent)
            trigger_s = seen_at["replanning"] - sent
            parts.append(_parts(call.feedback, replans, latencies[-1], trigger_s))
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
    cpu_s = _cpu_s() - cpu0
    figures = {
        "moves_from": args.moves_from,
        "rate_mbps": args.rate,
        "walk": args.walk,
        "moves": len(latencies),
        "parts_median_s": {key: round(statistics.median(p[key] for p in parts), 3) for key in PARTS}
        if parts
        else {},
        "parts_max_s": {key: round(max(p[key] for p in parts), 3) for key in PARTS}
        if parts
        else {},
        "plan_calls": [int(p["calls"]) for p in parts],
        "stretch_part": [int(p["stretch"]) for p in parts],
        "cpu_s": round(cpu_s, 2),
        "load": os.getloadavg()[0],
        "median_s": statistics.median(latencies),
        "max_s": max(latencies),
        "all_s": [round(v, 3) for v in latencies],
        "target_s": 1.0,
        "start_gap_m": [round(g, 2) for g in gaps],
        "slow": notes,
        "refused": refused,
    }
    if args.json:
        print(json.dumps(figures))
    else:
        print(
            f"UE move -> new missions verified and switched on both relays: median "
            f"{figures['median_s']:.3f} s, max {figures['max_s']:.3f} s over {len(latencies)} "
            f"moves (target <= 1 s); each: {figures['all_s']}"
        )
        print(
            "  where (median / max, s): "
            + ", ".join(
                f"{key} {figures['parts_median_s'][key]} / {figures['parts_max_s'][key]}"
                for key in PARTS
            )
            + f"; plan_relays calls per move {figures['plan_calls']}, "
            f"stretch that planned {figures['stretch_part']}"
        )
        print(
            f"  CPU of the node set and fleet (this process and its children) {cpu_s:.1f} s; "
            f"load average {figures['load']:.2f}"
        )
        for note in notes:
            print(f"  slow {note}")
        print(f"  the relays' closest pair at each replan's start (m): {figures['start_gap_m']}")
        print(f"  refused or not switched: {len(refused)} of {args.n} moves")
        for note in refused:
            print(f"  refused {note}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
