"""The one way our nodes run: the Jazzy init / spin / shutdown idiom, with start-up errors.

A bad start-up parameter raises :class:`~prfi_ros.planning.errors.PrfiError` in the node's
constructor; it is logged naming the key and the process exits with
:data:`EXIT_INVALID_CONFIG`. Ctrl-C / SIGINT and an external shutdown end the spin cleanly.

A node started by our launcher (``PRFI_SUPERVISOR_PID`` set, see
:class:`~prfi_ros.nodes.processes.NodeProcess`) watches its parent: once the launcher is
gone it interrupts itself like Ctrl-C, and exits outright if that has not ended it within
:data:`ORPHAN_GRACE_S`. The parent-death signal alone was seen to leave a node running when
the machine was loaded.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time
from collections.abc import Callable

import rclpy
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.node import Node

from prfi_ros.planning.errors import PrfiError

#: Exit status when the start-up parameters are invalid.
EXIT_INVALID_CONFIG = 2
#: Seconds an orphaned node has for a clean shutdown before it exits outright.
ORPHAN_GRACE_S = 3.0
#: Exit status of a node that ended because its launcher was gone.
EXIT_ORPHANED = 3


def _watch_supervisor(name: str, supervisor_pid: int, poll_s: float = 0.25) -> None:
    """Stop this process once its parent is no longer ``supervisor_pid`` (daemon thread)."""

    def watch() -> None:
        while os.getppid() == supervisor_pid:
            time.sleep(poll_s)
        rclpy.logging.get_logger(name).warning(
            f"launcher (pid {supervisor_pid}) is gone: shutting down"
        )
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(ORPHAN_GRACE_S)
        os._exit(EXIT_ORPHANED)

    threading.Thread(target=watch, name="supervisor-watch", daemon=True).start()


def run_node(
    name: str,
    make_node: Callable[[], Node],
    make_executor: Callable[[Node], Executor],
    args: list[str] | None = None,
) -> int:
    """Create the node, spin it until shut down, tear down; return the exit status."""
    rclpy.init(args=args)
    supervisor = os.environ.get("PRFI_SUPERVISOR_PID", "")
    if supervisor.isdigit():
        _watch_supervisor(name, int(supervisor))
    node: Node | None = None
    executor: Executor | None = None
    code = 0
    try:
        node = make_node()
        executor = make_executor(node)
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except PrfiError as err:
        rclpy.logging.get_logger(name).fatal(f"invalid parameter '{err.field}': {err.message}")
        code = EXIT_INVALID_CONFIG
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            close = getattr(node, "close", None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    _exit_if_work_abandoned(code)
    return code


def _exit_if_work_abandoned(code: int) -> None:
    """End the process at once with ``code`` while abandoned work still runs on a daemon thread.

    A plan dropped at shutdown goes on in numpy/scipy on its daemon thread; finalizing the
    interpreter under it was seen to end the planner with SIGSEGV instead of exit status 0
    (once, on a loaded machine). With such a thread alive, flush and ``os._exit`` instead.
    """
    current = threading.current_thread()
    busy = [
        t
        for t in threading.enumerate()
        if t is not current and t.daemon and t.is_alive() and t.name != "supervisor-watch"
    ]
    if busy:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        os._exit(code)
