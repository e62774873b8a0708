"""Run plans off the executor with at most ``slots`` at once and a bounded wait for each.

The library checks its time budget between stages, so one long stage can overrun it. A
caller of :meth:`PlanRunner.run` never waits longer than ``wait_s``: a plan still running
then is abandoned (it finishes on its daemon thread, still holding its slot, and its result
is dropped) and :class:`PlanAbandoned` is raised. A plan that has not started by then (all
slots busy) is cancelled. Daemon threads do not delay the node's shutdown, and
:meth:`PlanRunner.close` (called when the node shuts down) makes every waiting caller
return at once with :class:`RunnerClosed`: rclpy's executor threads are joined at exit, so
a caller still waiting for a long plan would keep the process alive.

>>> runner = PlanRunner(slots=1)
>>> runner.run(lambda: 6 * 7, wait_s=5.0)
42
>>> import time
>>> try:
...     runner.run(lambda: time.sleep(0.5), wait_s=0.05)
... except PlanAbandoned as exc:
...     print(exc.started)
True
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from concurrent.futures import TimeoutError as FutureTimeout
from typing import TypeVar

T = TypeVar("T")


class PlanAbandoned(TimeoutError):
    """No result within the wait; ``started`` says whether the plan got a slot at all."""

    def __init__(self, wait_s: float, started: bool) -> None:
        what = "still running" if started else "not started (every planning slot busy)"
        super().__init__(f"no result within {wait_s:.3g} s: {what}")
        self.wait_s = wait_s
        self.started = started


class RunnerClosed(RuntimeError):
    """The runner was closed (the node is shutting down) while a caller waited."""


#: Longest single wait of a caller, s: how late it notices :meth:`PlanRunner.close`.
WAIT_SLICE_S = 0.1


class PlanRunner:
    """At most ``slots`` plans run at once, each on its own daemon thread."""

    def __init__(self, slots: int) -> None:
        if slots < 1:
            raise ValueError(f"slots must be >= 1, got {slots}")
        self._slots = threading.BoundedSemaphore(slots)
        self._closed = threading.Event()

    def close(self) -> None:
        """Make every waiting and future caller return with RunnerClosed."""
        self._closed.set()

    def run(self, plan: Callable[[], T], wait_s: float) -> T:
        """Return ``plan()``'s result; PlanAbandoned if there is none within ``wait_s`` (s)."""
        future: Future[T] = Future()

        def work() -> None:
            with self._slots:
                if not future.set_running_or_notify_cancel():
                    return
                try:
                    future.set_result(plan())
                except BaseException as exc:
                    future.set_exception(exc)

        if self._closed.is_set():
            raise RunnerClosed("the planner is shutting down")
        threading.Thread(target=work, name="plan", daemon=True).start()
        deadline = time.monotonic() + max(0.0, wait_s)
        while True:
            remaining = deadline - time.monotonic()
            try:
                return future.result(timeout=max(0.0, min(remaining, WAIT_SLICE_S)))
            except FutureTimeout:
                if self._closed.is_set():
                    future.cancel()
                    raise RunnerClosed("the planner is shutting down") from None
                if remaining > WAIT_SLICE_S:
                    continue
            if future.cancel():
                raise PlanAbandoned(wait_s, started=False) from None
            if future.done():  # finished just now
                return future.result()
            raise PlanAbandoned(wait_s, started=True) from None
