"""Where the live loop's threads run: the capture thread on one core, OpenCV's workers on the rest.

OpenCV splits each large call (a stereo backend's rectification and matching, a resize) between
the calling thread and its pool of worker threads, which sleep between calls. On the 2-core
virtual machine assist is developed on, a call made after its thread had idled for 20 ms or more
(as the capture thread does between frames; 10 ms did no harm) took as long as on one thread:
the worker did not run beside the caller. With the capture thread, which makes the frames'
depth, pinned to one core and OpenCV's workers to the others, such calls take their
back-to-back time again; docs/cameras.md gives the figures. The live loop pins only for a
camera that matches stereo on the CPU (`Camera.cpu_stereo`), where it was measured to help.
The model's own threads (onnxruntime) are left to the scheduler: pinning them as well gained
nothing.

Linux only (`os.sched_setaffinity`, `/proc`); elsewhere, with one core, or with OpenCV set to
one thread, nothing is pinned and `pin_threads` says why.
"""

from __future__ import annotations

import contextlib
import os
import threading
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

#: The name OpenCV's worker threads are started under (a Linux thread inherits its creator's).
WORKER_NAME = "assist-opencv"


@dataclass(frozen=True)
class CpuPlan:
    """The capture thread's core, OpenCV's workers' cores and those workers' thread ids."""

    capture_cpu: int
    worker_cpus: frozenset[int]
    workers: tuple[int, ...]  # native thread ids
    allowed: frozenset[int]  # the process's cores before pinning

    def pin_capture(self) -> None:
        """Keep the calling thread (the capture stage's) on `capture_cpu`."""
        os.sched_setaffinity(0, {self.capture_cpu})

    def release(self) -> None:
        """Let OpenCV's workers run on every core of the process again."""
        for tid in self.workers:
            with contextlib.suppress(OSError):  # a worker OpenCV has ended since
                os.sched_setaffinity(tid, self.allowed)

    def describe(self) -> str:
        cpus = ", ".join(str(c) for c in sorted(self.worker_cpus))
        n = len(self.workers)
        return (
            f"capture thread on CPU {self.capture_cpu}, OpenCV's {n} worker "
            f"thread{'s' if n != 1 else ''} on CPU {cpus}"
        )


def _threads() -> set[int]:
    return {int(t) for t in os.listdir("/proc/self/task")}


def _name(tid: int) -> str:
    try:
        return Path(f"/proc/self/task/{tid}/comm").read_text().strip()
    except OSError:  # the thread has ended
        return ""


def _restart_opencv_workers() -> tuple[int, ...]:
    """Start OpenCV's pool afresh from a thread named `WORKER_NAME`; its workers' ids.

    OpenCV ends its workers when its thread count changes and starts new ones at the next large
    call; those inherit the name of the thread that made that call, so they are the new threads
    with that name, whatever else starts meanwhile. Raises OSError where the thread cannot be
    named (the pool is then left as it was)."""
    found: list[int] = []
    failed: list[OSError] = []

    def start() -> None:
        try:
            Path("/proc/thread-self/comm").write_text(WORKER_NAME)
        except OSError as exc:
            failed.append(exc)
            return
        before = _threads()
        n = cv2.getNumThreads()
        cv2.setNumThreads(1)
        cv2.setNumThreads(n)
        cv2.GaussianBlur(np.zeros((512, 512), np.uint8), (0, 0), 2.0)  # large enough to split
        found.extend(t for t in sorted(_threads() - before) if _name(t) == WORKER_NAME)

    t = threading.Thread(target=start, name="assist-cpus")
    t.start()
    t.join()
    if failed:
        raise failed[0]
    return tuple(found)


def cannot_pin() -> str | None:
    """Why `pin_threads` would pin nothing here, or None if it can pin."""
    if not hasattr(os, "sched_setaffinity") or not Path("/proc/thread-self/comm").exists():
        return "threads not pinned (no thread affinity on this system)"
    if len(os.sched_getaffinity(0)) < 2:
        return "threads not pinned (one CPU)"
    if cv2.getNumThreads() < 2:
        return "threads not pinned (OpenCV runs on one thread)"
    return None


def pin_threads() -> CpuPlan | str:
    """Pin OpenCV's workers to all of the process's cores but the first, which the capture
    thread takes (`CpuPlan.pin_capture`); the plan, or why nothing was pinned.

    Call it while no other thread is inside OpenCV: it restarts OpenCV's thread pool."""
    why = cannot_pin()
    if why is not None:
        return why
    allowed = frozenset(os.sched_getaffinity(0))
    try:
        workers = _restart_opencv_workers()
    except OSError as exc:
        return f"threads not pinned ({exc})"
    if not workers:
        return "threads not pinned (OpenCV started no worker threads)"
    capture = min(allowed)
    plan = CpuPlan(capture, allowed - {capture}, workers, allowed)
    for tid in workers:
        try:
            os.sched_setaffinity(tid, plan.worker_cpus)
        except OSError as exc:
            plan.release()
            return f"threads not pinned ({exc})"
    return plan
