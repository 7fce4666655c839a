"""Fakes for the live loop's tests: a 'live' camera over a recorded walk, paced by the loop's
clock and scripted to fail, and a segmenter that reads the walk's ground-truth labels (fast and
exact). Both read the time from `shared["clock"]` (the loop's: a `SimClock` in the threaded
tests) and wait through it, so a scripted hang or stall is simulated time, not a wall wait."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from devices.camera import Camera, CameraError
from devices.clock import Clock
from devices.frame import Frame, FrameError
from devices.labels import load_label_set
from devices.walk import Walk


class LiveFake(Camera):
    """A 'live' camera over a recorded walk; `faults` script what goes wrong and when (s)."""

    name = "fake-live"

    def __init__(self, shared: dict[str, Any]) -> None:
        self.s = shared

    def open(self) -> None:
        s = self.s
        s["opens"] = s.get("opens", 0) + 1
        self.nth = s["opens"]
        clock = _clock(s)
        now = clock.now() - s["t0"]
        a, b = s.get("disconnect", (1e9, 1e9))
        if a <= now < b:
            raise CameraError("fake: no device (unplugged)")
        if now >= s.get("open_hang", 1e9) and self.nth == 2:
            clock.wait(s["release"], 30.0)  # a wedged USB device: this open never returns

    def read(self) -> Frame:
        s = self.s
        walk: Walk = s["walk"]
        period = 1.0 / walk.meta.fps
        k = s.get("next", 0)
        clock = _clock(s)
        due = s["t0"] + k * period
        clock.sleep(due - clock.now())
        now = clock.now() - s["t0"]
        s["next"] = k + 1
        a, b = s.get("disconnect", (1e9, 1e9))
        if a <= now < b:
            raise CameraError("fake: device disconnected")
        a, b = s.get("stall", (1e9, 1e9))
        if a <= now < b:
            clock.sleep(b - now)  # read blocks, as a stalled USB camera does
        if now >= s.get("hang", 1e9) and (self.nth == 1 or s.get("hang_all")):
            clock.wait(s["release"], 30.0)  # a hung SDK call: this camera never returns
        if k in s.get("corrupt", ()):
            raise FrameError("fake: truncated frame buffer")
        f = walk.frame(k % len(walk))
        if s.get("backend_ms"):  # a stereo backend: it matches the pair after the image came
            clock.sleep(s["backend_ms"] / 1000.0)
            f.meta["stereo_ms"] = float(s["backend_ms"])
        f.index = k
        f.t_ns = int(k * period * 1e9)
        a, b = s.get("nan_depth", (1e9, 1e9))
        if a <= now < b:
            f.depth = np.full_like(f.depth, np.nan)
        if s.get("rgb_only"):  # smart glasses without depth: what devices/uvc.py delivers
            f.depth = np.full_like(f.depth, np.nan)
            f.meta.update(degraded="rgb-only", mount={"height_m": 1.55, "pitch_deg": 12.0})
        return f

    def close(self) -> None:
        pass


@dataclass
class TruthSeg:
    classes: np.ndarray
    labels: Any
    traversable: np.ndarray
    curb: np.ndarray
    obstacle: np.ndarray


class TruthSegmenter:
    """Segments from the walk's labels; raises while the script says the model is broken."""

    def __init__(self, shared: dict[str, Any]) -> None:
        self.s = shared
        self.labels = load_label_set("assist")
        shared["loads"] = shared.get("loads", 0) + 1
        self.nth = shared["loads"]
        if self.nth == 2 and shared.get("load_hang"):
            _clock(shared).wait(shared["release"], 30.0)  # the accelerator still hung

    def warm_up(self) -> None:
        self.s["warm_ups"] = self.s.get("warm_ups", 0) + 1

    def segment(self, frame: Frame) -> TruthSeg:
        clock = _clock(self.s)
        clock.sleep(self.s.get("model_s", 0.0))  # a model slower than the camera
        self.s["calls"] = self.s.get("calls", 0) + 1
        every, spike_s = self.s.get("spikes", (0, 0.0))
        if every and self.s["calls"] % every == 0:
            clock.sleep(spike_s)  # a busy machine: now and then one call is very slow
        now = clock.now() - self.s["t0"]
        if now >= self.s.get("model_hang", 1e9) and self.nth == 1:
            clock.wait(self.s["release"], 30.0)  # a hung accelerator: this model never returns
        a, b = self.s.get("model_error", (1e9, 1e9))
        if a <= now < b:
            raise RuntimeError("fake: CUDA error: an illegal memory access")
        return truth_seg(frame, self.labels)


def _clock(shared: dict[str, Any]) -> Clock:
    clock = shared.get("clock")
    return clock if clock is not None else Clock()


def truth_seg(frame: Frame, labels: Any = None) -> TruthSeg:
    """A segmentation as the model gives it, from the frame's ground-truth labels."""
    ids = frame.labels
    assert ids is not None
    lab = labels or load_label_set("assist")
    return TruthSeg(
        ids,
        lab,
        np.isin(ids, lab.role_ids("traversable")),
        np.isin(ids, lab.role_ids("curb")),
        np.isin(ids, lab.role_ids("obstacle")),
    )
