"""The live loop's time: the wall (`Clock`), a hand-driven clock (`ManualClock`) and a simulated
one shared by threads (`SimClock`).

Every thread of the live loop reads the time from one clock and waits through it: for an event
(`wait`), a condition of a lock-guarded state (`wait_cond`), a thread's end (`join`) or a while
(`sleep`), and starts its helper threads with `spawn`. On the wall `Clock` these are the plain
`threading` waits. A test swaps in a `SimClock`, and the same threads then run in simulated
time: a fault scripted for second 1 of a walk happens at second 1 of the loop's own time however
busy the machine is, and the waits cost no wall time.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable, Iterator

Ready = Callable[[], bool]


class Clock:
    """The wall: `time.perf_counter` seconds, and `threading`'s own waits."""

    def now(self) -> float:
        return time.perf_counter()

    def wait(self, event: threading.Event, seconds: float | None) -> bool:
        """Wait up to `seconds` (None: for good) or until `event` is set; whether it is set."""
        return event.wait(seconds)

    def wait_cond(self, cv: threading.Condition, ready: Ready, seconds: float | None) -> bool:
        """With `cv` held: wait up to `seconds` until `ready()`, which must read the state that
        `cv`'s notifiers change without taking a lock; whether it is ready."""
        return cv.wait_for(ready, seconds)

    def sleep(self, seconds: float) -> None:
        time.sleep(max(0.0, seconds))

    def spawn(self, target: Callable[[], None], name: str) -> threading.Thread:
        """A started daemon thread running `target`, timed by this clock."""
        th = threading.Thread(target=target, name=name, daemon=True)
        th.start()
        return th

    def join(self, thread: threading.Thread, seconds: float | None) -> None:
        thread.join(seconds)

    @contextlib.contextmanager
    def member(self) -> Iterator[None]:
        """The calling thread is one of the clock's threads while inside (the wall: no-op)."""
        yield


class ManualClock(Clock):
    """A clock that moves only when told (`advance`), and whose waits pass at once: a stage's
    rules run on it in microseconds, the waits it asked for recorded in `waits`."""

    def __init__(self, t0: float = 1000.0) -> None:
        self.t = t0
        self.waits: list[float] = []

    def now(self) -> float:
        return self.t

    def advance(self, seconds: float) -> float:
        self.t += seconds
        return self.t

    def wait(self, event: threading.Event, seconds: float | None) -> bool:
        if not event.is_set() and seconds is not None:
            self.waits.append(seconds)
            self.t += seconds
        return event.is_set()

    def wait_cond(self, cv: threading.Condition, ready: Ready, seconds: float | None) -> bool:
        if not ready() and seconds is not None:
            self.waits.append(seconds)
            self.t += seconds
        return ready()

    def sleep(self, seconds: float) -> None:
        self.waits.append(seconds)
        self.t += max(0.0, seconds)


class SimClock(Clock):
    """Discrete-event time shared by the threads of one run.

    Its members are the threads it started (`spawn`) and those inside `member()`. Time stands
    still while any member works; when every member waits, and none of the waits is already
    satisfied, time jumps to the earliest deadline of any wait. A thread outside it (a timer, a
    device's own thread) may wait on it too, but never holds it back.

    A member blocked outside the clock (a plain `time.sleep`, a lock held by a thread that
    waits on the clock) would freeze time for good: after `stall_wall_s` of the wall without
    any progress it is counted in `stalls` and time goes on without it, so such a bug fails its
    test's `stalls == 0` instead of hanging the suite.
    """

    def __init__(self, t0: float = 1000.0, stall_wall_s: float = 20.0) -> None:
        self.t = t0
        self.stall_wall_s = stall_wall_s
        self.stalls = 0
        self._cv = threading.Condition(threading.Lock())
        self._members: dict[threading.Thread, int] = {}  # thread: how deep inside member()
        self._waits: dict[threading.Thread, tuple[float, Ready]] = {}
        self._stalled: set[threading.Thread] = set()
        self._progress_wall = time.monotonic()

    def now(self) -> float:
        return self.t

    def wait(self, event: threading.Event, seconds: float | None) -> bool:
        return self._block(event.is_set, seconds)

    def wait_cond(self, cv: threading.Condition, ready: Ready, seconds: float | None) -> bool:
        cv.release()
        try:
            return self._block(ready, seconds)
        finally:
            cv.acquire()

    def sleep(self, seconds: float) -> None:
        self._block(lambda: False, max(0.0, seconds))

    def spawn(self, target: Callable[[], None], name: str) -> threading.Thread:
        def body() -> None:
            try:
                target()
            finally:
                self._leave(th)

        th = threading.Thread(target=body, name=name, daemon=True)
        with self._cv:
            self._members[th] = 1  # a member from now: time waits for it to start
        th.start()
        return th

    def join(self, thread: threading.Thread, seconds: float | None) -> None:
        self._block(lambda: not thread.is_alive(), seconds)

    @contextlib.contextmanager
    def member(self) -> Iterator[None]:
        """The calling thread is a member while inside (nested: until the outermost exits)."""
        me = threading.current_thread()
        with self._cv:
            self._members[me] = self._members.get(me, 0) + 1
        try:
            yield
        finally:
            self._leave(me)

    def _leave(self, th: threading.Thread) -> None:
        with self._cv:
            self._members[th] -= 1
            if not self._members[th]:
                del self._members[th]
                self._stalled.discard(th)
            self._progress()

    def _progress(self) -> None:
        self._progress_wall = time.monotonic()
        self._cv.notify_all()

    def _block(self, ready: Ready, seconds: float | None) -> bool:
        me = threading.current_thread()
        with self._cv:
            deadline = float("inf") if seconds is None else self.t + max(0.0, seconds)
            self._waits[me] = (deadline, ready)
            self._stalled.discard(me)
            self._progress()
            try:
                while True:
                    if ready():
                        return True
                    if self.t >= deadline:
                        return False
                    self._advance()
                    if self.t < deadline and not ready():
                        # a notifier outside the clock (Event.set, a queue's put) is seen
                        # within this much of the wall
                        self._cv.wait(0.002)
            finally:
                del self._waits[me]
                self._progress()

    def _advance(self) -> None:
        """Move time to the earliest deadline if every member waits and no wait is ready."""
        running = [m for m in self._members if m not in self._waits and m not in self._stalled]
        if running:
            if time.monotonic() - self._progress_wall < self.stall_wall_s:
                return
            self.stalls += len(running)  # blocked outside the clock: go on without them
            self._stalled.update(running)
        if any(ready() for _, ready in self._waits.values()):
            return
        earliest = min(deadline for deadline, _ in self._waits.values())
        if earliest != float("inf") and earliest > self.t:
            self.t = earliest
            self._progress()
