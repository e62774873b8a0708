"""The ``prfi`` command line: one entry point, one module per subcommand.

Each subcommand module exposes ``register(subparsers)``, which adds its parser and sets
``func`` to a callable ``(args) -> int`` (the exit status). Heavy imports (numpy, rclpy)
happen inside those callables, so ``prfi --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

#: Subcommand modules, in the order ``prfi --help`` lists them.
SUBCOMMAND_MODULES: tuple[str, ...] = (
    "prfi_ros.cli.info",
    "prfi_ros.cli.plan",
    "prfi_ros.cli.mission",
    "prfi_ros.cli.scene",
    "prfi_ros.cli.experiment",
    "prfi_ros.cli.demo",
)


def build_parser() -> argparse.ArgumentParser:
    """Return the ``prfi`` argument parser with every subcommand registered."""
    parser = argparse.ArgumentParser(
        prog="prfi",
        description="Plan and fly multi-hop UAV relay trajectories (PRFI).",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in SUBCOMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``prfi`` with ``argv`` (default: ``sys.argv[1:]``) and return the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
