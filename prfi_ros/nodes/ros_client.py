"""A client node for talking to the node set over DDS, with every wait bounded (tests, demo)."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.node import Node

#: Longest single wait inside a call, s: how late a signal such as Ctrl-C may be handled.
SPIN_SLICE_S = 0.1


class RosClient:
    """A test-side rclpy node; every wait is bounded and raises TimeoutError when exceeded."""

    def __init__(self, name: str = "prfi_test_client") -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = Node(name, context=self.context)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def call(self, srv_type: Any, name: str, request: Any, timeout_s: float = 20.0) -> Any:
        """Call service ``name`` and return the response; TimeoutError if none in time."""
        client = self.node.create_client(srv_type, name)
        try:
            deadline = time.monotonic() + timeout_s
            while not client.wait_for_service(timeout_sec=0.1):
                self.executor.spin_once(timeout_sec=0.0)
                if time.monotonic() > deadline:
                    raise TimeoutError(f"service {name} not available within {timeout_s} s")
            future = client.call_async(request)
            # Short slices: a signal (Ctrl-C) is handled between them, not only when the
            # response arrives (rcl_wait is not interrupted by signals).
            while not future.done() and time.monotonic() < deadline:
                self.executor.spin_until_future_complete(
                    future, timeout_sec=min(SPIN_SLICE_S, max(0.0, deadline - time.monotonic()))
                )
            if not future.done():
                raise TimeoutError(f"service {name} gave no response within {timeout_s} s")
            return future.result()
        finally:
            self.node.destroy_client(client)

    def wait_for(self, predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
        """Spin until ``predicate()`` holds; TimeoutError naming ``what`` otherwise."""
        deadline = time.monotonic() + timeout_s
        while not predicate():
            if time.monotonic() > deadline:
                raise TimeoutError(f"{what} not seen within {timeout_s} s")
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        """Destroy the node and shut this client's context down."""
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
