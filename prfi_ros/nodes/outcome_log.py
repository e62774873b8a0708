"""Log a request's outcome at the severity it deserves, from one call site per severity."""

from __future__ import annotations

from rclpy.impl.rcutils_logger import RcutilsLogger


def log_outcome(logger: RcutilsLogger, ok: bool, text: str) -> None:
    """Log ``text`` as info (``ok``) or as a warning, each from its own line.

    rclpy refuses a second severity from one call site ("Logger severity cannot be changed
    between calls"), so choosing the logging method first and calling it from one line made
    the first failure after a success (or the reverse) raise in the service or action callback.
    """
    if ok:
        logger.info(text)
    else:
        logger.warning(text)
