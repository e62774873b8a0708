"""``prfi plan``: plan relay trajectories on a scene, one request or a JSON-lines batch.

``prfi plan --scene config/scenes/paper_city.yaml --bs 5,5,0 --ue 95,95,0 --rate 1e8 --json``
prints one JSON object (the PLAN.json contract: ``status``, ``error_code``, ``message``,
``planning_time_s``, ``preparation_time_s``, ``connection_time_s``, ``ue_rate_bps``,
``trajectories`` as per-UAV lists of ``{t, x, y, z}`` in s and m of the scene's local ENU
frame, plus ``scene``, ``frame``, ``rate_bps``, ``r_cc_bps``, ``v_max_mps``, ``bs``, ``ue``).
On a scene with a geodetic origin, ``--bs-geo LAT,LON[,ALT]`` and ``--ue-geo LAT,LON[,ALT]``
give the terminals in WGS-84 degrees instead (ALT: metres above the origin's altitude, the
scene's z; default the ground), and the plan carries ``origin`` ``{lat, lon, alt}``.
``--batch FILE.jsonl`` plans one request per line and prints one result per line, in
order, reusing the per-scene preparation; a bad line gets its own error result (with
``line``). A line is a JSON object with the keys of the ``--json`` output (the short names
are accepted too)::

    {"bs": [5, 5, 0], "ue": [95, 95, 0], "rate_bps": 1e8}
    {"bs": "5,30,0", "ue": [95, 62, 0], "rate": 1.2e8, "seed": 2, "planner": "prm"}

``bs`` or ``bs_geo``, ``ue`` or ``ue_geo`` (``[x, y, z]`` or ``"x,y,z"`` in m; geodetic
``[lat, lon(, alt)]``) and ``rate_bps`` (or ``rate``, bit/s) are required; ``seed``,
``planner``, ``relays``, ``r_cc_bps`` (``r_cc``), ``v_max_mps`` (``v_max``),
``time_budget_s`` (``time_budget``), ``takeoff_spacing_m`` (``takeoff_spacing``),
``min_separation_m`` (``min_separation``), ``speed_reserve_mps`` (``speed_reserve``),
``takeoff_points`` and ``start_config`` (``[[x, y, z], …]``, one point per relay, m) are
optional.

Speed reserve: ``--speed-reserve R`` plans the trajectories at ``v_max - R`` (m/s), so a
vehicle that falls behind its plan (a corner, a gust, an autopilot slower than its
setpoint) can catch up without flying faster than ``v_max``; the plan's ``v_max_mps`` stays
the limit and ``speed_reserve_mps`` says how much was kept back (0 by default: the paper's
plans).

Take-off and separation: by default the relays take off from a ring around the launch
point, neighbours ``--takeoff-spacing`` (6 m) apart, and every pair keeps
``--min-separation`` (5 m) at every time; ``--paper-takeoff`` is the paper's setting (all
at the BS, no separation; both 0). ``--takeoff K=X,Y,Z`` gives relay K's take-off point
and ``--start K=X,Y,Z`` its current position in the air (a plan from there: replanning in
flight); give either for every relay 1…K. The JSON output carries ``starts`` (each relay's
first point), ``airborne``, ``min_separation_m`` and ``min_relay_distance_m`` (the closest
two relays come, exact).
Exit status: 0 if every plan succeeded, 1 if planning failed (e.g. UNREACHABLE_RATE,
TIMEOUT), 2 on bad input: a missing or malformed option or batch line, a position the scene
cannot take, an invalid scene, radio profile or algorithm parameter (``--samples``,
``--neighbours``). A batch with both gives 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from prfi_ros.cli.exit_codes import EXIT_BAD_INPUT, exit_code_for, worst

#: Batch-line keys: the ``--json`` output name of each request field, and its short name.
BATCH_KEYS: dict[str, str] = {
    "bs": "bs",
    "ue": "ue",
    "bs_geo": "bs_geo",
    "ue_geo": "ue_geo",
    "rate_bps": "rate",
    "seed": "seed",
    "planner": "planner",
    "relays": "relays",
    "r_cc_bps": "r_cc",
    "v_max_mps": "v_max",
    "time_budget_s": "time_budget",
    "takeoff_spacing_m": "takeoff_spacing",
    "min_separation_m": "min_separation",
    "speed_reserve_mps": "speed_reserve",
    "takeoff_points": "takeoff_points",
    "start_config": "start_config",
}
_LONG_NAMES = {short: long for long, short in BATCH_KEYS.items()}


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``plan`` subcommand."""
    p = subparsers.add_parser(
        "plan",
        help="plan relay trajectories (PRFI, plain PR or the paper's benchmarks)",
        description="Plan the trajectories of K relay UAVs from the BS to serve the UE.",
    )
    p.add_argument("--scene", required=True, help="scene YAML file or bundled name")
    p.add_argument("--radio", default="paper", help="radio profile YAML or name (paper)")
    p.add_argument("--bs", help="BS position X,Y,Z in metres")
    p.add_argument("--ue", help="UE position X,Y,Z in metres")
    p.add_argument(
        "--bs-geo",
        metavar="LAT,LON[,ALT]",
        help="BS in WGS-84 degrees, ALT m above the scene origin's altitude (default: ground); "
        "needs a scene with an origin",
    )
    p.add_argument("--ue-geo", metavar="LAT,LON[,ALT]", help="UE like --bs-geo")
    p.add_argument("--rate", type=float, help="minimum UE rate in bit/s")
    p.add_argument(
        "--planner",
        default="prfi",
        help="prfi, prfi_plus, prm, benchmark1, benchmark2 or benchmark3 (default prfi)",
    )
    p.add_argument(
        "--relays", type=int, default=None, help="number of relays K (default 2; 1 for benchmark1)"
    )
    p.add_argument("--seed", type=int, default=None, help="random seed (reported if omitted)")
    p.add_argument("--r-cc", type=float, default=None, help="command-and-control rate, bit/s")
    p.add_argument("--v-max", type=float, default=None, help="maximum UAV speed, m/s")
    p.add_argument("--time-budget", type=float, default=None, help="planning budget, s")
    p.add_argument(
        "--speed-reserve",
        type=float,
        default=None,
        help="speed kept back for catching up, m/s: trajectories fly at most v_max minus it, "
        "so a vehicle behind its plan can catch up within v_max (default 0)",
    )
    p.add_argument(
        "--takeoff-spacing",
        type=float,
        default=None,
        metavar="M",
        help="take-off ring around the launch point: neighbours M metres apart (default 6)",
    )
    p.add_argument(
        "--min-separation",
        type=float,
        default=None,
        metavar="M",
        help="every pair of relays at least M metres apart at every time (default 5)",
    )
    p.add_argument(
        "--paper-takeoff",
        action="store_true",
        help="the paper's setting: every relay takes off at the BS, no separation (both 0)",
    )
    p.add_argument(
        "--takeoff",
        action="append",
        metavar="K=X,Y,Z",
        help="relay K's take-off point in metres (repeat for every relay 1..K)",
    )
    p.add_argument(
        "--start",
        action="append",
        metavar="K=X,Y,Z",
        help="relay K's current position in the air, m: plan from there (every relay 1..K)",
    )
    p.add_argument("--samples", type=int, default=500, help="sampled CPs C (default 500)")
    p.add_argument("--neighbours", type=int, default=50, help="roadmap neighbours (50)")
    p.add_argument(
        "--batch",
        metavar="FILE.jsonl",
        help="plan one request per line: a JSON object with the --json output's keys, e.g. "
        '{"bs": [5, 5, 0], "ue": [95, 95, 0], "rate_bps": 1e8, "seed": 1}; also accepted: '
        "rate, r_cc, v_max, time_budget (the option names)",
    )
    p.add_argument("--json", action="store_true", help="print JSON (one object per plan)")
    p.set_defaults(func=run)


def _parse_point(text: Any, name: str) -> Any:
    """'X,Y,Z' -> [x, y, z]; lists pass through; anything else is left for validation."""
    if isinstance(text, str):
        try:
            return [float(v) for v in text.split(",")]
        except ValueError:
            return text
    return text


def _relay_points(items: list[str] | None, name: str) -> list[Any] | None:
    """``["1=X,Y,Z", "2=X,Y,Z"]`` (or plain ``X,Y,Z`` in relay order) -> a list of points.

    Relay numbers must be 1…K, each once; a malformed item raises ``ValueError`` naming
    ``name`` (the request field).
    """
    if not items:
        return None
    points: dict[int, Any] = {}
    for n, item in enumerate(items, start=1):
        key, sep, rest = item.partition("=")
        try:
            k = int(key) if sep else n
        except ValueError:
            raise ValueError(f"{name}: {item!r} is not K=X,Y,Z") from None
        if k in points:
            raise ValueError(f"{name}: relay {k} is given twice")
        points[k] = _parse_point(rest if sep else item, name)
    if sorted(points) != list(range(1, len(points) + 1)):
        raise ValueError(f"{name}: relays must be numbered 1..K, got {sorted(points)}")
    return [points[k] for k in sorted(points)]


def _missing_terminal(entry: dict[str, Any], prefix: str, scene: Any) -> tuple[str, str] | None:
    """(field, message) for a missing or doubly given terminal or rate, or a geographic
    position on a scene without an origin; ``prefix`` is ``"--"`` for options."""

    def opt(key: str) -> str:
        return f"--{key.replace('_', '-')}" if prefix else f"'{key}'"

    for name in ("bs", "ue"):
        geo = f"{name}_geo"
        has_local, has_geo = entry.get(name) is not None, entry.get(geo) is not None
        if not has_local and not has_geo:
            return name, f"{opt(name)} or {opt(geo)} is required"
        if has_local and has_geo:
            return geo, f"give {opt(name)} or {opt(geo)}, not both"
        if has_geo and scene.origin is None:
            return geo, (
                f"{opt(geo)} needs a scene with a geodetic origin; scene {scene.name!r} has "
                f"none (add origin: {{lat, lon, alt}} to its YAML, or give {opt(name)} in m)"
            )
    if entry.get("rate") is None:
        return "rate", f"{opt('rate')} is required" if prefix else "'rate' missing"
    return None


def _error_dict(code: Any, field: str | None, message: str, **extra: Any) -> dict[str, Any]:
    return {
        "status": "failure",
        "error_code": int(code),
        "error_name": code.name,
        "message": message,
        "field": field,
        "trajectories": [],
        **extra,
    }


def _summary(d: dict[str, Any]) -> str:
    if d["status"] != "success":
        field = f" ({d['field']})" if d.get("field") else ""
        return f"FAILED [{d.get('error_name')}]{field} {d.get('message')}"
    lines = [
        f"{d['planner']}: {d['relays']} relay(s), T_c = {d['connection_time_s']:.2f} s, "
        f"UE rate {d['ue_rate_bps'] / 1e6:.1f} Mbit/s (tomographic), "
        f"planned in {d['planning_time_s'] * 1e3:.1f} ms "
        f"(+{d['preparation_time_s']:.2f} s preparation), seed {d['seed']}"
    ]
    for k, traj in enumerate(d["trajectories"]):
        end = traj[-1]
        lines.append(
            f"  UAV-{k + 1}: {len(traj)} waypoints, ends at "
            f"({end['x']:.1f}, {end['y']:.1f}, {end['z']:.1f}) m at t = {end['t']:.1f} s"
        )
    return "\n".join(lines)


def _emit(d: dict[str, Any], as_json: bool) -> None:
    print(json.dumps(d) if as_json else _summary(d), flush=True)


def run(args: argparse.Namespace) -> int:
    """Plan the request(s) and print the result(s)."""
    from prfi_ros.planning import (
        ErrorCode,
        Planner,
        PlannerSettings,
        PlanRequest,
        PrfiError,
        load_radio_profile,
        load_scene,
    )
    from prfi_ros.planning.plan_types import PAPER_TAKEOFF, RING_TAKEOFF

    try:
        scene = load_scene(args.scene)
        radio = load_radio_profile(args.radio)
        takeoff = PAPER_TAKEOFF if args.paper_takeoff else RING_TAKEOFF
        settings = PlannerSettings(n_samples=args.samples, neighbours=args.neighbours, **takeoff)
    except PrfiError as err:
        _emit(_error_dict(err.code, err.field, err.message), args.json)
        return EXIT_BAD_INPUT
    planner = Planner(scene, radio, settings)

    def request_from(entry: dict[str, Any]) -> PlanRequest:
        name = entry.get("planner") or "prfi"
        default_relays = 1 if name == "benchmark1" else 2
        return PlanRequest(
            bs=_parse_point(entry.get("bs"), "bs"),
            ue=_parse_point(entry.get("ue"), "ue"),
            bs_geo=_parse_point(entry.get("bs_geo"), "bs_geo"),
            ue_geo=_parse_point(entry.get("ue_geo"), "ue_geo"),
            rate_bps=entry.get("rate"),
            relays=entry.get("relays") if entry.get("relays") is not None else default_relays,
            planner=name,
            seed=entry.get("seed"),
            r_cc_bps=entry.get("r_cc"),
            v_max=entry.get("v_max"),
            time_budget_s=entry.get("time_budget"),
            takeoff_spacing_m=entry.get("takeoff_spacing"),
            min_separation_m=entry.get("min_separation"),
            speed_reserve_mps=entry.get("speed_reserve"),
            takeoff_points=_points_field(entry.get("takeoff_points")),
            start_config=_points_field(entry.get("start_config")),
        )

    if args.batch is None:
        entry = {
            "bs": args.bs,
            "ue": args.ue,
            "bs_geo": args.bs_geo,
            "ue_geo": args.ue_geo,
            "rate": args.rate,
            "relays": args.relays,
            "planner": args.planner,
            "seed": args.seed,
            "r_cc": args.r_cc,
            "v_max": args.v_max,
            "time_budget": args.time_budget,
            "takeoff_spacing": args.takeoff_spacing,
            "min_separation": args.min_separation,
            "speed_reserve": args.speed_reserve,
        }
        try:
            entry["takeoff_points"] = _relay_points(args.takeoff, "takeoff_points")
            entry["start_config"] = _relay_points(args.start, "start_config")
        except ValueError as exc:
            field = str(exc).split(":")[0]
            _emit(_error_dict(ErrorCode.INVALID_ARGUMENT, field, str(exc)), args.json)
            return EXIT_BAD_INPUT
        problem = _missing_terminal(entry, "--", scene)
        if problem:
            _emit(_error_dict(ErrorCode.INVALID_ARGUMENT, *problem), args.json)
            return EXIT_BAD_INPUT
        result = planner.plan(request_from(entry)).to_json_dict()
        _emit(result, args.json)
        return exit_code_for(result["error_code"])

    try:
        with open(args.batch) as handle:
            lines = handle.read().splitlines()
    except OSError as exc:
        _emit(_error_dict(ErrorCode.INVALID_ARGUMENT, "batch", str(exc)), args.json)
        return EXIT_BAD_INPUT
    codes: list[int] = []
    allowed = set(BATCH_KEYS) | set(BATCH_KEYS.values())
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            entry = json.loads(line)
            if not isinstance(entry, dict):
                raise ValueError("a batch line must be a JSON object")
            unknown = set(entry) - allowed
            if unknown:
                raise KeyError(sorted(unknown)[0])
            entry = _short_keys(entry, number)
            problem = _missing_terminal(entry, "", scene)
            if problem:
                field = _LONG_NAMES.get(problem[0], problem[0])
                message = problem[1].replace(f"'{problem[0]}'", f"'{field}'")
                result = _error_dict(ErrorCode.INVALID_ARGUMENT, field, f"line {number}: {message}")
            else:
                result = planner.plan(request_from(entry)).to_json_dict()
        except KeyError as exc:
            result = _error_dict(
                ErrorCode.INVALID_ARGUMENT,
                str(exc.args[0]),
                f"line {number}: unknown key {exc.args[0]!r} (allowed: {', '.join(BATCH_KEYS)}; "
                f"or the short names {', '.join(v for k, v in BATCH_KEYS.items() if k != v)})",
            )
        except (ValueError, TypeError) as exc:
            result = _error_dict(ErrorCode.INVALID_ARGUMENT, "batch", f"line {number}: {exc}")
        result["line"] = number
        codes.append(exit_code_for(result["error_code"]))
        _emit(result, args.json)
    return worst(codes)


def _points_field(value: Any) -> Any:
    """A list of points, each ``[x, y, z]`` or ``"x,y,z"``; anything else left for validation."""
    if isinstance(value, list):
        return [_parse_point(v, "point") for v in value]
    return value


def _short_keys(entry: dict[str, Any], number: int) -> dict[str, Any]:
    """A batch line with every key under its short name; both names of one field: an error."""
    out: dict[str, Any] = {}
    for key, value in entry.items():
        short = BATCH_KEYS.get(key, key)
        if short in out:
            long_name = next(k for k, v in BATCH_KEYS.items() if v == short)
            raise ValueError(f"'{long_name}' and '{short}' name the same field: give one")
        out[short] = value
    return out


if __name__ == "__main__":  # pragma: no cover
    from prfi_ros.cli import main

    sys.exit(main(["plan", *sys.argv[1:]]))
