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
        self._action_clients: dict[str, Any] = {}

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

    def send_goal(
        self,
        action_type: Any,
        name: str,
        goal: Any,
        timeout_s: float = 20.0,
        on_feedback: Callable[[Any], None] | None = None,
    ) -> GoalCall:
        """Send ``goal`` to action ``name``; the accepted goal's :class:`GoalCall`.

        TimeoutError if the server is not there or does not answer within ``timeout_s``;
        RuntimeError if it rejects the goal. Feedback is collected in ``GoalCall.feedback``.
        """
        from rclpy.action import ActionClient

        if name not in self._action_clients:
            self._action_clients[name] = ActionClient(self.node, action_type, name)
        client = self._action_clients[name]
        deadline = time.monotonic() + timeout_s
        while not client.wait_for_server(timeout_sec=0.1):
            self.executor.spin_once(timeout_sec=0.0)
            if time.monotonic() > deadline:
                raise TimeoutError(f"action {name} not available within {timeout_s} s")
        call = GoalCall(self)
        future = client.send_goal_async(goal, feedback_callback=call._on_feedback)
        call.on_feedback = on_feedback
        self._spin_until(future, deadline, f"action {name} did not answer the goal")
        handle = future.result()
        if not handle.accepted:
            raise RuntimeError(f"action {name} rejected the goal")
        call.handle = handle
        call.result_future = handle.get_result_async()
        return call

    def _spin_until(self, future: Any, deadline: float, what: str) -> None:
        while not future.done() and time.monotonic() < deadline:
            self.executor.spin_until_future_complete(
                future, timeout_sec=min(SPIN_SLICE_S, max(0.0, deadline - time.monotonic()))
            )
        if not future.done():
            raise TimeoutError(what)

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


class GoalCall:
    """An accepted action goal: its feedback so far, its result, its cancel (bounded waits)."""

    def __init__(self, client: RosClient) -> None:
        self.client = client
        self.feedback: list[Any] = []
        self.on_feedback: Callable[[Any], None] | None = None
        self.handle: Any = None
        self.result_future: Any = None

    def _on_feedback(self, message: Any) -> None:
        self.feedback.append(message.feedback)
        if self.on_feedback is not None:
            self.on_feedback(message.feedback)

    def wait_feedback(self, predicate: Callable[[Any], bool], timeout_s: float, what: str) -> Any:
        """Spin until a feedback message satisfies ``predicate``; that message."""
        seen: list[Any] = []

        def found() -> bool:
            seen[:] = [f for f in self.feedback if predicate(f)]
            return bool(seen) or self.done()

        self.client.wait_for(found, timeout_s, what)
        if not seen:
            raise AssertionError(f"{what}: the goal ended first ({self.result()})")
        return seen[0]

    def done(self) -> bool:
        """Whether the result has arrived."""
        return bool(self.result_future is not None and self.result_future.done())

    def result(self, timeout_s: float = 30.0) -> tuple[int, Any]:
        """``(GoalStatus status, result message)``; TimeoutError if it does not come."""
        deadline = time.monotonic() + timeout_s
        self.client._spin_until(self.result_future, deadline, "no action result in time")
        response = self.result_future.result()
        return int(response.status), response.result

    def cancel(self, timeout_s: float = 10.0) -> Any:
        """Ask the server to cancel; its CancelGoal response."""
        future = self.handle.cancel_goal_async()
        self.client._spin_until(future, time.monotonic() + timeout_s, "no cancel answer in time")
        return future.result()
