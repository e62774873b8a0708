"""Round-trip latency of plan_relays over loopback DDS, against the library's planning time.

Starts channel_map_node and planner_node (paper city, ``config/*.yaml``) as processes with
``NodeSet``, then sends the same plan request repeatedly from one client node in this
process and measures, per request, the wall time from send to response (round trip), the
planning time the node reports, and their difference (the ROS overhead: serialisation,
DDS transport, executor hand-off, message conversion). The same requests are also planned
in this process with the library alone, for comparison. Target: the round trip stays within
50 ms of the library's own planning time.

    .venv/bin/python benchmarks/ros_latency.py            # 30 requests per case
    .venv/bin/python benchmarks/ros_latency.py -n 100 --json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from prfi_ros.nodes.processes import ros_environment

#: (label, UE position (m), required rate (bit/s)); the BS is at (5, 5, 0).
CASES = (
    ("corner 100 Mbit/s", (95.0, 95.0, 0.0), 100e6),
    ("corner 160 Mbit/s", (95.0, 95.0, 0.0), 160e6),
    ("near 100 Mbit/s", (95.0, 60.0, 0.0), 100e6),
)


def percentile(values: list[float], q: float) -> float:
    """The q-quantile (0..1) of ``values`` by linear interpolation."""
    ordered = sorted(values)
    pos = q * (len(ordered) - 1)
    lo = int(pos)
    hi = min(lo + 1, len(ordered) - 1)
    return ordered[lo] + (ordered[hi] - ordered[lo]) * (pos - lo)


def summary(values: list[float]) -> dict[str, float]:
    """Median, 90th percentile and maximum, in milliseconds."""
    return {
        "median_ms": 1e3 * statistics.median(values),
        "p90_ms": 1e3 * percentile(values, 0.9),
        "max_ms": 1e3 * max(values),
    }


def library_times(n: int) -> dict[str, list[float]]:
    """Planning time (s) of each case with the library alone, in this process."""
    from prfi_ros.planning.plan_types import PlanRequest
    from prfi_ros.planning.planner import Planner
    from prfi_ros.planning.radio import load_radio_profile
    from prfi_ros.planning.scene_loader import load_scene

    planner = Planner(load_scene("paper_city"), load_radio_profile("paper"))
    planner.prepare()
    out: dict[str, list[float]] = {}
    for label, ue, rate in CASES:
        req = PlanRequest(bs=(5.0, 5.0, 0.0), ue=ue, rate_bps=rate, seed=1)
        planner.plan(req)  # warm-up
        times = []
        for _ in range(n):
            t0 = time.perf_counter()
            result = planner.plan(req)
            times.append(time.perf_counter() - t0)
            assert result.ok, result.message
        out[label] = times
    return out


def ros_times(n: int, domain_id: int, log_dir: Path) -> dict[str, dict[str, list[float]]]:
    """Round trip and reported planning time (s) of each case through the nodes."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from prfi_interfaces.srv import PlanRelays
    from prfi_ros.nodes.node_set import NodeSet

    out: dict[str, dict[str, list[float]]] = {}
    with NodeSet(env=ros_environment(domain_id), log_dir=log_dir):
        rclpy.init()
        node = rclpy.create_node("prfi_latency_client")
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        client = node.create_client(PlanRelays, "plan_relays")
        try:
            if not client.wait_for_service(timeout_sec=30.0):
                raise TimeoutError("plan_relays not available within 30 s")
            for label, ue, rate in CASES:
                req = PlanRelays.Request()
                req.bs.x, req.bs.y, req.bs.z = 5.0, 5.0, 0.0
                req.ue.x, req.ue.y, req.ue.z = ue
                req.min_ue_rate_bps = rate
                rtts, planning = [], []
                for i in range(n + 2):  # two warm-up calls
                    t0 = time.perf_counter()
                    future = client.call_async(req)
                    executor.spin_until_future_complete(future, timeout_sec=60.0)
                    rtt = time.perf_counter() - t0
                    if not future.done():
                        raise TimeoutError(f"{label}: no response within 60 s")
                    response = future.result()
                    if response.error_code != 0:
                        raise RuntimeError(f"{label}: {response.error_msg}")
                    if i >= 2:
                        rtts.append(rtt)
                        planning.append(response.planning_time_s)
                out[label] = {"round_trip": rtts, "planning": planning}
        finally:
            executor.shutdown()
            node.destroy_node()
            rclpy.try_shutdown()
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-n", "--requests", type=int, default=30, help="requests per case")
    parser.add_argument("--domain", type=int, default=150 + os.getpid() % 80, help="DDS domain")
    parser.add_argument("--log-dir", type=Path, default=None, help="node logs (default: temp)")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    args = parser.parse_args(argv)
    os.environ.update(ros_environment(args.domain))
    import tempfile

    log_dir = args.log_dir or Path(tempfile.mkdtemp(prefix="prfi-latency-"))
    lib = library_times(args.requests)
    ros = ros_times(args.requests, args.domain, log_dir)
    report = {}
    for label, _, _ in CASES:
        rtt, planning = ros[label]["round_trip"], ros[label]["planning"]
        overhead = [r - p for r, p in zip(rtt, planning, strict=True)]
        over_library = [r - statistics.median(lib[label]) for r in rtt]
        report[label] = {
            "library_planning": summary(lib[label]),
            "node_planning": summary(planning),
            "round_trip": summary(rtt),
            "overhead_vs_node_planning": summary(overhead),
            "round_trip_minus_library_median": summary(over_library),
        }
    if args.json:
        print(json.dumps({"requests": args.requests, "cases": report}, indent=2))
        return 0
    print(f"plan_relays round trip over loopback DDS, {args.requests} requests per case")
    header = f"{'case':20} {'quantity':34} {'median':>9} {'p90':>9} {'max':>9}  (ms)"
    print(header)
    print("-" * len(header))
    for label, rows in report.items():
        for name, s in rows.items():
            print(
                f"{label:20} {name:34} {s['median_ms']:9.1f} {s['p90_ms']:9.1f} {s['max_ms']:9.1f}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
