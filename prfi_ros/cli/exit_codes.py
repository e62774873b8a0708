"""The exit status of every ``prfi`` command, and the words ``--help`` shows for it.

>>> exit_code_for(14), exit_code_for(11), exit_code_for(0)
(1, 2, 0)
"""

from __future__ import annotations

#: The command did what it was asked (a dry run that worked included).
EXIT_OK = 0
#: The work failed: no plan within the rate or the time, an upload or start failed, a node
#: stopped working.
EXIT_FAILED = 1
#: Bad input: an option, a file, a scene or radio name, or a request the scene cannot take
#: (a position outside the region or inside a building); the message names it. argparse's
#: own usage errors are 2 as well.
EXIT_BAD_INPUT = 2
#: Interrupted (Ctrl-C, SIGTERM, SIGHUP), after cleaning up.
EXIT_INTERRUPTED = 130

#: The table ``prfi --help`` and every subcommand's ``--help`` end with.
EXIT_CODES_HELP = """\
exit status (the same for every prfi command):
  0    done; a dry run that worked (prfi mission start without --confirm) is 0 too
  1    the work failed: no plan reached the rate in time, an upload or a start failed
  2    bad input: an option, a file, a scene or radio name, or a request the scene cannot
       take (BS/UE outside the region or inside a building); the message names it
  130  interrupted (Ctrl-C, SIGTERM); everything started was stopped first"""

#: Planning error codes (prfi_ros.planning.errors.ErrorCode values) that mean the request
#: itself was bad, not that planning failed.
BAD_INPUT_CODES = frozenset({10, 11, 12, 13, 15, 16, 40})


def exit_code_for(error_code: int) -> int:
    """The exit status of a plan result with this ``ErrorCode`` value."""
    if int(error_code) == 0:
        return EXIT_OK
    return EXIT_BAD_INPUT if int(error_code) in BAD_INPUT_CODES else EXIT_FAILED


def worst(codes: list[int]) -> int:
    """The status of several results: bad input before failure before done."""
    return max(codes, key=lambda c: (c == EXIT_BAD_INPUT, c == EXIT_FAILED), default=EXIT_OK)
