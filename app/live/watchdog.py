"""The live loop's watchdog: how long without a usable scene is too long, and what to say.

A walker must never be left without a true warning, and must not be told to stop for nothing.
The rules, on times the loop passes in (seconds of `time.perf_counter`), so each is tested by
driving time rather than waiting for it:

- Nothing usable for `stall_s` (0.3 s) is "lost": the camera stopped, the model stopped, or
  frames came without depth or scene.
- While the camera delivers and the model is only slow (in a call, with no error), the limit is
  the model's own: `model_p90_times` x the p90 of its recent calls, kept within
  [`model_floor_s`, `model_ceiling_s`] (at least 1.0 s: longer than the slowest calls the default
  model made on a busy 2-core machine, 400-800 ms; at most 1.3 s: a hung model is announced
  within 1.5 s with the loop's 50 ms tick and the cue's rendering).
- Before the first frame the watchdog waits `startup_grace_s` longer.
- A camera that has delivered nothing for `stall_s` is timed from its last frame, even when the
  model finishes a scene of an old frame meanwhile.
- The cue names the cause: the camera, else the model, else what the latest frame lacked.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass

from feedback.scheduler import LOST


@dataclass(frozen=True)
class WatchdogLimits:
    stall_s: float = 0.3
    model_p90_times: float = 3.0
    model_floor_s: float = 1.0
    model_ceiling_s: float = 1.3
    startup_grace_s: float = 2.0


class Watchdog:
    """What the watchdog knows: when the camera and the model last delivered, why either is
    down, why the latest frame gave no scene, and the model's recent call times."""

    def __init__(self, limits: WatchdogLimits = WatchdogLimits(), fast: bool = False) -> None:
        self.limits = limits
        self.fast = fast  # --fast replay: frames wait for the model, so a busy model is no stall
        self.last_frame: float | None = None  # the camera delivered a frame
        self.last_seg: float | None = None  # the model delivered a segmentation
        self.camera_down: str | None = None
        self.model_down: str | None = None
        self.frame_why: str | None = None  # why the latest frame gave no scene, if known
        self.model_s: collections.deque[float] = collections.deque(maxlen=32)  # recent calls

    def model_limit_s(self) -> float:
        """How long the model may take before `vision stopped`, from its recent calls."""
        lim = self.limits
        recent = sorted(self.model_s)
        p90 = recent[int(0.9 * (len(recent) - 1))] if recent else 0.0
        return min(lim.model_ceiling_s, max(lim.model_floor_s, lim.model_p90_times * p90))

    def camera_stale(self, now: float, model_busy: bool) -> bool:
        """No frame from the camera for `stall_s` (in --fast replay, not while the model runs:
        frames are read ahead losslessly and wait for it)."""
        if self.fast and model_busy:
            return False
        return self.last_frame is None or now - self.last_frame >= self.limits.stall_s

    def limit_s(self, now: float, model_call: str | None) -> float:
        """Seconds without a usable scene before `lost`: `stall_s`, or the model's own limit
        while the camera delivers and the model is only slow (`model_call` is the call it is
        in, or None)."""
        slow_model = (
            model_call == "segment()"
            and self.model_down is None
            and self.camera_down is None
            and not self.camera_stale(now, True)
        )
        return self.model_limit_s() if slow_model else self.limits.stall_s

    def stalled_since(
        self, now: float, last_good: float | None, t_start: float, any_frame: bool, model_busy: bool
    ) -> float:
        """Since when nothing usable has come: the last usable scene (else the start, plus the
        startup grace before any frame), or the camera's last frame if that is older and the
        camera is stale."""
        since = last_good if last_good is not None else t_start
        if last_good is None and not any_frame:
            return since + self.limits.startup_grace_s  # the first frame may take a moment
        if self.last_frame is not None and self.camera_stale(now, model_busy):
            since = min(since, self.last_frame)
        return since

    def why(self, now: float, model_busy: bool) -> str:
        """What a `lost` cue says: the camera, the model, else perception at large."""
        if self.camera_down is not None or self.camera_stale(now, model_busy):
            return "camera lost, stop and wait"
        if self.model_down is not None or (
            self.last_seg is None or now - self.last_seg >= self.limits.stall_s
        ):
            return "vision stopped, stop and wait"
        return self.frame_why or LOST
