"""A callback group that runs at most ``limit`` of its callbacks at once.

A plain reentrant group lets every waiting request occupy an executor thread, so a burst of
long requests can leave no thread for the map subscription. With a bounded group and an
executor of more than ``limit`` threads, the other callback groups always find a free thread;
requests beyond the limit wait in their DDS queue until a slot frees.
"""

from __future__ import annotations

import threading

from rclpy.callback_groups import CallbackGroup


class BoundedCallbackGroup(CallbackGroup):
    """Allow up to ``limit`` callbacks of this group to execute in parallel."""

    def __init__(self, limit: int) -> None:
        super().__init__()
        if limit < 1:
            raise ValueError(f"limit must be >= 1, got {limit}")
        self.limit = int(limit)
        self._active = 0
        self._lock = threading.Lock()

    @property
    def active(self) -> int:
        """Number of callbacks of this group executing now."""
        with self._lock:
            return self._active

    def can_execute(self, entity: object) -> bool:
        with self._lock:
            return self._active < self.limit

    def beginning_execution(self, entity: object) -> bool:
        with self._lock:
            if self._active < self.limit:
                self._active += 1
                return True
            return False

    def ending_execution(self, entity: object) -> None:
        with self._lock:
            self._active = max(0, self._active - 1)
