"""A live output the walk depends on, kept alive: lost is said once, back is said once.

The sound card can vanish mid-walk (unplugged headphones, a Bluetooth drop). `Reopener` turns
its health into what the walker is told: the first check that finds it failed reports
"<name> lost" (the caller renders that cue, then closes the device), later checks reopen it
with the one backoff (`devices.recovery.Backoff`) and, once it opens, report "<name> back".
Times come from the caller, so the rule is tested without waiting.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

from devices.recovery import Backoff
from feedback.scheduler import CueKind

MAX_LOGGED = 3  # failed reopen attempts written to the event log (the rest are counted)


class Reopenable(Protocol):
    error: str | None

    def healthy(self) -> bool: ...

    def open(self) -> None: ...


class Reopener:
    def __init__(self, name: str, event: Callable[[str, str, str], None]) -> None:
        self.name = name
        self.event = event  # (level, source, message) into events.jsonl
        self.down = False
        self.lost = 0  # times it was lost
        self.retry = Backoff()

    def check(self, device: Reopenable, now: float) -> tuple[CueKind, str] | None:
        """What to tell the walker about `device` at `now`, if anything: ("lost", "<name>
        lost") when it has just failed, ("info", "<name> back") when a reopen succeeded."""
        if not self.down:
            if device.healthy():
                return None
            self.down = True
            self.lost += 1
            self.event("error", self.name, str(device.error))
            self.retry.reset()
            self.retry.failed(now)
            return ("lost", f"{self.name} lost")
        if not self.retry.due(now):
            return None
        try:
            device.open()
        except Exception as exc:  # still gone: try again after the next wait
            self.retry.failed(now)
            if self.retry.failures <= MAX_LOGGED + 1:
                self.event("error", self.name, f"reopen failed ({exc})")
            return None
        self.down = False
        self.event("info", self.name, f"{self.name} device back")
        return ("info", f"{self.name} back")
