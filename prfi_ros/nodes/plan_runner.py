"""Run plans off the executor with at most ``slots`` at once and a bounded wait for each.

The library checks its time budget between stages, so one long stage can overrun it. A
caller of :meth:`PlanRunner.run` never waits longer than ``wait_s``: a plan still running
then is abandoned (it finishes on its daemon thread, still holding its slot, and its result
is dropped) and :class:`PlanAbandoned` is raised. A plan that has not started by then (all
slots busy) is cancelled. Daemon threads do not delay the node's shutdown.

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


class PlanRunner:
    """At most ``slots`` plans run at once, each on its own daemon thread."""

    def __init__(self, slots: int) -> None:
        if slots < 1:
            raise ValueError(f"slots must be >= 1, got {slots}")
        self._slots = threading.BoundedSemaphore(slots)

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

        threading.Thread(target=work, name="plan", daemon=True).start()
        try:
            return future.result(timeout=max(0.0, wait_s))
        except FutureTimeout:
            if future.cancel():
                raise PlanAbandoned(wait_s, started=False) from None
            if future.done():  # finished just now
                return future.result()
            raise PlanAbandoned(wait_s, started=True) from None
