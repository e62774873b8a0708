"""``prfi scene import``: OpenStreetMap (PBF/XML) or GeoJSON buildings to a prism scene YAML.

``prfi scene import Helsinki.osm.pbf --out helsinki.yaml --name helsinki`` writes the
buildings as polygon prisms in local ENU metres with a geodetic ``origin`` (the region's
south-west corner; see prfi_ros/planning/osm_import.py for every default). Warnings (an odd
height tag, a dropped sliver) go to stderr, naming the feature. Exit status: 0 written, 2 for
bad input (missing, empty or broken file, no buildings, an unreadable feature, a bad option).
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from prfi_ros.planning.osm_import import ImportOptions

_EXIT_CONFIG = 2

#: Numeric options: flag -> (ImportOptions field, help with ImportOptions' default).
_NUMBER_OPTIONS: dict[str, tuple[str, str]] = {
    "alt": ("alt_m", "ground altitude at the origin, m AMSL (0)"),
    "default-height": ("default_height_m", "height of a building without height tags, m (10)"),
    "level-height": ("level_height_m", "metres per building:levels (3)"),
    "margin": ("margin_m", "region margin around the buildings, m (20)"),
    "simplify": ("simplify_m", "ring simplification tolerance, m (0.1; 0 keeps every vertex)"),
    "min-fly-height": ("min_fly_height_m", "lowest fly height, m (10)"),
    "max-fly-height": ("max_fly_height_m", "top fly height, m (70; raised to tallest + margin)"),
    "fly-margin": ("fly_margin_m", "clearance over the tallest building, m (10)"),
    "absorption": ("absorption_db_per_m", "buildings' absorption, dB/m (1)"),
}


def _floats(text: str, n: tuple[int, ...], what: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if len(values) not in n:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
    return values


def _bbox(text: str) -> tuple[float, ...]:
    return _floats(text, (4,), "SOUTH,WEST,NORTH,EAST in degrees")


def _origin(text: str) -> tuple[float, ...]:
    values = _floats(text, (2, 3), "LAT,LON[,ALT] (deg, deg, m AMSL)")
    return values if len(values) == 3 else (*values, 0.0)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``scene`` subcommand (``scene import``)."""
    parser = subparsers.add_parser("scene", help="make scene files (import OpenStreetMap)")
    actions = parser.add_subparsers(dest="scene_command", metavar="ACTION", required=True)
    p = actions.add_parser(
        "import",
        help="import building footprints from OSM PBF/XML or GeoJSON",
        description="Import building footprints (polygons with holes, multipolygons) from an "
        "OpenStreetMap PBF/XML or a GeoJSON file into a prism scene YAML in local ENU metres "
        "with a geodetic origin. Map data (c) OpenStreetMap contributors, ODbL.",
    )
    p.add_argument("file", help="input .osm.pbf, .osm (XML) or .geojson file")
    p.add_argument("--out", required=True, help="scene YAML to write")
    p.add_argument("--name", help="scene name (default: the output file's stem)")
    p.add_argument(
        "--bbox",
        type=_bbox,
        help="clip to SOUTH,WEST,NORTH,EAST (deg); the region is then the bbox and the "
        "origin its south-west corner",
    )
    p.add_argument(
        "--origin",
        type=_origin,
        help="geodetic origin LAT,LON[,ALT] of the ENU frame (default: the region's "
        "south-west corner at --alt)",
    )
    for flag, (field, what) in _NUMBER_OPTIONS.items():
        p.add_argument(f"--{flag}", dest=field, type=float, help=what)
    p.add_argument("--quiet", action="store_true", help="do not print warnings")
    p.set_defaults(func=run)


def _command(args: argparse.Namespace, options: ImportOptions) -> str:
    """The command line that makes the same file (every option spelled out)."""
    words = ["prfi", "scene", "import", Path(args.file).name, "--out", Path(args.out).name]
    if args.name:
        words += ["--name", args.name]
    for flag, value in (("--bbox", args.bbox), ("--origin", args.origin)):
        if value is not None:
            words.append(f"{flag}={','.join(f'{v:g}' for v in value)}")
    for flag, (field, _) in _NUMBER_OPTIONS.items():
        words += [f"--{flag}", f"{getattr(options, field):g}"]
    return " ".join(shlex.quote(w) for w in words)


def run(args: argparse.Namespace) -> int:
    """Import ``args.file`` and write ``args.out``; 2 on bad input."""
    from prfi_ros.planning.errors import PrfiError
    from prfi_ros.planning.osm_import import ImportOptions, import_buildings, scene_yaml

    out = Path(args.out)
    try:
        options = ImportOptions(
            bbox=args.bbox,
            origin=args.origin,
            name=args.name or out.name.split(".")[0],
            **{
                field: getattr(args, field)
                for field, _ in _NUMBER_OPTIONS.values()
                if getattr(args, field) is not None
            },
        )
        result = import_buildings(args.file, options)
    except PrfiError as err:
        print(f"prfi scene import: {err}", file=sys.stderr)
        return _EXIT_CONFIG
    if not args.quiet:
        for warning in result.warnings:
            print(f"warning: {warning}", file=sys.stderr)
    header = (
        f"Made by prfi scene import from {Path(args.file).name} "
        f"({result.features_read} features read, {len(result.buildings)} buildings):\n"
        f"  {_command(args, options)}\n"
    )
    try:
        out.write_text(scene_yaml(result, header), encoding="utf-8")
    except OSError as exc:
        print(f"prfi scene import: cannot write {out}: {exc.strerror}", file=sys.stderr)
        return _EXIT_CONFIG
    print(f"wrote {out}: {len(result.buildings)} buildings, region {result.scene['region']}")
    return 0
