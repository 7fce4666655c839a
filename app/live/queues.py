"""The loop's hand-offs: a bounded queue that never blocks its producer, and the job it carries."""

from __future__ import annotations

import collections
import threading
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from devices.clock import Clock
from devices.frame import Frame

T = TypeVar("T")


class DropQueue(Generic[T]):
    """A bounded FIFO whose `put` never blocks: when full it drops the oldest item (counted).

    `put_wait` instead waits for room (lossless; for `--fast` replay, which has no glass). Waits
    go through `clock` (the loop's), so on a simulated clock they cost no wall time.
    """

    def __init__(self, maxsize: int, clock: Clock | None = None) -> None:
        self.maxsize = maxsize
        self.clock = clock or Clock()
        self._items: collections.deque[T] = collections.deque()
        self._cv = threading.Condition()
        self._woken = 0  # wake() calls, so a waiting get sees one
        self.dropped = 0

    def put(self, item: T) -> None:
        with self._cv:
            if len(self._items) >= self.maxsize:
                self._items.popleft()
                self.dropped += 1
            self._items.append(item)
            self._cv.notify_all()

    def wake(self) -> None:
        """Wake a waiting `get` now (it returns None if there is still nothing)."""
        with self._cv:
            self._woken += 1
            self._cv.notify_all()

    def put_wait(self, item: T, stop: threading.Event) -> bool:
        with self._cv:
            while len(self._items) >= self.maxsize:
                if stop.is_set():
                    return False
                self.clock.wait_cond(
                    self._cv, lambda: len(self._items) < self.maxsize or stop.is_set(), 0.05
                )
            self._items.append(item)
            self._cv.notify_all()
            return True

    def get(self, timeout_s: float) -> T | None:
        with self._cv:
            if not self._items and timeout_s > 0:
                woken = self._woken
                self.clock.wait_cond(
                    self._cv, lambda: bool(self._items) or self._woken != woken, timeout_s
                )
            if not self._items:
                return None
            item = self._items.popleft()
            self._cv.notify_all()
            return item

    def __len__(self) -> int:
        return len(self._items)


@dataclass
class Job:
    """A frame on its way through the loop, with its wall-clock stamps (perf_counter s)."""

    frame: Frame | None  # None: the end of a finite source
    t_s: float = 0.0  # session time: walk time for --fast replay, else wall time since start
    cap: float | None = None
    seg0: float = 0.0
    seg1: float = 0.0
    seg: Any = None
    error: str | None = None
