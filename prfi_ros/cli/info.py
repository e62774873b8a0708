"""``prfi info``: where the package, its bundled configuration and its ROS pieces are.

Lists the bundled scenes and radio profiles (the names ``--scene`` and ``--radio`` take)
with the file each name finds.
"""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

import prfi_ros


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``info`` subcommand."""
    parser = subparsers.add_parser("info", help="show the installed package and its data")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the package version, its location and whether ROS 2 and the interfaces import."""
    print(f"prfi_ros {prfi_ros.__version__} at {Path(prfi_ros.__file__).parent}")
    for module in ("rclpy", "prfi_interfaces.srv", "pymavlink"):
        found = importlib.util.find_spec(module.split(".")[0]) is not None
        print(f"  {module:22s} {'available' if found else 'missing'}")
    from prfi_ros.planning.config_paths import bundled_names, resolve_config_file

    for kind, title in (
        ("scenes", "bundled scenes (--scene NAME)"),
        ("radio", "bundled radio profiles (--radio NAME)"),
    ):
        print(f"{title}:")
        for name in bundled_names(kind):
            print(f"  {name:22s} {resolve_config_file(name, kind)}")
    return 0
