"""The one way our nodes run: the Jazzy init / spin / shutdown idiom, with start-up errors.

A bad start-up parameter raises :class:`~prfi_ros.planning.errors.PrfiError` in the node's
constructor; it is logged naming the key and the process exits with
:data:`EXIT_INVALID_CONFIG`. Ctrl-C / SIGINT and an external shutdown end the spin cleanly.
"""

from __future__ import annotations

from collections.abc import Callable

import rclpy
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.node import Node

from prfi_ros.planning.errors import PrfiError

#: Exit status when the start-up parameters are invalid.
EXIT_INVALID_CONFIG = 2


def run_node(
    name: str,
    make_node: Callable[[], Node],
    make_executor: Callable[[Node], Executor],
    args: list[str] | None = None,
) -> int:
    """Create the node, spin it until shut down, tear down; return the exit status."""
    rclpy.init(args=args)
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
    return code
