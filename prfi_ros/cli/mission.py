"""``prfi mission``: turn PLAN.json into autopilot missions, upload them, start them.

- ``prfi mission export PLAN.json --origin LAT,LON,ALT --autopilot px4|ardupilot --out DIR``
  writes ``uav<k>.waypoints`` (QGC WPL 110), ``uav<k>.plan`` (QGroundControl) and
  ``missions.json`` per UAV. Without ``--origin``, the plan's own ``origin`` (from a scene
  with a geodetic origin) ties it to WGS-84; ``--origin`` overrides it.
- ``prfi mission upload PLAN.json --origin ... --autopilot ... --uav K=CONNECTION ...``
  uploads UAV K's mission over CONNECTION and verifies it by downloading it back.
- ``prfi mission start PLAN.json --origin ... --autopilot ... --uav K=CONNECTION ...
  --confirm`` checks every UAV holds its mission, waits until each is ready, arms them,
  takes them off to the safe height and releases them together (``--timed``: then flies
  them on the plan's clock, streaming their planned velocities).
- ``prfi mission signing-setup --uav K=CONNECTION --signing-key FILE --confirm`` gives the
  vehicles the signing key (SETUP_SIGNING) over a link the operator trusts (USB, a cable).

``upload`` and ``start`` sign every message with ``--signing-key FILE`` (MAVLink 2 signing;
see prfi_ros.mission.signing for the file's forms) and then drop unsigned messages from the
vehicles unless ``--allow-unsigned``; ``--connect-timeout S`` waits for a vehicle that is
not up yet.

Exit status: 0 done (``start`` without ``--confirm``, a dry run, is 0 too), 1 a transfer or
start failed, 2 bad input (the message names the field).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from prfi_ros.cli.exit_codes import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``mission`` subcommand and its ``export``, ``upload`` and ``start`` actions."""
    parser = subparsers.add_parser(
        "mission",
        help="export, upload and start MAVLink missions from a plan",
        description="Turn PLAN.json (from `prfi plan --json`) into MAVLink missions.",
    )
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)

    export = actions.add_parser("export", help="write .waypoints and .plan files per UAV")
    _common(export)
    export.add_argument("--out", required=True, metavar="DIR", help="output directory")
    export.set_defaults(func=run)

    upload = actions.add_parser("upload", help="upload each UAV's mission and verify it")
    _common(upload)
    _links(upload)
    upload.add_argument(
        "--no-verify",
        action="store_true",
        help="skip the download-and-compare after an acknowledged upload",
    )
    upload.set_defaults(func=run)

    start = actions.add_parser(
        "start", help="check, arm and start every UAV's mission together (explicit only)"
    )
    _common(start)
    _links(start)
    start.add_argument(
        "--no-arm", action="store_true", help="the vehicles are armed already; only start"
    )
    start.add_argument(
        "--timed",
        action="store_true",
        help="fly on the plan's clock: after the take-off and hold, stream each relay's "
        "planned velocity (GUIDED / OFFBOARD) until the plan ends, the uploaded missions "
        "as the fallback; blocks for the flight",
    )
    start.add_argument(
        "--ready-timeout",
        type=float,
        default=60.0,
        metavar="S",
        help="wait this long for each vehicle to be ready to arm (GPS fix, EKF, pre-arm)",
    )
    start.add_argument(
        "--confirm",
        action="store_true",
        help="really arm and start the vehicles (without it, only say what would happen)",
    )
    start.set_defaults(func=run)

    setup = actions.add_parser(
        "signing-setup",
        help="give the vehicles the signing key (SETUP_SIGNING) over a trusted link",
        description="Send SETUP_SIGNING with the key of --signing-key to each vehicle, over a "
        "link you trust (USB or a cable: the key travels in clear), then check that the "
        "vehicle answers signed messages. ArduPilot keeps the key across reboots.",
    )
    _links(setup)
    setup.add_argument(
        "--confirm",
        action="store_true",
        help="really send the key (without it, only say what would happen)",
    )
    setup.set_defaults(func=_run_signing_setup)


def _run_signing_setup(args: argparse.Namespace) -> int:
    from prfi_ros.cli.mission_signing import run_signing_setup

    return run_signing_setup(args)


def _common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("plan", metavar="PLAN.json", help="output of `prfi plan --json`")
    parser.add_argument(
        "--origin",
        metavar="LAT,LON,ALT",
        help="WGS-84 position of the map origin: degrees, degrees, metres (default: the "
        "plan's origin, given when its scene has one)",
    )
    parser.add_argument(
        "--takeoff-alt",
        type=float,
        default=5.0,
        metavar="M",
        help="safe take-off height above the take-off ground, metres (default 5); each relay "
        "takes off to it and holds until all are released together",
    )
    parser.add_argument(
        "--autopilot", required=True, choices=("px4", "ardupilot"), help="autopilot profile"
    )
    parser.add_argument(
        "--resample",
        type=float,
        default=0.0,
        metavar="S",
        help="resampling interval in seconds; 0 (default): corner waypoints only",
    )


def _links(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--uav",
        action="append",
        required=True,
        metavar="K=CONNECTION",
        help="UAV K (1 = nearest the base station) is reached over CONNECTION, e.g. "
        "1=udpin:0.0.0.0:14540 or 2=serial:/dev/ttyUSB0:57600; repeat per UAV",
    )
    parser.add_argument(
        "--sysid",
        action="append",
        default=[],
        metavar="K=ID",
        help="MAVLink system id of UAV K (default: the first autopilot heard on its link)",
    )
    parser.add_argument(
        "--timeout",
        type=float,
        default=1.5,
        metavar="S",
        help="wait for a count or command reply, seconds (default 1.5; items 0.25)",
    )
    parser.add_argument("--retries", type=int, default=5, help="resends per message (default 5)")
    parser.add_argument(
        "--heartbeat-timeout",
        type=float,
        default=5.0,
        metavar="S",
        help="wait for each autopilot's heartbeat, seconds (default 5)",
    )
    parser.add_argument(
        "--connect-timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="wait this long for a vehicle that is not up yet: a refused TCP connection is "
        "retried and the first heartbeat awaited until then (default 10; 0: one try)",
    )
    parser.add_argument(
        "--signing-key",
        metavar="FILE",
        help="sign every message with this MAVLink 2 key: a 32-byte file, 'hex:' and 64 hex "
        "digits, or 'passphrase:' and a passphrase (SHA-256, as MAVProxy and QGroundControl)",
    )
    parser.add_argument(
        "--allow-unsigned",
        action="store_true",
        help="with --signing-key: also accept unsigned messages from the vehicles (default: "
        "dropped); badly signed ones are always dropped",
    )


def _pairs(values: list[str], option: str) -> dict[int, str]:
    from prfi_ros.mission.errors import MissionConfigError

    out: dict[int, str] = {}
    for value in values:
        key, sep, rest = value.partition("=")
        if not sep or not key.strip().isdigit() or int(key) < 1 or not rest.strip():
            raise MissionConfigError(option, f"expected K=VALUE with K >= 1, got {value!r}")
        k = int(key)
        if k in out:
            raise MissionConfigError(option, f"UAV {k} is given twice")
        out[k] = rest.strip()
    return out


def run(args: argparse.Namespace) -> int:
    """Run ``prfi mission ACTION``; print what happened; return the exit status."""
    from prfi_ros.mission import (
        MissionConfigError,
        MissionError,
        PlanFileError,
        build_missions,
        read_plan,
    )
    from prfi_ros.mission.builder import MissionOptions

    try:
        plan = read_plan(args.plan)
        origin = _origin(args, plan)
        options = MissionOptions(resample_s=args.resample, takeoff_alt_m=args.takeoff_alt)
        missions = build_missions(plan, origin, args.autopilot, options=options)
        if args.action == "export":
            return _export(args, missions)
        links = _pairs(args.uav, "uav")
        sysids = {k: _sysid(v) for k, v in _pairs(args.sysid, "sysid").items()}
        unknown = sorted(set(links) - {m.uav for m in missions})
        if unknown:
            raise MissionConfigError(
                "uav", f"the plan has UAVs 1..{len(missions)}; no UAV {unknown[0]}"
            )
        if args.action == "upload":
            return _upload(args, missions, links, sysids)
        return _start(args, plan, missions, links, sysids)
    except (PlanFileError, MissionConfigError) as err:
        print(f"prfi mission {args.action}: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except MissionError as err:
        print(f"prfi mission {args.action}: {err}", file=sys.stderr)
        return EXIT_FAILED


def _origin(args: argparse.Namespace, plan: Any) -> Any:
    """``--origin`` if given (noting when it differs from the plan's), else the plan's."""
    from prfi_ros.mission import MissionConfigError, parse_origin

    if args.origin is None:
        if plan.origin is None:
            raise MissionConfigError(
                "origin",
                "the plan has no origin (its scene has no geodetic origin): give --origin "
                "LAT,LON,ALT",
            )
        o = plan.origin
        print(f"origin from the plan: {o.lat_deg:.7f},{o.lon_deg:.7f},{o.alt_m:g}")
        return o
    origin = parse_origin(args.origin)
    if plan.origin is not None and (
        (origin.lat_deg, origin.lon_deg, origin.alt_m)
        != (plan.origin.lat_deg, plan.origin.lon_deg, plan.origin.alt_m)
    ):
        print(
            f"note: --origin {args.origin} overrides the plan's origin "
            f"{plan.origin.lat_deg:.7f},{plan.origin.lon_deg:.7f},{plan.origin.alt_m:g}",
            file=sys.stderr,
        )
    return origin


def _sysid(text: str) -> int:
    from prfi_ros.mission.errors import MissionConfigError

    if not text.isdigit() or not 1 <= int(text) <= 255:
        raise MissionConfigError("sysid", f"system id {text!r} is not in 1..255")
    return int(text)


def _export(args: argparse.Namespace, missions: list[Any]) -> int:
    from prfi_ros.mission import export_missions

    exported = export_missions(missions, args.out)
    for path in exported.removed:
        print(f"removed {path} (a mission file of an earlier plan: its UAV is not in this one)")
    for path in exported.written:
        print(path)
    for m in missions:
        print(
            f"UAV {m.uav}: {m.count} items ({m.profile}), start +{m.start_delay_s:.2f} s, "
            f"climb {m.takeoff_speed_mps:.2f} m/s, holds the final position from "
            f"{m.end_time_s:.1f} s, fingerprint {m.fingerprint}"
        )
    return 0


def _settings(args: argparse.Namespace) -> Any:
    from prfi_ros.mission import MissionConfigError, ProtocolSettings

    if not args.timeout > 0 or not args.heartbeat_timeout > 0:
        raise MissionConfigError("timeout", "timeouts must be positive seconds")
    if args.retries < 0:
        raise MissionConfigError("retries", f"{args.retries} must be >= 0")
    return ProtocolSettings(
        count_timeout_s=args.timeout,
        max_retries=args.retries,
        heartbeat_timeout_s=args.heartbeat_timeout,
    )


def _signing(args: argparse.Namespace) -> Any:
    """The SigningConfig of --signing-key / --allow-unsigned (``None``: no signing)."""
    from prfi_ros.mission import MissionConfigError
    from prfi_ros.mission.signing import SigningConfig, read_signing_key

    if not args.connect_timeout >= 0:
        raise MissionConfigError("connect-timeout", f"{args.connect_timeout} must be >= 0 s")
    if args.signing_key is None:
        if args.allow_unsigned:
            raise MissionConfigError("allow-unsigned", "only means something with --signing-key")
        return None
    key = read_signing_key(args.signing_key, "signing-key")
    return SigningConfig(key, require_signed=not args.allow_unsigned)


def _uploaders(args: argparse.Namespace, links: dict[int, str], sysids: dict[int, int]) -> dict:
    from prfi_ros.mission import MavLink, MissionConfigError, MissionUploader

    settings = _settings(args)
    shared = [c for c in set(links.values()) if list(links.values()).count(c) > 1]
    for connection in shared:
        users = sorted(k for k, c in links.items() if c == connection)
        if any(k not in sysids for k in users):
            raise MissionConfigError(
                "sysid",
                f"UAVs {', '.join(map(str, users))} share {connection}: give --sysid for each",
            )
    opened: dict[str, Any] = {}
    made: dict[int, Any] = {}
    signing = _signing(args)
    try:
        for k, connection in sorted(links.items()):
            if connection not in opened:  # one radio may carry several UAVs
                opened[connection] = MavLink(
                    connection,
                    field=f"uav{k}.connection",
                    connect_timeout_s=args.connect_timeout,
                    signing=signing,
                )
            made[k] = MissionUploader(opened[connection], sysids.get(k), uav=k, settings=settings)
    except Exception:
        for link in opened.values():
            link.close()
        raise
    return made


def _upload(
    args: argparse.Namespace, missions: list[Any], links: dict[int, str], sysids: dict[int, int]
) -> int:
    from prfi_ros.mission import MissionError

    uploaders = _uploaders(args, links, sysids)
    failed: list[int] = []
    try:
        for m in missions:
            if m.uav not in uploaders:
                print(f"UAV {m.uav}: no --uav given, its mission was NOT uploaded")
                failed.append(m.uav)
                continue
            try:
                rep = uploaders[m.uav].upload(m, verify=not args.no_verify)
            except MissionError as err:
                print(f"UAV {m.uav}: FAILED: {err}", file=sys.stderr)
                failed.append(m.uav)
                continue
            extra = "; ".join(rep.notes)
            print(
                f"UAV {m.uav} (system {rep.system}): {rep.items} items in "
                f"{rep.duration_s:.2f} s, {'verified' if rep.verified else 'acknowledged'}, "
                f"fingerprint {rep.fingerprint} (re-requests {rep.rerequests}, "
                f"count resends {rep.count_resends}, restarts {rep.restarts})"
                + (f"; {extra}" if extra else "")
            )
    finally:
        for up in uploaders.values():
            up.close()
    if failed:
        print(
            f"missions are NOT all in place (UAV {', '.join(map(str, failed))}): do not start; "
            "fix and rerun the upload",
            file=sys.stderr,
        )
        return EXIT_FAILED
    print("all missions in place; start them with `prfi mission start ... --confirm`")
    return 0


def _start(
    args: argparse.Namespace,
    plan: Any,
    missions: list[Any],
    links: dict[int, str],
    sysids: dict[int, int],
) -> int:
    from prfi_ros.mission import MissionConfigError, start_missions
    from prfi_ros.mission.timed import TimedOptions, fly_timed

    missing = [m.uav for m in missions if m.uav not in links]
    if missing:
        raise MissionConfigError(
            "uav",
            f"the relays start together: give --uav for every UAV (missing: "
            f"{', '.join(map(str, missing))})",
        )
    schedule = ", ".join(f"UAV {m.uav} at +{m.start_delay_s:.2f} s" for m in missions)
    if not args.confirm:
        print(
            f"would check each mission, {'arm and ' if not args.no_arm else ''}start: "
            f"{schedule}."
            " Add --confirm to do it."
        )
        return EXIT_OK  # a dry run that worked
    if not args.ready_timeout > 0:
        raise MissionConfigError("ready_timeout", "must be positive seconds")
    uploaders = _uploaders(args, links, sysids)
    say = lambda uav, text: print(f"UAV {uav}: {text}", flush=True)  # noqa: E731
    try:
        if args.timed:
            flown = fly_timed(
                [uploaders[m.uav] for m in missions],
                missions,
                plan.trajectories,
                options=TimedOptions(speed_limit_mps=plan.extra.get("v_max_mps")),
                on_status=say,
                ready_timeout_s=args.ready_timeout,
            )
            print(
                "timed flight done; every relay holds its final position (AUTO)"
                + (
                    f"; fell back to the mission: UAV {sorted(flown.fallbacks)}"
                    if flown.fallbacks
                    else ""
                )
            )
            return 0
        report = start_missions(
            [uploaders[m.uav] for m in missions],
            missions,
            arm=not args.no_arm,
            command_timeout_s=args.timeout,
            retries=args.retries,
            on_status=say,
            ready_timeout_s=args.ready_timeout,
        )
    finally:
        for up in uploaders.values():
            up.close()
    print(
        f"all missions started (latest release {report.lateness_s * 1000:.0f} ms behind schedule)"
    )
    return 0
