"""Stage threads, and the rule for a call that never returns.

A camera SDK can hang inside `read()` past its own timeouts, an accelerator can hang a model
call. The capture and segment stages run each such call inside `watched(...)`; the feedback
thread's tick asks `unstick(...)` whether the current call has blocked too long: a camera
read() for `read_stuck_s`, an open() for `open_stuck_s`, a model call for `model_stuck_s` and
`model_stuck_median_times` its recent median, a model load and warm-up for `load_stuck_s`. Such
a thread is abandoned (its generation is over: whatever it does when it returns is dropped) and
a new thread of the next generation takes the stage over, opening the camera (loading the
model) again. At most `max_abandoned` abandoned calls of a stage may still be blocked: a device
that hangs every call must not cost a thread every few seconds of a long walk. When one returns,
recovery goes on, the current call timed afresh from then.
"""

from __future__ import annotations

import contextlib
import statistics
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

from app.live.config import LiveConfig
from app.live.report import Report
from devices.clock import Clock


@dataclass(frozen=True)
class Call:
    """The call a stage's current thread is in, since when, and on which device."""

    gen: int
    since: float
    name: str  # "read()", "open()", "segment()", "load"
    device: Any = None


@dataclass(frozen=True)
class Abandoned:
    """What `unstick` did: the call it gave up on, and why the stage is down."""

    call: Call
    why: str


class Supervisor:
    """The stage threads (`start`), their current calls (`watched`) and the stuck rule
    (`unstick`). A stage's body takes its generation and returns when it is no longer
    `current`."""

    def __init__(
        self, config: LiveConfig, clock: Clock, report: Report, stop: threading.Event
    ) -> None:
        self.config = config
        self.clock = clock
        self.report = report
        self.stop = stop
        self.gen: dict[str, int] = {}
        self.threads: dict[str, list[threading.Thread]] = {}
        self.calls: dict[str, Call | None] = {}
        self._bodies: dict[str, tuple[Callable[[int], None], str, str]] = {}
        self._held: set[str] = set()  # stages at max_abandoned blocked calls (logged)
        self._resumed_at: dict[str, float] = {}  # when a held stage's recovery went on

    def add(self, stage: str, body: Callable[[int], None], thread: str, then: str) -> None:
        """A stage ("camera", "model") run by `body(gen)` in a thread named `thread`; `then` is
        what an abandoned call leads to ("reopening", "reloading")."""
        self.gen[stage] = 0
        self.threads[stage] = []
        self.calls[stage] = None
        self._bodies[stage] = (body, thread, then)

    def current(self, stage: str, gen: int) -> bool:
        """Whether generation `gen` still runs `stage` (else it was abandoned)."""
        return gen == self.gen[stage]

    def call(self, stage: str) -> str | None:
        """The call `stage` is in now, if any."""
        running = self.calls[stage]
        return running.name if running is not None else None

    @contextlib.contextmanager
    def watched(self, stage: str, gen: int, call: str, device: Any = None) -> Iterator[None]:
        """The body is `stage`'s call `call`: `unstick` may abandon it."""
        self.calls[stage] = Call(gen, self.clock.now(), call, device)
        try:
            yield
        finally:
            if self.current(stage, gen):
                self.calls[stage] = None

    def unstick(self, stage: str, now: float, model_s: Any = ()) -> Abandoned | None:
        """Abandon `stage`'s current call if it has blocked too long (`model_s`: the model's
        recent call times, for the median rule) and start the stage's next generation."""
        running = self.calls[stage]
        if running is None or self.stop.is_set() or not self.current(stage, running.gen):
            return None
        cfg = self.config
        # a call that was held (max_abandoned blocked) is timed from when recovery resumed: the
        # device that released the old calls most likely releases this one in the same moment
        since = max(running.since, self._resumed_at.get(stage, float("-inf")))
        blocked_s = now - since
        if blocked_s < cfg.stuck_s(running.name):
            return None
        if running.name == "segment()" and blocked_s < cfg.model_stuck_median_times * (
            statistics.median(model_s or [0.0])
        ):
            return None  # a slow model, not a stuck one
        if not self._may_abandon(stage, now):
            return None
        self.gen[stage] += 1
        self.calls[stage] = None
        why = f"{running.name} blocked for {blocked_s:.1f} s"
        self.report.counts[f"{stage}_stuck"] += 1
        self.report.event("error", stage, f"{why}; abandoning it, {self._bodies[stage][2]}")
        self.start(stage)
        return Abandoned(running, why)

    def _may_abandon(self, stage: str, now: float) -> bool:
        threads = self.threads[stage]
        blocked = sum(th.is_alive() for th in threads[:-1])  # the last one is the current one
        if blocked < self.config.max_abandoned:
            if stage in self._held:
                self._held.discard(stage)
                self._resumed_at[stage] = now
                return False
            return True
        if stage not in self._held:
            self._held.add(stage)
            self.report.event(
                "error",
                stage,
                f"{blocked} abandoned calls are still blocked; no more recovery attempts "
                "until one returns (restart assist if this persists)",
            )
        return False

    def start(self, stage: str) -> None:
        """A thread of the stage's current generation."""
        body, name, _ = self._bodies[stage]
        gen = self.gen[stage]
        th = self.clock.spawn(self.guard(lambda: body(gen), name), name)
        self.threads[stage].append(th)

    def join(self, timeout_s: float = 10.0) -> None:
        """Wait for each stage's current thread; an abandoned one may stay blocked, so it gets
        only a moment."""
        for threads in self.threads.values():
            for th in threads:
                self.clock.join(th, timeout_s if th is threads[-1] else 0.1)

    def guard(self, fn: Callable[[], None], name: str) -> Callable[[], None]:
        """A thread body that logs an unexpected exception and stops the run cleanly; its CPU
        time is added to `report.cpu_s[name]`."""
        report = self.report

        def body() -> None:
            t0 = time.thread_time()
            try:
                fn()
            except Exception as exc:
                report.event("error", name, f"stopped: {type(exc).__name__}: {exc}")
                self.stop.set()
            finally:
                with report.lock:
                    report.cpu_s[name] = report.cpu_s.get(name, 0.0) + time.thread_time() - t0

        return body
