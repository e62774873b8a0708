"""The ``prfi`` command line: one entry point, one module per subcommand.

Each subcommand module exposes ``register(subparsers)``, which adds its parser and sets
``func`` to a callable ``(args) -> int`` (the exit status). Heavy imports (numpy, rclpy)
happen inside those callables, so ``prfi --help`` stays fast.

Option values may start with a minus (``--bs -30,-30,0``, ``--origin -35.36,149.16,584``):
:func:`join_negative_values` joins them to their option before argparse sees them.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys
from collections.abc import Iterator, Sequence

from prfi_ros.cli.exit_codes import EXIT_CODES_HELP

#: A value that starts like a negative number: "-30,-30,0", "-.5", "-1e3", "-35.36,149.16".
_NEGATIVE_VALUE = re.compile(r"-\.?\d")

#: Subcommand modules, in the order ``prfi --help`` lists them.
SUBCOMMAND_MODULES: tuple[str, ...] = (
    "prfi_ros.cli.info",
    "prfi_ros.cli.plan",
    "prfi_ros.cli.mission",
    "prfi_ros.cli.sim_fleet",
    "prfi_ros.cli.scene",
    "prfi_ros.cli.experiment",
    "prfi_ros.cli.demo",
)


#: Stands in an epilog for the bundled scenes and radio profiles, listed only when the help
#: is shown (finding them imports the planning library, too slow for every start).
BUNDLED_PLACEHOLDER = "{bundled configuration}"


def bundled_listing() -> str:
    """``bundled scenes: ...`` and ``bundled radio profiles: ...`` lines."""
    from prfi_ros.planning.config_paths import bundled_names

    return (
        f"bundled scenes (--scene NAME): {', '.join(bundled_names('scenes')) or 'none'}\n"
        f"bundled radio profiles (--radio NAME): {', '.join(bundled_names('radio')) or 'none'}"
    )


class PrfiParser(argparse.ArgumentParser):
    """An ArgumentParser whose help lists the bundled configuration when it is shown."""

    def format_help(self) -> str:
        if self.epilog and BUNDLED_PLACEHOLDER in self.epilog:
            self.epilog = self.epilog.replace(BUNDLED_PLACEHOLDER, bundled_listing())
        return super().format_help()


def _takes_configuration(parser: argparse.ArgumentParser) -> bool:
    return any({"--scene", "--radio"} & set(a.option_strings) for a in parser._actions)


def build_parser() -> argparse.ArgumentParser:
    """Return the ``prfi`` argument parser with every subcommand registered.

    Every command's ``--help`` ends with the exit-status table; those that take ``--scene``
    or ``--radio`` (and ``prfi --help``) also list the bundled scenes and radio profiles.
    """
    parser = PrfiParser(
        prog="prfi",
        description="Plan and fly multi-hop UAV relay trajectories (PRFI).",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in SUBCOMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    for p in _parsers(parser):
        own = f"{p.epilog}\n\n" if p.epilog else ""
        listing = f"\n\n{BUNDLED_PLACEHOLDER}" if p is parser or _takes_configuration(p) else ""
        p.epilog = own + EXIT_CODES_HELP + listing
        if p.formatter_class is argparse.HelpFormatter:
            p.formatter_class = argparse.RawDescriptionHelpFormatter
    return parser


def _parsers(parser: argparse.ArgumentParser) -> Iterator[argparse.ArgumentParser]:
    """``parser`` and every subcommand parser below it."""
    yield parser
    for action in parser._actions:  # argparse keeps no public list of subparsers
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                yield from _parsers(sub)


def _single_value_options(parser: argparse.ArgumentParser) -> set[str]:
    """Option strings that take exactly one value in every (sub)parser that has them."""
    single: set[str] = set()
    other: set[str] = set()
    for p in _parsers(parser):
        for action in p._actions:
            one = action.nargs is None or action.nargs == 1
            for option in action.option_strings:
                (single if one and action.nargs != 0 else other).add(option)
    return single - other


def join_negative_values(parser: argparse.ArgumentParser, argv: Sequence[str]) -> list[str]:
    """Join each single-value option to a following value that starts with ``-`` and a digit.

    argparse takes ``-35.36,149.16,584`` for an option ("expected one argument"): its
    negative-number rule matches plain numbers only. ``--origin -35.36,149.16,584`` becomes
    ``--origin=-35.36,149.16,584`` (``-o-1`` for a short option); nothing after ``--``.

    >>> p = argparse.ArgumentParser()
    >>> _ = p.add_argument("--bs"); _ = p.add_argument("--json", action="store_true")
    >>> join_negative_values(p, ["--bs", "-30,-30,0", "--json"])
    ['--bs=-30,-30,0', '--json']
    """
    options = _single_value_options(parser)
    out: list[str] = []
    tokens = list(argv)
    i = 0
    while i < len(tokens):
        token = tokens[i]
        if token == "--":
            out.extend(tokens[i:])
            break
        if token in options and i + 1 < len(tokens) and _NEGATIVE_VALUE.match(tokens[i + 1]):
            sep = "=" if token.startswith("--") else ""
            out.append(f"{token}{sep}{tokens[i + 1]}")
            i += 2
            continue
        out.append(token)
        i += 1
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``prfi`` with ``argv`` (default: ``sys.argv[1:]``) and return the exit status."""
    parser = build_parser()
    args = parser.parse_args(join_negative_values(parser, sys.argv[1:] if argv is None else argv))
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
