"""Fly the demo plan on two real SITL vehicles per autopilot and say how on time they were.

    python benchmarks/sitl_flight.py [--autopilot ardupilot|px4|both] [--sitl DIR]
        [--instances N,M] [--takeoff-alt M] [--resample S] [--speed-reserve R] [--json FILE]

The demo plan: paper city, BS 5,5,0, UE 90,92,0, 100 Mbit/s, seed 1, 2 relays (PRFI),
planned with a 0.25 m/s speed reserve (trajectories at 2.25 m/s, the limit 2.5 m/s: planned
T_c 36.8 s; ``--speed-reserve 0``: the plan at the limit, T_c 33.1 s). Two
vehicles per autopilot are started with ``run-copter`` / ``run-px4`` from ``--sitl``
(default ``../shared/sitl`` beside the repository) at the plan's take-off point, the
missions are uploaded and started exactly as ``prfi mission start --confirm`` does
(readiness, parameters, arm, take-off to the safe height, hold, synchronised release), the
positions are recorded at 10 Hz from the release (t = 0) and evaluated with the planning
library's tomographic channel. Printed per autopilot:

- flown T_c (the UE gets its rate from then on) vs the planned T_c;
- per relay, the largest distance from the flown path (the plan raised to the safe
  take-off height) at the same time, and when;
- per relay and plan leg, the largest 3-D speed flown vs the plan's speed limit;
- how long the start took from the command to the release;
- how far each vehicle's clock fell behind ours during the flight, and (timed mode) the
  figures on our clock beside the ones on the plan clock the flight followed (the
  vehicles' own, docs/MISSION.md "Which clock the targets are judged on"): the targets are
  judged on the plan clock.

Targets (issue "Fly on time"): T_c within 2 s, each relay within 3 m, never above the limit.
SITL runs in real time (about 2 minutes per autopilot); run it un-niced on a quiet machine.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from prfi_ros.experiments.flown import flown_report
from prfi_ros.mission import MissionOptions, parse_origin, parse_plan
from prfi_ros.mission.flight_path import flight_path
from prfi_ros.mission.sitl import fly, free_instance, home_of, open_link, start_vehicle
from prfi_ros.mission.telemetry import Recording
from prfi_ros.mission.timed import TimedOptions
from prfi_ros.planning import Planner, PlanRequest, load_radio_profile, load_scene, make_channel

ORIGIN = "-35.363261,149.165230,584"
BS, UE, RATE, SEED = (5.0, 5.0, 0.0), (90.0, 92.0, 0.0), 1e8, 1
REPO = Path(__file__).resolve().parents[1]


def _plan(reserve_mps: float) -> tuple[dict, object]:
    scene, radio = load_scene("paper_city"), load_radio_profile("paper")
    request = PlanRequest(bs=BS, ue=UE, rate_bps=RATE, seed=SEED, speed_reserve_mps=reserve_mps)
    result = Planner(scene, radio).plan(request)
    doc = result.to_json_dict()
    if doc["status"] != "success":
        raise SystemExit(f"the demo plan failed: {doc['message']}")
    return doc, make_channel("tomographic", scene, radio)


def run(autopilot: str, args: argparse.Namespace, doc: dict, channel: object) -> dict:
    plan = parse_plan(doc)
    origin = parse_origin(ORIGIN)
    options = MissionOptions(resample_s=args.resample, takeoff_alt_m=args.takeoff_alt)
    homes = home_of(plan, origin)
    vehicles, links = [], []
    with tempfile.TemporaryDirectory(prefix=f"sitl-{autopilot}-") as tmp:
        try:
            taken: list[int] = []
            for k, home in enumerate(homes):
                if args.instances:
                    n = args.instances[k]
                else:
                    # Not the tests' instances (PX4 6..9, ArduCopter 8..39): a test run
                    # beside a benchmark must not collide with it.
                    candidates = range(0, 6) if autopilot == "px4" else range(0, 8)
                    n = free_instance(autopilot, candidates, taken)
                taken.append(n)
                vehicles.append(start_vehicle(args.sitl, autopilot, n, home, Path(tmp) / str(n)))
            links = [open_link(v) for v in vehicles]
            flight = fly(
                links,
                [v.system_id for v in vehicles],
                plan,
                origin,
                autopilot,
                options=options,
                timed=args.timed,
                timed_options=TimedOptions(**dict(args.set)),
                on_status=lambda uav, text: print(f"  [{autopilot}] UAV {uav}: {text}"),
            )
        finally:
            for link in links:
                link.close()
            for v in vehicles:
                v.stop()
    if args.json is not None:  # the raw recordings beside the figures
        arrays = {}
        for k, rec in enumerate(flight.recordings, start=1):
            arrays |= {f"t{k}": rec.t, f"xyz{k}": rec.xyz, f"v{k}": rec.velocity}
        for k, sent in enumerate(flight.commands, start=1):
            arrays[f"cmd{k}"] = sent
        for k, plan_t in enumerate(flight.plan_t, start=1):  # timed: on the plan clock
            arrays[f"plan_t{k}"] = plan_t
        np.savez(args.json.with_suffix(f".{autopilot}.npz"), **arrays)
    paths = [flight_path(t, args.takeoff_alt) for t in plan.trajectories]

    def judged(recordings: list) -> object:
        return flown_report(
            paths,
            recordings,
            doc["v_max_mps"],
            channel=channel,
            bs=BS,
            ue=UE,
            rate_bps=RATE,
            r_cc_bps=doc["r_cc_bps"],
        )

    wall = judged(flight.recordings)
    report = wall
    if flight.plan_t:  # timed: judged on the plan clock it followed (the vehicles' own)
        report = judged(
            [
                Recording(t, rec.xyz, rec.velocity)
                for t, rec in zip(flight.plan_t, flight.recordings, strict=True)
            ]
        )
    return {
        "autopilot": autopilot,
        "mode": "timed" if args.timed else "mission",
        "planned_tc_s": doc["connection_time_s"],
        "speed_reserve_mps": doc["speed_reserve_mps"],
        "flown_tc_s": report.connection_time_s,
        "max_distance_m": report.max_distance_m,
        "max_distance_at_s": report.max_distance_at_s,
        "leg_max_speed_mps": report.leg_max_speed_mps,
        "speed_limit_mps": report.speed_limit_mps,
        "start_command_to_release_s": flight.start_command_to_release_s,
        "holding_s": flight.start.holding_s,
        "release_lateness_s": flight.start.lateness_s,
        "samples": [len(r.t) for r in flight.recordings],
        "clock_lag_s": flight.clock_lag_s,
        "max_distance_vehicle_clock_m": _on_vehicle_clock(paths, flight),
        "clock": "plan (the vehicles' own)" if flight.plan_t else "ours",
        "wall_clock_tc_s": wall.connection_time_s,
        "wall_clock_max_distance_m": wall.max_distance_m,
        "load_average": os.getloadavg(),
    }


def _on_vehicle_clock(paths: list, flight: object) -> list[float]:
    """Per relay, the largest distance to the plan with each sample at its time on the
    vehicle's own clock (a simulator short of CPU falls behind real time)."""
    out = []
    for path, rec, own in zip(paths, flight.recordings, flight.vehicle_t, strict=False):
        if len(own) != len(rec.t):
            continue
        keep = own <= rec.t[-1]
        out.append(float(np.linalg.norm(path.position_at(own[keep]) - rec.xyz[keep], axis=1).max()))
    return out


def _print(row: dict) -> None:
    tc = row["flown_tc_s"]
    print(f"{row['autopilot']} ({row['mode']}; times on {row['clock']} clock):")
    flown = "never" if tc is None else f"{tc:.1f} s"
    diff = "" if tc is None else f" ({tc - row['planned_tc_s']:+.1f} s)"
    reserve = row["speed_reserve_mps"]
    kept = f" with a {reserve:g} m/s speed reserve" if reserve else " (no speed reserve)"
    print(f"  T_c flown {flown} vs planned {row['planned_tc_s']:.1f} s{diff}{kept}")
    pairs = zip(row["max_distance_m"], row["max_distance_at_s"], strict=True)
    for k, (d, at) in enumerate(pairs, start=1):
        legs = ", ".join(f"{v:.2f}" for v in row["leg_max_speed_mps"][k - 1])
        print(
            f"  UAV {k}: max distance to the plan at the same time {d:.2f} m (t = {at:.1f} s); "
            f"max speed per leg {legs} m/s (limit {row['speed_limit_mps']:.2f})"
        )
    print(
        f"  start command -> release {row['start_command_to_release_s']:.1f} s "
        f"(holding after {', '.join(f'{v:.1f}' for v in row['holding_s'].values())} s), "
        f"release {row['release_lateness_s'] * 1000:.0f} ms behind schedule; "
        f"{row['samples']} position samples"
    )
    if row["clock_lag_s"]:
        lags = ", ".join(f"{v:.2f}" for v in row["clock_lag_s"])
        own = " / ".join(f"{v:.2f}" for v in row["max_distance_vehicle_clock_m"])
        print(
            f"  vehicle clocks fell behind real time by {lags} s during the flight; on each "
            f"vehicle's own clock the max distance is {own} m"
        )
    if row["clock"] != "ours":
        wtc = row["wall_clock_tc_s"]
        print(
            "  on our (wall) clock instead: T_c "
            + ("never" if wtc is None else f"{wtc:.1f} s ({wtc - row['planned_tc_s']:+.1f} s)")
            + ", max distance "
            + " / ".join(f"{v:.2f}" for v in row["wall_clock_max_distance_m"])
            + " m"
        )
    print(
        "  load average (1, 5, 15 min) at the end: "
        + ", ".join(f"{v:.1f}" for v in row["load_average"])
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--autopilot", choices=("ardupilot", "px4", "both"), default="both")
    parser.add_argument("--sitl", type=Path, default=REPO.parent / "shared" / "sitl")
    parser.add_argument(
        "--instances",
        type=lambda s: [int(x) for x in s.split(",")],
        default=None,
        help="SITL instance numbers of the two vehicles (default: free ones, ArduCopter 0..7, "
        "PX4 0..5, beside the tests' ArduCopter 8..39 and PX4 6..9; PX4 knows 0..9 only)",
    )
    parser.add_argument("--takeoff-alt", type=float, default=5.0)
    parser.add_argument("--resample", type=float, default=0.0)
    parser.add_argument(
        "--timed",
        action="store_true",
        help="fly in the timed mode (streamed position + velocity) instead of missions alone",
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        type=lambda s: (s.split("=")[0], float(s.split("=")[1])),
        metavar="NAME=VALUE",
        help="a TimedOptions setting for the timed mode, e.g. --set lead_s=0.7 (repeatable)",
    )
    parser.add_argument(
        "--speed-reserve",
        type=float,
        default=0.25,
        help="plan the demo with this much of v_max kept back for catching up (m/s; "
        "PlanRequest.speed_reserve_mps; default 0.25): trajectories at v_max minus it, the "
        "limit v_max; 0: the paper's plan, at the limit",
    )
    parser.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = parser.parse_args(argv)
    if not (args.sitl / "run-copter").exists():
        print(f"no SITL builds in {args.sitl}", file=sys.stderr)
        return 2
    doc, channel = _plan(args.speed_reserve)
    rows = []
    for autopilot in ("ardupilot", "px4") if args.autopilot == "both" else (args.autopilot,):
        row = run(autopilot, args, doc, channel)
        _print(row)
        rows.append(row)
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=2, default=float))
    ok = all(
        r["flown_tc_s"] is not None
        and abs(r["flown_tc_s"] - r["planned_tc_s"]) <= 2.0
        and max(r["max_distance_m"]) <= 3.0
        and max(np.concatenate([np.asarray(v) for v in r["leg_max_speed_mps"]]))
        <= r["speed_limit_mps"]
        for r in rows
    )
    print(
        "targets (T_c within 2 s, within 3 m, never above the limit):", "met" if ok else "NOT met"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
