"""``prfi demo``: the whole system once, as an operator would use it.

Starts channel_map_node, planner_node and waypoint_bridge_node as separate processes on a
loopback-only DDS domain of its own, calls ``plan_relays`` for a BS/UE pair, lets the bridge
build (and, with ``--autopilot``, upload) both missions, and writes to ``--out``:

- ``plan.json``: the plan in the ``prfi plan --json`` form, as the planner answered it;
- ``uav<k>.waypoints`` / ``uav<k>.plan`` / ``missions.json``: the bridge's missions;
- ``trajectories_3d.png``, ``top_view.png``, ``rates.png``: pictures of the mission, the
  rates evaluated on the tomographic channel;
- ``logs/``: each node's output;
- with ``--record FILE.mcap``: an MCAP recording (ROS 2 CDR messages, ``ros2msg`` schemas) of
  the node set's latched topics (channel_map, scene_markers, capacity_map, relay_plan and per
  UAV planned_path and mission_status), for Foxglove or ``ros2 bag`` (MCAP storage plugin).

Exit status (the table of every ``prfi`` command): 0 on success, 1 if the plan, an upload
or a node failed, 2 on bad input (an argument, a scene or radio name, a node refusing its
parameters, a BS/UE the scene cannot take), 130 when interrupted (Ctrl-C, SIGTERM or
SIGHUP). Every node process is stopped before it returns; a signal that arrives while they
are being stopped does not cut that short (and should the demo itself be killed, the nodes
get SIGTERM from the kernel: see :mod:`prfi_ros.nodes.processes`).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import time
from pathlib import Path
from typing import Any, NoReturn

from prfi_ros.cli.exit_codes import (
    EXIT_BAD_INPUT,
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    exit_code_for,
)

#: The bundled case: across the paper city, corner to corner, at the paper's 100 Mbit/s.
DEFAULT_BS = "5,5,0"
DEFAULT_UE = "95,95,0"
DEFAULT_RATE_BPS = 100e6
DEFAULT_ORIGIN = "47.397742,8.545594,488.0"

#: Per bundled scene: the demo's BS, UE (X,Y,Z m), rate (bit/s) and planning time budget (s;
#: 0: the planner's own) when not given. Helsinki: a BS by the harbour to a UE in the streets
#: 450 m south-east, at 60 Mbit/s, over 446 real buildings (a plan over the whole city took
#: about 3 minutes on a busy 2-core machine, hence the budget).
SCENE_CASES: dict[str, tuple[str, str, float, float]] = {
    "paper_city": (DEFAULT_BS, DEFAULT_UE, DEFAULT_RATE_BPS, 0.0),
    "helsinki": ("300,1200,0", "700,1000,0", 60e6, 600.0),
}

EXIT_USAGE = EXIT_BAD_INPUT

#: Signals that end the demo early, like Ctrl-C: the node set is stopped first.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``demo`` subcommand."""
    p = subparsers.add_parser(
        "demo",
        help="run the node set once: plan a relay mission, show it and export it",
        description=(
            "Start the node set, plan a relay mission over DDS, build the MAVLink missions "
            "and write files and pictures."
        ),
    )
    cases = "; ".join(f"{k}: {b} -> {u}, {r:g}" for k, (b, u, r, _) in SCENE_CASES.items())
    p.add_argument("--bs", help=f"BS position X,Y,Z in m (per bundled scene: {cases})")
    p.add_argument("--ue", help="UE position X,Y,Z in m (per bundled scene, as --bs)")
    p.add_argument("--rate", type=float, help="minimum UE rate, bit/s (per bundled scene)")
    p.add_argument("--scene", default="paper_city", help="scene YAML or bundled name")
    p.add_argument("--radio", default="paper", help="radio profile YAML or bundled name")
    p.add_argument("--planner", default="prfi", help="prfi | prfi_plus | prm | benchmark1..3")
    p.add_argument("--relays", type=int, default=2, help="number of relay UAVs (2)")
    p.add_argument("--seed", type=int, default=1, help="planner seed (1)")
    p.add_argument(
        "--r-cc", type=float, default=1e3, help="command-and-control rate per UAV, bit/s (1e3)"
    )
    p.add_argument("--v-max", type=float, default=2.5, help="maximum UAV speed, m/s (2.5)")
    p.add_argument("--out", default="demo-output", help="output folder (demo-output)")
    p.add_argument(
        "--origin",
        help=f"map origin LAT,LON,ALT (WGS-84; default: the scene's origin, else {DEFAULT_ORIGIN})",
    )
    p.add_argument("--autopilot-profile", default="px4", choices=("px4", "ardupilot"), help="(px4)")
    p.add_argument(
        "--autopilot",
        action="extend",
        nargs="+",
        default=[],
        metavar="CONNECTION",
        help=(
            "upload the missions to these pymavlink connections, UAV-1 first "
            "(or K=CONNECTION for UAV K), e.g. udpin:0.0.0.0:14540"
        ),
    )
    p.add_argument(
        "--domain-id",
        type=int,
        default=None,
        help="ROS_DOMAIN_ID, 0..232 (default: a free one in 1..101, the range ROS 2 "
        "recommends on Linux: no DDS participant of this machine on it, no other prfi "
        "process holding it)",
    )
    p.add_argument(
        "--record",
        metavar="FILE.mcap",
        help="record the node set's topics to this MCAP file (Foxglove, ros2 bag)",
    )
    p.add_argument(
        "--timeout",
        type=float,
        help="bound on each wait, s (60; the scene's planning budget + 30 s if larger)",
    )
    from prfi_ros.cli.demo_live import add_options

    add_options(p)
    p.set_defaults(func=run)


def _usage(message: str) -> NoReturn:
    """End the demo on a bad argument: the message and exit status 2 (no node started)."""
    print(message, file=sys.stderr)
    raise SystemExit(EXIT_USAGE)


def _point(text: str, name: str) -> list[float]:
    parts = text.split(",")
    try:
        values = [float(v) for v in parts]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        _usage(f"prfi demo: --{name} must be X,Y,Z in metres, got {text!r}")
    return values


def _domain_lease(domain_id: int | None) -> Any:
    """A lease on a free domain in 1..101, or ``None`` for ``--domain-id`` (checked: out of
    range exits 2; one with other participants on it is used, with a warning)."""
    from prfi_ros.nodes.domains import domain_in_use, pick_free_domain

    if domain_id is None:
        try:
            return pick_free_domain()
        except RuntimeError as err:
            print(f"prfi demo: {err}", file=sys.stderr)
            raise SystemExit(EXIT_FAILED) from err
    if not 0 <= domain_id <= 232:
        _usage(f"prfi demo: --domain-id must be in 0..232, got {domain_id}")
    if domain_in_use(domain_id):
        print(
            f"prfi demo: warning: ROS_DOMAIN_ID {domain_id} has other DDS participants on "
            "this machine; their nodes and ours will see each other",
            file=sys.stderr,
        )
    return None


def _check_configuration(args: argparse.Namespace) -> None:
    """Exit 2 naming the problem (and the bundled names) if --scene or --radio is unusable."""
    from prfi_ros.planning import PrfiError, load_radio_profile, load_scene

    for option, load, value in (
        ("--scene", load_scene, args.scene),
        ("--radio", load_radio_profile, args.radio),
    ):
        try:
            load(value)
        except PrfiError as err:
            _usage(f"prfi demo: {option}: {err}")


def _connections(specs: list[str], relays: int) -> list[str]:
    """Per-UAV connection strings from ``CONNECTION`` (next UAV) or ``K=CONNECTION`` specs.

    >>> _connections(["udpin:0.0.0.0:14540", "2=tcp:127.0.0.1:5760"], 2)
    ['udpin:0.0.0.0:14540', 'tcp:127.0.0.1:5760']
    """
    connections = [""] * relays
    for spec in specs:
        key, sep, rest = spec.partition("=")
        if sep and key.strip().isdigit():
            k, connection = int(key), rest.strip()
        else:
            free = [i for i, c in enumerate(connections, start=1) if not c]
            if not free:
                _usage(f"prfi demo: more --autopilot connections than {relays} relays")
            k, connection = free[0], spec.strip()
        if not 1 <= k <= relays:
            _usage(f"prfi demo: --autopilot UAV {k} is not in 1..{relays}")
        if not connection:
            _usage(f"prfi demo: --autopilot {spec!r} has no connection string")
        connections[k - 1] = connection
    return connections


def _plan_json(response: Any, args: argparse.Namespace, bs: list, ue: list) -> dict[str, Any]:
    """The planner's answer in the ``prfi plan --json`` form."""
    from prfi_ros.nodes.mission_messages import path_trajectory
    from prfi_ros.planning import ErrorCode

    trajectories = []
    for k, path in enumerate(response.paths, start=1):
        traj = path_trajectory(k, path)
        trajectories.append(
            [
                {"t": float(t), "x": float(x), "y": float(y), "z": float(z)}
                for t, (x, y, z) in zip(traj.t, traj.xyz, strict=True)
            ]
        )

    def finite(v: float) -> float | None:
        return float(v) if math.isfinite(v) else None

    code = int(response.error_code)
    return {
        "status": "success" if code == 0 else "failure",
        "error_code": code,
        "error_name": ErrorCode(code).name if code in ErrorCode._value2member_map_ else "",
        "message": response.error_msg,
        "planner": args.planner,
        "relays": len(response.paths),
        "seed": args.seed,
        "scene": {"name": str(args.scene), "path": None},
        "frame": "map",
        "bs": bs,
        "ue": ue,
        "rate_bps": args.rate,
        "planning_time_s": float(response.planning_time_s),
        "connection_time_s": finite(response.connection_time_s),
        "ue_rate_bps": finite(response.ue_rate_bps),
        "plan_id": int(response.plan_id),
        "trajectories": trajectories,
    }


def _pictures(args: argparse.Namespace, plan: dict[str, Any], out: Path) -> list[Path]:
    """Draw the mission; rates evaluated on the tomographic channel."""
    import numpy as np

    from prfi_ros.planning import (
        Trajectory,
        evaluate,
        load_radio_profile,
        load_scene,
        make_channel,
    )
    from prfi_ros.viz.mission_figures import plot_3d_view, plot_rates, plot_top_view

    scene = load_scene(args.scene)
    radio = load_radio_profile(args.radio)
    trajectories = [
        Trajectory(
            times=np.array([w["t"] for w in traj]),
            positions=np.array([[w["x"], w["y"], w["z"]] for w in traj]),
        )
        for traj in plan["trajectories"]
    ]
    bs, ue = np.array(plan["bs"]), np.array(plan["ue"])
    evaluation = evaluate(
        trajectories,
        make_channel("tomographic", scene, radio),
        bs,
        ue,
        rate_bps=args.rate,
        r_cc_bps=args.r_cc,
        v_max_mps=args.v_max,
        scene=scene,
    )
    rate = args.rate / 1e6
    return [
        plot_3d_view(
            scene, bs, ue, trajectories, out / "trajectories_3d.png", f"PRFI, {rate:g} Mbit/s"
        ),
        plot_top_view(scene, bs, ue, trajectories, out / "top_view.png"),
        plot_rates(evaluation, args.rate, out / "rates.png"),
    ]


def _raise_interrupt(signum: int, _frame: object) -> None:
    raise KeyboardInterrupt(signal.Signals(signum).name)


def _say_still_stopping(signum: int, _frame: object) -> None:
    print(
        f"prfi demo: {signal.Signals(signum).name}: still stopping the node processes ...",
        file=sys.stderr,
    )


def _set_handlers(handler: Any) -> dict[int, Any]:
    """Install ``handler`` for STOP_SIGNALS; return the previous handlers."""
    return {sig: signal.signal(sig, handler) for sig in STOP_SIGNALS}


def _restore_handlers(previous: dict[int, Any]) -> None:
    for sig, handler in previous.items():
        signal.signal(sig, handler if handler is not None else signal.SIG_DFL)


def _fill_defaults(args: argparse.Namespace) -> None:
    """BS, UE and rate of the scene's demo case (paper_city's for others); origin of the scene."""
    bs, ue, rate, budget = SCENE_CASES.get(Path(args.scene).stem, SCENE_CASES["paper_city"])
    args.time_budget = budget
    if args.timeout is None:
        args.timeout = max(60.0, budget + 30.0)
    args.bs = args.bs if args.bs is not None else bs
    args.ue = args.ue if args.ue is not None else ue
    args.rate = args.rate if args.rate is not None else rate
    if args.origin is None:
        from prfi_ros.planning import PrfiError, load_scene

        try:
            origin = getattr(load_scene(args.scene), "origin", None)
        except PrfiError as err:
            _usage(f"prfi demo: --scene: {err}")
        if origin is None:
            args.origin = DEFAULT_ORIGIN
        else:
            args.origin = f"{origin.lat_deg:.9g},{origin.lon_deg:.9g},{origin.alt_m:.9g}"


def run(args: argparse.Namespace) -> int:
    """Run the demo mission; see the module docstring."""
    _fill_defaults(args)
    bs, ue = _point(args.bs, "bs"), _point(args.ue, "ue")
    if not (math.isfinite(args.rate) and args.rate > 0):
        _usage(f"prfi demo: --rate must be a positive bit/s value, got {args.rate}")
    from prfi_ros.planning.plan_types import MAX_RELAYS

    if not (math.isfinite(args.timeout) and args.timeout > 0):
        _usage(f"prfi demo: --timeout must be a positive number of seconds, got {args.timeout}")
    if not 1 <= args.relays <= MAX_RELAYS:
        _usage(f"prfi demo: --relays must be in 1..{MAX_RELAYS}, got {args.relays}")
    connections = _connections(args.autopilot, args.relays)
    _check_configuration(args)
    fleet = None
    if args.live:
        from prfi_ros.cli.demo_live import start_fleet_at, walk_points

        walk_points(args, ue)  # exit 2 on a bad walk before anything starts
        args.autopilot_profile = "ardupilot"  # the simulated fleet's flavour
        fleet = start_fleet_at(args, bs)
        connections = fleet.connections
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()

    from prfi_ros.nodes.node_set import NodeSet, NodeSetError, relay_mission_nodes
    from prfi_ros.nodes.processes import ros_environment
    from prfi_ros.nodes.spin import EXIT_INVALID_CONFIG

    lease = _domain_lease(args.domain_id)
    domain = lease.domain_id if lease is not None else args.domain_id
    env = ros_environment(domain)
    os.environ.update(env)  # this process's own client joins the same domain
    bridge_params: dict[str, object] = {
        "origin": args.origin,
        "autopilot": args.autopilot_profile,
        "connections": "[" + ", ".join(f"'{c}'" for c in connections) + "]",
        "system_ids": "[" + ", ".join(str(k) for k in range(1, args.relays + 1)) + "]",
    }
    nodes = relay_mission_nodes(
        {"scene_file": args.scene, "radio_profile": args.radio}, None, bridge_params
    )
    node_set = NodeSet(nodes, env=env, log_dir=out / "logs", startup_timeout_s=args.timeout)
    previous = _set_handlers(_raise_interrupt)  # SIGTERM and SIGHUP end it like Ctrl-C
    try:
        try:
            print(f"prfi demo: starting the node set on ROS_DOMAIN_ID {domain} (loopback only) ...")
            try:
                node_set.start()
            except NodeSetError as err:
                print(f"prfi demo: {err}", file=sys.stderr)
                # A node that refused its parameters (exit 2) is bad input; else it failed.
                code = EXIT_BAD_INPUT if err.exit_code == EXIT_INVALID_CONFIG else EXIT_FAILED
            else:
                from prfi_ros.cli.demo_live import live_mission

                code = (
                    _mission(args, bs, ue, connections, out, started)
                    if fleet is None
                    else live_mission(args, bs, ue, fleet, out, started)
                )
        except KeyboardInterrupt as exc:
            why = str(exc) or "SIGINT"
            print(
                f"\nprfi demo: interrupted ({why}); stopping the node processes ...",
                file=sys.stderr,
            )
            code = EXIT_INTERRUPTED
        finally:
            _set_handlers(_say_still_stopping)  # a second Ctrl-C must not cut the teardown short
            codes = node_set.stop()
    finally:
        _restore_handlers(previous)
        if lease is not None:
            lease.release()
        if fleet is not None:
            fleet.close()
    alive = [name for name, proc in node_set.processes.items() if proc.alive()]
    if alive:
        print(f"prfi demo: processes still running: {', '.join(alive)}", file=sys.stderr)
        return EXIT_FAILED
    if code == 0 and any(c not in (0, None) for c in codes.values()):
        print(f"prfi demo: node exit codes {codes}", file=sys.stderr)
    print(
        "prfi demo: all node processes stopped.",
        file=sys.stdout if code == 0 else sys.stderr,
    )
    return code


def plan_fields(target: Any, args: argparse.Namespace, bs: list[float], ue: list[float]) -> Any:
    """Fill the PlanRelays fields of ``target`` (a request or a RelayMission goal)."""
    from geometry_msgs.msg import Point

    target.header.frame_id = "map"
    target.bs, target.ue = Point(x=bs[0], y=bs[1], z=bs[2]), Point(x=ue[0], y=ue[1], z=ue[2])
    target.min_ue_rate_bps = float(args.rate)
    target.num_relays = int(args.relays)
    target.planner = args.planner
    target.seed = int(args.seed)
    target.cc_rate_bps = float(args.r_cc)
    target.max_speed_mps = float(args.v_max)
    target.time_budget_s = float(args.time_budget)  # 0: the planner node's own
    return target


def _mission(
    args: argparse.Namespace,
    bs: list[float],
    ue: list[float],
    connections: list[str],
    out: Path,
    started: float,
) -> int:
    """Plan over DDS, export (and upload) the missions, draw; the node set is running."""

    from prfi_interfaces.srv import ExportMissions, PlanRelays
    from prfi_ros.nodes.ros_client import RosClient

    client = RosClient("prfi_demo")
    recorder = None
    if args.record:
        from prfi_ros.nodes.recorder import TopicRecorder, node_set_topics

        recorder = TopicRecorder(client.node, node_set_topics(args.relays))
    try:
        request = plan_fields(PlanRelays.Request(), args, bs, ue)
        print(
            f"prfi demo: plan_relays BS {tuple(bs)} -> UE {tuple(ue)} at "
            f"{args.rate / 1e6:g} Mbit/s ({args.planner}, {args.relays} relays) ..."
        )
        response = client.call(PlanRelays, "plan_relays", request, timeout_s=args.timeout)
        plan = _plan_json(response, args, bs, ue)
        (out / "plan.json").write_text(json.dumps(plan, indent=2) + "\n")
        if response.error_code != PlanRelays.Response.SUCCESS:
            print(
                f"prfi demo: the planner refused: [{plan['error_name']}] {response.error_msg}",
                file=sys.stderr,
            )
            return exit_code_for(response.error_code)

        # The bridge answers for this plan, waiting (export_wait_s) until the latched
        # relay_plan has reached it.
        export = ExportMissions.Request(directory=str(out.resolve()), plan_id=response.plan_id)
        exported = client.call(ExportMissions, "export_missions", export, timeout_s=args.timeout)
        if exported.error_code != ExportMissions.Response.SUCCESS:
            print(f"prfi demo: the bridge could not export: {exported.error_msg}", file=sys.stderr)
            return EXIT_FAILED
        for path in exported.removed:
            print(f"prfi demo: removed {path} (a mission file of an earlier plan)")
        code = 0
        upload_note = "missions exported only (no --autopilot given)"
        if any(connections):
            from std_srvs.srv import Trigger

            uploaded = client.call(
                Trigger, "upload_missions", Trigger.Request(), timeout_s=args.timeout
            )
            upload_note = uploaded.message
            if not uploaded.success:
                code = EXIT_FAILED
                upload_note = _after_stop_advice(uploaded.message, args, out)
        if recorder is not None:
            _write_recording(client, recorder, Path(args.record), args.timeout)
        pictures = _pictures(args, plan, out)
        _print_summary(plan, out, pictures, exported.files, upload_note, time.monotonic() - started)
        return code
    finally:
        client.close()


def _write_recording(client: Any, recorder: Any, path: Path, timeout_s: float) -> None:
    """Wait (at most ``timeout_s``) until every recorded topic had a message, then write.

    A topic still silent then is named on stderr; the file holds what did arrive.
    """
    try:
        client.wait_for(lambda: not recorder.missing(), timeout_s, "a message on every topic")
    except TimeoutError:
        print(
            f"prfi demo: warning: no message on {', '.join(recorder.missing())} to record",
            file=sys.stderr,
        )
    path.parent.mkdir(parents=True, exist_ok=True)
    counts = recorder.write(path)
    print(f"prfi demo: recorded {sum(counts.values())} messages on {len(counts)} topics to {path}")


def _after_stop_advice(message: str, args: argparse.Namespace, out: Path) -> str:
    """The bridge's upload failure, with advice that still works once the demo's nodes
    are stopped: ``prfi mission upload`` of the exported plan (the bridge's own advice,
    calling its upload_missions service, does not)."""
    from prfi_ros.nodes.waypoint_bridge_node import RETRY_ADVICE

    uavs = " ".join(
        f"--uav {k}={c}" for k, c in enumerate(_connections(args.autopilot, args.relays), 1) if c
    )
    return (
        message.replace(f"; {RETRY_ADVICE}", "")
        + f"; to retry: prfi mission upload {out / 'plan.json'} --origin={args.origin} "
        f"--autopilot {args.autopilot_profile} {uavs}"
    )


def _print_summary(
    plan: dict[str, Any],
    out: Path,
    pictures: list[Path],
    files: list[str],
    upload_note: str,
    elapsed_s: float,
) -> None:
    print()
    print(
        f"  connection time  {plan['connection_time_s']:.1f} s "
        "(UE rate first reaches the requirement; tomographic channel)"
    )
    print(f"  final UE rate    {plan['ue_rate_bps'] / 1e6:.1f} Mbit/s")
    print(f"  planning time    {plan['planning_time_s'] * 1e3:.0f} ms (planner node)")
    for k, traj in enumerate(plan["trajectories"], start=1):
        end = traj[-1]
        print(
            f"  UAV-{k}            {len(traj)} waypoints, holds ({end['x']:.1f}, {end['y']:.1f}, "
            f"{end['z']:.1f}) m from t = {end['t']:.1f} s"
        )
    print(f"  missions         {upload_note}")
    print(f"  files in {out}/:")
    for path in [out / "plan.json", *map(Path, files), *pictures]:
        print(f"    {Path(path).name}")
    print(f"prfi demo: done in {elapsed_s:.1f} s.")
