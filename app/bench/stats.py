"""The statistics every benchmark and the live loop's latency.json report."""

from __future__ import annotations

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
