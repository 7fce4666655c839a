"""The studio's render queue: `assist profile try` runs (and synthetic walks being made), one
at a time, in order.

A render is slow next to a web request (seconds on two cores), so the page asks for one and
polls it. One worker thread runs the jobs first come, first served: a second render asked for
while one runs waits its turn, never replaces it. Each job writes into its own folder under the
studio's work folder and keeps its state (queued, running, done, failed), its progress in frames
and, when done, the try's stats and cues.
"""

from __future__ import annotations

import itertools
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from feedback.profile import FeedbackProfile

JobState = Literal["queued", "running", "done", "failed"]
MAX_KEPT = 50  # finished jobs kept (and their folders); older ones are forgotten and removed


@dataclass
class Job:
    id: str
    walk: Path
    walk_name: str
    profile: FeedbackProfile | None  # None: the job makes the synthetic walk `synth`
    out: Path
    synth: tuple[str, int, int] | None = None  # camera profile, seed, frames
    state: JobState = "queued"
    done_frames: int = 0
    total_frames: int = 0
    error: str = ""
    stats: dict[str, Any] = field(default_factory=dict)
    cues: list[dict[str, Any]] = field(default_factory=list)
    notices: list[str] = field(default_factory=list)
    queued_at: float = field(default_factory=time.monotonic)
    seconds: float = 0.0

    def public(self, position: int) -> dict[str, Any]:
        """What the page is told about the job."""
        return {
            "id": self.id,
            "walk": self.walk_name,
            "kind": "render" if self.profile is not None else "synth",
            "profile": self.profile.name if self.profile is not None else "",
            "state": self.state,
            "position": position,
            "done_frames": self.done_frames,
            "total_frames": self.total_frames,
            "error": self.error,
            "stats": self.stats,
            "cues": self.cues,
            "notices": self.notices,
            "seconds": round(self.seconds, 2),
        }


Runner = Callable[[Job, Callable[[int, int], None]], None]


class RenderQueue:
    """FIFO of render jobs served by one worker thread; `runner(job, on_frame)` does the work
    and fills in the job's stats and cues, or raises an exception whose text becomes the job's
    one-line error."""

    def __init__(self, runner: Runner) -> None:
        self._runner = runner
        self._jobs: dict[str, Job] = {}
        self._order: list[str] = []
        self._lock = threading.Lock()
        self._todo: queue.Queue[str | None] = queue.Queue()
        self._ids = itertools.count(1)
        self._thread = threading.Thread(target=self._work, name="studio-render", daemon=True)
        self._thread.start()

    def submit(self, make: Callable[[str], Job]) -> Job:
        """Queue the job `make(id)` and return it."""
        with self._lock:
            job = make(f"r{next(self._ids)}")
            self._jobs[job.id] = job
            self._order.append(job.id)
            self._forget_old()
        self._todo.put(job.id)
        return job

    def get(self, job_id: str) -> Job | None:
        with self._lock:
            return self._jobs.get(job_id)

    def position(self, job: Job) -> int:
        """How many jobs run or wait before this one (0: it is running or finished)."""
        with self._lock:
            if job.state != "queued":
                return 0
            ahead = itertools.takewhile(lambda i: i != job.id, self._order)
            return sum(1 for i in ahead if self._jobs[i].state in ("queued", "running"))

    def close(self) -> None:
        self._todo.put(None)

    def _forget_old(self) -> None:
        import shutil

        finished = [i for i in self._order if self._jobs[i].state in ("done", "failed")]
        for old in finished[: max(0, len(finished) - MAX_KEPT)]:
            shutil.rmtree(self._jobs[old].out, ignore_errors=True)
            del self._jobs[old]
            self._order.remove(old)

    def _work(self) -> None:
        while True:
            job_id = self._todo.get()
            if job_id is None:
                return
            job = self.get(job_id)
            if job is None:
                continue
            job.state = "running"
            t0 = time.monotonic()

            def on_frame(k: int, n: int, job: Job = job) -> None:
                job.done_frames, job.total_frames = k, n

            try:
                self._runner(job, on_frame)
                job.state = "done"
            except (
                Exception
            ) as exc:  # any failure is the job's, told to the page; the queue goes on
                job.error = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
                job.state = "failed"
            job.seconds = time.monotonic() - t0
