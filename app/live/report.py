"""What a live run tells: its events (stderr and `events.jsonl`), notices, counts, stage times,
and the summary that becomes `latency.json`.

Nothing here may stop the walk: a log file that cannot be written (a full disk) stops that
output only, said once as a notice, and guidance goes on.
"""

from __future__ import annotations

import collections
import contextlib
import errno
import json
import logging
import threading
from array import array
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from app.bench.stats import percentiles
from devices.clock import Clock
from feedback.scheduler import Cue

log = logging.getLogger("assist.run")

#: The faults `latency.json` counts (each 0 on a clean run).
FAULTS = (
    "corrupt_frames",
    "camera_errors",
    "camera_reopens",
    "model_errors",
    "model_reloads",
    "no_depth_frames",
    "feedback_errors",
    "audio_lost",
    "haptics_lost",
    "haptics_reopens",
    "camera_stuck",
    "model_stuck",
    "audio_underflows",
    "late_sounds",
)


class Stages:
    """Per-frame stage durations in ms, in compact arrays (memory stays flat)."""

    NAMES = (
        "queue_wait",
        "model",
        "handoff",
        "plan",
        "schedule_render",
        "glass_to_feedback",
        "depth_check",  # depth-only hazards of each new frame: capture to its cues
    )

    def __init__(self) -> None:
        self.ms: dict[str, array[float]] = {n: array("d") for n in self.NAMES}

    def add(self, name: str, seconds: float) -> None:
        self.ms[name].append(seconds * 1000.0)


@dataclass
class RunResult:
    out: Path  # the run folder
    cues: list[Cue]
    summary: dict[str, Any]
    notices: list[str] = field(default_factory=list)


class Report:
    """The run's log and figures, shared by every stage thread."""

    def __init__(self, clock: Clock) -> None:
        self.clock = clock
        self.t_start = clock.now()
        self.counts: collections.Counter[str] = collections.Counter()
        self.notices: list[str] = []
        self.stages = Stages()
        # glass-to-cue (ms) of each timed cue, by the path that made it: the depth-only check,
        # or "model" (the model's scene, and the few alerts and repeats, which are stamped with
        # its last frame)
        self.glass_to_cue_by_path: dict[str, array[float]] = {
            "depth_check": array("d"),
            "model": array("d"),
        }
        self.lost_delays: list[dict[str, Any]] = []
        self.cpu_s: dict[str, float] = {}  # CPU seconds per stage thread, and the process's
        self.failed_outputs: set[str] = set()  # output files an I/O error stopped
        self.audio_latency_ms: float | None = None  # the sound card's, when there was one
        self.lock = threading.Lock()
        self._events: IO[str] | None = None  # the events.jsonl file

    def cue_timed(self, ms: float, path: str) -> None:
        """A cue's glass-to-cue time; `path`: "depth_check" or "model", what made it."""
        self.glass_to_cue_by_path[path].append(ms)

    @property
    def glass_to_cue(self) -> array[float]:
        """Every timed cue's glass-to-cue (ms), whichever path made it."""
        every: array[float] = array("d")
        for ms in self.glass_to_cue_by_path.values():
            every.extend(ms)
        return every

    def open_events(self, f: IO[str]) -> None:
        self._events = f

    def close_events(self) -> None:
        with self.lock:
            events, self._events = self._events, None
        if events is not None:
            try:
                events.close()
            except OSError as exc:
                self.output_failed("events.jsonl", exc)

    def event(self, level: str, source: str, message: str) -> None:
        """Log and surface one problem (stderr for warnings and errors, events.jsonl always)."""
        self.counts[f"{source}_{level}"] += 1
        rec = {
            "wall_s": round(self.clock.now() - self.t_start, 3),
            "level": level,
            "source": source,
            "message": message,
        }
        failed: OSError | None = None
        with self.lock:
            if self._events is not None:
                try:
                    self._events.write(json.dumps(rec) + "\n")
                    self._events.flush()
                except OSError as exc:  # the log stops, never the walk
                    failed, events, self._events = exc, self._events, None
                    with contextlib.suppress(OSError):
                        events.close()
        if failed is not None:
            self.output_failed("events.jsonl", failed)
        getattr(log, "error" if level == "error" else "warning" if level == "warning" else "info")(
            "%s: %s", source, message
        )

    def notice(self, text: str) -> None:
        """Something the user should know about this run, said once."""
        if text not in self.notices:
            self.notices.append(text)
            self.event("info", "notice", text)

    def output_failed(self, name: str, exc: OSError) -> None:
        """An output file cannot be written: that output stops, said once (stderr, the
        summary's notices, events.jsonl while it works) and counted; guidance goes on."""
        if name in self.failed_outputs:
            return
        self.failed_outputs.add(name)
        self.counts["output_errors"] += 1
        why = "disk full" if exc.errno == errno.ENOSPC else (exc.strerror or str(exc))
        self.notice(f"recording stopped: {name}: {why}")

    def cpu_per_frame(self, frames: int, wall_s: float) -> dict[str, float | None]:
        """Where the CPU went, per processed frame: each stage thread's own time, and the
        segment stage with onnxruntime's pool threads (the process's CPU less the other
        stages; speech and haptics threads, small, count there too). On a machine whose cores
        the model fills, the other stages' share is what the throughput loses."""
        cpu = self.cpu_s
        if frames == 0 or "process" not in cpu:
            return {}
        own = {k: cpu.get(k, 0.0) for k in ("capture", "feedback", "outputs")}
        out: dict[str, float | None] = {k: round(1000 * v / frames, 2) for k, v in own.items()}
        out["segment"] = round(1000 * max(0.0, cpu["process"] - sum(own.values())) / frames, 2)
        out["total"] = round(1000 * cpu["process"] / frames, 2)
        out["cores_busy"] = round(cpu["process"] / wall_s, 2) if wall_s > 0 else None
        return out

    def summary(
        self,
        wall_s: float,
        session_s: float,
        fast: bool,
        cues: list[Cue],
        dropped: dict[str, int],
        audio: dict[str, Any],
    ) -> dict[str, Any]:
        """The run's figures: what `latency.json` holds."""
        c = self.counts
        processed = c["processed"]
        kinds = {k[4:]: v for k, v in sorted(c.items()) if k.startswith("cue_")}
        return {
            "frames_captured": c["captured"],
            "frames_processed": processed,
            "wall_s": round(wall_s, 3),
            "session_s": round(session_s, 3),
            "throughput_fps": round(processed / wall_s, 2) if wall_s > 0 else 0.0,
            "pacing": "fast (lossless, captured when the model takes the frame)"
            if fast
            else "real time (captured when the camera delivers; full queues drop the oldest)",
            "stages_ms": {n: percentiles(v) for n, v in self.stages.ms.items()},
            "glass_to_cue_ms": percentiles(self.glass_to_cue),
            "glass_to_cue_ms_by_path": {
                k: percentiles(v) for k, v in self.glass_to_cue_by_path.items()
            },
            "lost_cues": self.lost_delays,
            "undelivered_cues": c["undelivered_cues"],
            "cues": len(cues),
            "cues_by_kind": kinds,
            "dropped": dropped,
            "faults": {k: c[k] for k in FAULTS},
            "depth_only": {"checks": c["depth_checks"], "cues": c["depth_cues"]},
            # calls on the model's calm session, after a call that a new frame overlapped
            "model_calm_calls": c["model_calm_calls"],
            "rgb_only_frames": c["rgb_only_frames"],
            "cpu_ms_per_frame": self.cpu_per_frame(processed, wall_s),
            "audio": audio,
            "notices": self.notices,
        }


def format_summary(r: RunResult) -> str:
    """The run's summary in three or four lines, for the terminal."""
    s = r.summary
    m = s["stages_ms"]["model"]["p50"]
    g = s["glass_to_cue_ms"]
    kinds = ", ".join(f"{k} {v}" for k, v in s["cues_by_kind"].items()) or "none"
    faults = ", ".join(f"{k} {v}" for k, v in s["faults"].items() if v) or "none"
    lines = [
        f"{s['frames_processed']} frames in {s['wall_s']:.1f} s ({s['throughput_fps']:.1f} fps), "
        f"model {m} ms per frame (p50)",
        f"{s['cues']} cues ({kinds}); glass-to-cue p50 {g['p50']} ms, p95 {g['p95']} ms",
        f"faults: {faults}",
    ]
    d = s["depth_only"]
    if d["checks"]:
        lines.insert(
            2,
            f"depth-only checks: {d['checks']} frames, "
            f"{s['stages_ms']['depth_check']['p50']} ms after capture (p50), {d['cues']} cues",
        )
    return "\n".join(lines)
