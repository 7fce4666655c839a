"""The statistics every benchmark and the live loop's latency.json report."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


def pct(values: Any, q: float) -> float:
    """The q-th percentile (0-100, linear interpolation) of a non-empty sequence."""
    return float(np.percentile(np.asarray(values, np.float64), q))


def percentiles(values: Any) -> dict[str, float | int | None]:
    """n, p50, p90, p95, p99 and max (rounded to 0.01; None for no values)."""
    v = np.asarray(values, np.float64)
    if v.size == 0:
        return {"n": 0, "p50": None, "p90": None, "p95": None, "p99": None, "max": None}
    q = np.percentile(v, [50, 90, 95, 99])
    return {
        "n": int(v.size),
        "p50": round(float(q[0]), 2),
        "p90": round(float(q[1]), 2),
        "p95": round(float(q[2]), 2),
        "p99": round(float(q[3]), 2),
        "max": round(float(v.max()), 2),
    }


class StolenTime:
    """The share of this machine's CPU time that its host took for other guests (the `steal`
    column of Linux's /proc/stat) between `start()` and `share()`: on a shared virtual machine a
    timing taken while the host steals much of the time is not this machine's speed, so the
    benchmarks that time something say how much was stolen meanwhile. None where /proc/stat has
    no steal column (not Linux, not a virtual machine's kernel)."""

    def __init__(self, stat: Path = Path("/proc/stat")) -> None:
        self.stat = stat
        self._start: tuple[int, int] | None = None

    def _read(self) -> tuple[int, int] | None:
        """(steal, total) jiffies over all CPUs, or None."""
        try:
            fields = self.stat.read_text().split("\n", 1)[0].split()
        except OSError:
            return None
        if len(fields) < 9 or fields[0] != "cpu":
            return None
        ticks = [int(x) for x in fields[1:9]]  # user nice system idle iowait irq softirq steal
        return ticks[7], sum(ticks)

    def start(self) -> StolenTime:
        self._start = self._read()
        return self

    def share(self) -> float | None:
        """Stolen share (0-1) of the CPU time since `start()`, or None."""
        end = self._read()
        if self._start is None or end is None or end[1] <= self._start[1]:
            return None
        return (end[0] - self._start[0]) / (end[1] - self._start[1])
