"""`assist bench --suite synth`: frames/s of the synthetic camera (world render + camera and
depth models, i.e. what `assist synth` does per frame, without disk writes) at 320x240 and
640x480, pinned to one CPU core so the figure is per core."""

from __future__ import annotations

import os
import statistics
import time
from typing import Any

from app.bench.stats import pct


def pin_one_core() -> str:
    try:
        cpu = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpu})
    except (AttributeError, OSError):
        return "not pinned (no sched_setaffinity here)"
    import cv2

    cv2.setNumThreads(1)
    return f"pinned to CPU {cpu}"


def bench_synth(frames: int) -> list[dict[str, Any]]:
    from devices.synthetic.camera import SyntheticCamera

    results = []
    for profile in ("d435", "zedmini"):
        for width, height in ((320, 240), (640, 480)):
            cam = SyntheticCamera(profile, seed=7, frames=frames + 5, width=width, height=height)
            with cam:
                for _ in range(3):  # warm-up: shadow map, caches
                    cam.read()
                times = []
                for _ in range(frames):
                    t0 = time.perf_counter()
                    cam.read()
                    times.append(time.perf_counter() - t0)
            med = statistics.median(times)
            results.append(
                {
                    "suite": "synth",
                    "profile": profile,
                    "width": width,
                    "height": height,
                    "frames": frames,
                    "ms_median": round(1000 * med, 2),
                    "ms_p90": round(1000 * pct(times, 90), 2),
                    "fps": round(1.0 / med, 2),
                    "fps_mean": round(len(times) / sum(times), 2),
                }
            )
    return results
