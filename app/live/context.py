"""What every stage thread of one run shares: its limits, clock, report, watchdog state,
supervisor, stop event and pacing."""

from __future__ import annotations

import threading
from dataclasses import dataclass

from app.live.config import LiveConfig
from app.live.report import Report
from app.live.supervisor import Supervisor
from app.live.watchdog import Watchdog
from devices.clock import Clock


@dataclass(frozen=True)
class StageContext:
    config: LiveConfig
    clock: Clock
    report: Report
    watch: Watchdog  # when the camera and the model last delivered, and why either is down
    supervisor: Supervisor
    stop: threading.Event
    fast: bool  # --fast replay: lossless, paced by the pipeline instead of the camera


class Stage:
    """A stage thread's body: the shared parts, by name."""

    def __init__(self, ctx: StageContext) -> None:
        self.config = ctx.config
        self.clock = ctx.clock
        self.report = ctx.report
        self.watch = ctx.watch
        self.sup = ctx.supervisor
        self.stop = ctx.stop
        self.fast = ctx.fast
