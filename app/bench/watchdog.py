"""`assist bench --suite watchdog`: is the live loop's watchdog true, and how fast is it?

One real-time `LiveLoop` run on a walk (the bundled sample unless --walk), replayed in a loop
at its own frame rate with the real model (onnxruntime, as `assist run`):
- a clean phase of `--seconds` (default 120) with no fault: every `lost` cue in it is a false
  alarm (the issue's check is 600 s while the test suite runs beside it);
- then `--reps` rounds of two injected faults, 6 s apart so each recovers first:
  a **camera stall** (the camera holds a frame it has captured for 1.5 s, as a USB camera that
  stops delivering does; the stall starts when that frame was due) and a **hung model** (one
  model call takes 2.5 s longer, from the moment it starts). For each, the delay from the fault
  to its first `lost` cue, and whether that cue names the right cause ("camera lost ..." or
  "vision stopped ..."). A lost cue outside a fault's window (its start to 3 s after its end)
  counts as a false alarm too.
Targets: a camera stall announced within 500 ms, a hung model within 1.5 s, no false alarm.
"""

from __future__ import annotations

import json
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from app.live import LiveLoop, RunOptions
from assist.runtime import Segmenter
from devices.camera import Camera
from devices.frame import Frame, Intrinsics
from devices.replay import ReplayCamera, open_recording
from feedback.profile import load_feedback_profile

STALL_S = 1.5
HANG_S = 2.5
SPACING_S = 6.0
RECOVERY_S = 3.0  # after a fault ends, its lost / back cues may still come


@dataclass
class Fault:
    kind: str  # "camera" or "model"
    at_s: float  # when to inject, seconds after the loop started
    started: float | None = None  # perf_counter when it took effect


def _inject(faults: list[Fault], t0: float, hold_s: float) -> None:
    """The first fault that is due and not yet injected takes effect now: block for hold_s."""
    now = time.perf_counter()
    for f in faults:
        if f.started is None and now - t0 >= f.at_s:
            f.started = now
            time.sleep(hold_s)
            return


class StallingCamera(Camera):
    """A replay camera that, at each scheduled time, holds its next frame for `STALL_S`."""

    name = "replay"

    def __init__(self, inner: ReplayCamera, faults: list[Fault], t0: list[float]) -> None:
        self.inner, self.faults, self.t0 = inner, faults, t0

    def open(self) -> None:
        self.inner.open()

    @property
    def intrinsics(self) -> Intrinsics:
        return self.inner.intrinsics

    def read(self) -> Frame:
        frame = self.inner.read()  # paced: returns when the frame is due
        _inject(self.faults, self.t0[0], STALL_S)
        return frame

    def close(self) -> None:
        self.inner.close()

    @property
    def problems(self) -> list[str]:
        return self.inner.problems


class HangingSegmenter:
    """The real model, whose call at each scheduled time first hangs for `HANG_S`."""

    def __init__(self, inner: Segmenter, faults: list[Fault], t0: list[float]) -> None:
        self.inner, self.faults, self.t0 = inner, faults, t0

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def segment(self, frame: Frame) -> Any:
        _inject(self.faults, self.t0[0], HANG_S)
        return self.inner.segment(frame)


def run(
    model: Path, walk: Path, seconds: float, reps: int, profile: str = "default"
) -> dict[str, Any]:
    meta = open_recording(walk).meta
    faults = [
        Fault(kind, seconds + SPACING_S * (2 * r + j + 1))
        for r in range(reps)
        for j, kind in enumerate(("camera", "model"))
    ]
    total_s = seconds + SPACING_S * (2 * reps + 1)
    cam_faults = [f for f in faults if f.kind == "camera"]
    model_faults = [f for f in faults if f.kind == "model"]
    t0 = [time.perf_counter()]
    with tempfile.TemporaryDirectory(prefix="assist-bench-") as tmp:
        opts = RunOptions(
            out=Path(tmp),
            profile=load_feedback_profile(profile),
            video=True,  # as `assist run` by default
            live_audio=False,
            fps=meta.fps,
            progress=False,
        )
        loop = LiveLoop(
            lambda: StallingCamera(
                ReplayCamera(walk, realtime=True, loop=True, labels=False), cam_faults, t0
            ),
            lambda: HangingSegmenter(Segmenter(model, spin="run"), model_faults, t0),
            opts,
        )
        t0[0] = loop.t_start
        timer = threading.Timer(total_s, loop.stop)
        timer.start()
        try:
            res = loop.run()
        finally:
            timer.cancel()
        cues = [json.loads(line) for line in (Path(tmp) / "cues.jsonl").read_text().splitlines()]
    rows, false = _score(faults, [c for c in cues if c["kind"] == "lost"], loop.t_start)

    def delays(kind: str) -> list[float]:
        return [r["delay_ms"] for r in rows if r["kind"] == kind and r.get("announced")]

    out: dict[str, Any] = {
        "walk": str(walk),
        "model": str(model),
        "clean_s": seconds,
        "run_s": round(res.summary["wall_s"], 1),
        "model_ms_p50": res.summary["stages_ms"]["model"]["p50"],
        "model_ms_p95": res.summary["stages_ms"]["model"]["p95"],
        "cues": len(cues),
        "false_alarms": len(false),
        "false_alarm_texts": [f"{c['t_s']:.1f} s: {c['text']}" for c in false],
        "faults": rows,
        "faults_missed": sum(1 for r in rows if r.get("injected") and not r.get("announced")),
        "faults_misnamed": sum(1 for r in rows if r.get("announced") and not r["named_right"]),
    }
    for kind in ("camera", "model"):
        d = delays(kind)
        out[f"{kind}_delay_ms_max"] = max(d) if d else None
        out[f"{kind}_delay_ms_p50"] = round(float(np.median(d)), 1) if d else None
    out["targets"] = {
        "camera stall announced within 500 ms": bool(delays("camera"))
        and max(delays("camera")) <= 500.0,
        "hung model announced within 1.5 s": bool(delays("model"))
        and max(delays("model")) <= 1500.0,
        "no false alarm": not false and out["faults_missed"] == 0 and not out["faults_misnamed"],
    }
    return out


def _score(
    faults: list[Fault], lost: list[dict[str, Any]], t_start: float
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Each fault's row (injected, announced, delay, named right) and the `lost` cues that
    no fault explains (false alarms)."""
    rows: list[dict[str, Any]] = []
    claimed: set[int] = set()
    for f in faults:
        if f.started is None:
            rows.append({"kind": f.kind, "at_s": f.at_s, "injected": False})
            continue
        start = f.started - t_start
        end = start + (STALL_S if f.kind == "camera" else HANG_S) + RECOVERY_S
        mine = [k for k, c in enumerate(lost) if start <= c["t_s"] <= end]
        row: dict[str, Any] = {"kind": f.kind, "at_s": round(start, 3), "injected": True}
        if not mine:
            row["announced"] = False
        else:
            claimed.update(mine)
            c = lost[mine[0]]
            want = "camera lost" if f.kind == "camera" else "vision stopped"
            row.update(
                announced=True,
                delay_ms=round(1000.0 * (c["t_s"] - start), 1),
                text=c["text"],
                named_right=c["text"].startswith(want),
            )
        rows.append(row)
    return rows, [c for k, c in enumerate(lost) if k not in claimed]


def report(res: dict[str, Any]) -> str:
    lines = [
        f"clean {res['clean_s']:g} s: {res['cues']} cues in all, {res['false_alarms']} false "
        f"alarms; model p50 {res['model_ms_p50']} ms, p95 {res['model_ms_p95']} ms",
    ]
    lines += [f"  false: {t}" for t in res["false_alarm_texts"]]
    for kind, what in (("camera", "camera stall"), ("model", "hung model")):
        rows = [r for r in res["faults"] if r["kind"] == kind]
        said = [r for r in rows if r.get("announced")]
        right = sum(1 for r in said if r["named_right"])
        lines.append(
            f"{what}: {len(said)}/{len(rows)} announced, {right} named right; delay p50 "
            f"{res[f'{kind}_delay_ms_p50']} ms, max {res[f'{kind}_delay_ms_max']} ms"
        )
    lines += [f"  {'met' if ok else 'MISSED'}: {t}" for t, ok in res["targets"].items()]
    return "\n".join(lines)
