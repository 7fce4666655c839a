"""Thread pinning for the stereo live loop (`app/live/cpus.py`) on this machine's own cores."""

from __future__ import annotations

import os
import threading
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from app.live import cpus
from app.live.cpus import WORKER_NAME, CpuPlan, cannot_pin, pin_threads

needs_cores = pytest.mark.skipif(cannot_pin() is not None, reason=str(cannot_pin()))


def cpu_ticks(tid: int) -> int:
    """The thread's user + system CPU time, in clock ticks (/proc)."""
    stat = Path(f"/proc/self/task/{tid}/stat").read_text()
    fields = stat[stat.rindex(")") + 2 :].split()
    return int(fields[11]) + int(fields[12])


@needs_cores
def test_opencvs_workers_are_found_and_kept_off_the_capture_core() -> None:
    allowed = os.sched_getaffinity(0)
    plan = pin_threads()
    assert isinstance(plan, CpuPlan), plan
    try:
        assert plan.capture_cpu == min(allowed)
        assert plan.worker_cpus == allowed - {plan.capture_cpu}
        assert len(plan.workers) == cv2.getNumThreads() - 1
        for tid in plan.workers:
            assert Path(f"/proc/self/task/{tid}/comm").read_text().strip() == WORKER_NAME
            assert os.sched_getaffinity(tid) == plan.worker_cpus
        # they are OpenCV's own: a large OpenCV call runs partly on them
        before = sum(cpu_ticks(t) for t in plan.workers)
        big = np.random.default_rng(0).integers(0, 255, (2000, 2000), np.uint8)
        for _ in range(20):
            cv2.GaussianBlur(big, (0, 0), 6.0)
        assert sum(cpu_ticks(t) for t in plan.workers) > before
        seen: list[set[int]] = []

        def capture() -> None:
            plan.pin_capture()
            seen.append(os.sched_getaffinity(0))

        t = threading.Thread(target=capture)
        t.start()
        t.join()
        assert seen == [{plan.capture_cpu}]
        assert "capture thread on CPU" in plan.describe()
    finally:
        plan.release()
    assert all(os.sched_getaffinity(t) == allowed for t in plan.workers)


def test_nothing_is_pinned_on_one_core(monkeypatch: pytest.MonkeyPatch) -> None:
    if not hasattr(os, "sched_setaffinity"):
        pytest.skip("no thread affinity on this system")
    monkeypatch.setattr(cpus.os, "sched_getaffinity", lambda pid: {0})
    plan = pin_threads()
    assert plan in (
        "threads not pinned (one CPU)",
        "threads not pinned (no thread affinity on this system)",
    )


def test_a_thread_that_cannot_be_named_pins_nothing_and_says_why(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    if cannot_pin() is not None:
        pytest.skip(str(cannot_pin()))
    write = Path.write_text

    def refuse(self: Path, text: str, **kwargs: Any) -> int:
        if str(self).endswith("/comm"):
            raise PermissionError(13, "Permission denied", str(self))
        return write(self, text, **kwargs)

    monkeypatch.setattr(Path, "write_text", refuse)
    said = pin_threads()
    assert said == "threads not pinned ([Errno 13] Permission denied: '/proc/thread-self/comm')"


def test_nothing_is_pinned_when_opencv_runs_on_one_thread(monkeypatch: pytest.MonkeyPatch) -> None:
    if cannot_pin() is not None:
        pytest.skip(str(cannot_pin()))
    monkeypatch.setattr(cpus.cv2, "getNumThreads", lambda: 1)
    assert pin_threads() == "threads not pinned (OpenCV runs on one thread)"
