"""What one live run is given: its options (`RunOptions`), its limits (`LiveConfig`), its clock.

Every time limit of the loop lives in `LiveConfig`, so a test or a benchmark sets the limits it
needs instead of patching module constants. Every stage reads the time from one `Clock` and
waits through it (`devices/clock.py`), so the stages' rules are tested by driving a
`ManualClock`, and the threaded loop runs on a `SimClock` instead of waiting for the wall.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any

from app.live.watchdog import WatchdogLimits
from devices.clock import Clock
from devices.recovery import BACKOFF_S
from devices.walk import CameraInfo
from feedback.haptics import Sink
from feedback.profile import FeedbackProfile


@dataclass(frozen=True)
class LiveConfig:
    # the feedback thread wakes at least this often (s)
    tick_s: float = 0.05
    # when no usable scene is "lost" (the watchdog's rules, app/live/watchdog.py)
    watchdog: WatchdogLimits = field(default_factory=WatchdogLimits)
    # below this share of valid depth pixels a frame has "no depth"
    min_depth_valid: float = 0.02
    # consecutive model exceptions before the model is reloaded
    model_reload_after: int = 5
    # depth-only checks use a full frame's ground plane at most this old (s)
    depth_plane_max_age_s: float = 1.0
    # a camera read() blocked this long is abandoned and the camera reopened (s)
    read_stuck_s: float = 2.0
    # likewise a camera (re)open; SDKs take up to a few seconds to open (s)
    open_stuck_s: float = 20.0
    # a model call running this long, and `model_stuck_median_times` its median, is abandoned
    model_stuck_s: float = 3.0
    model_stuck_median_times: float = 10.0
    # likewise a model (re)load and its warm-up (s)
    load_stuck_s: float = 20.0
    # abandoned calls still blocked, per stage, before no more are abandoned
    max_abandoned: int = 3
    # waits before the 1st, 2nd, ... retry of a lost camera or model (s); the last repeats
    backoff_s: tuple[float, ...] = BACKOFF_S

    def stuck_s(self, call: str) -> float:
        """How long `call` ("read()", "open()", "segment()", "load") may block."""
        return {
            "read()": self.read_stuck_s,
            "open()": self.open_stuck_s,
            "segment()": self.model_stuck_s,
            "load": self.load_stuck_s,
        }[call]


@dataclass
class RunOptions:
    out: Path
    profile: FeedbackProfile
    fast: bool = False  # replay as fast as the pipeline goes (lossless); else real time
    frames: int | None = None  # stop after this many processed frames
    video: bool = True
    record: bool = False
    # --record may replace an earlier OUT/walk (otherwise an existing one is refused).
    overwrite: bool = False
    show: bool = False
    live_audio: bool = True  # try the sound card (never in --fast)
    sd: ModuleType | None = None  # a sounddevice module (tests pass a fake)
    camera_info: CameraInfo | None = None  # for --record
    fps: float = 15.0  # the source's frame rate (the overlay video's)
    total_frames: int | None = None  # for the progress bar, when known
    progress: bool = True
    haptics: Sink | None = None  # a live haptic device (`--haptics`); pulses always go to the file
    haptics_reopen: Callable[[], Sink] | None = None  # opens that device again after a failure
    # The pedestrian's "say that again" button: each line read from it (Enter on the terminal
    # `assist run` runs in) repeats the last cue at once.
    repeat_input: Any = None
    # In real time with a camera that matches stereo on the CPU, keep the capture thread on one
    # core and OpenCV's workers on the others (app/live/cpus.py); False: the OS places them.
    pin_threads: bool = True
    config: LiveConfig = field(default_factory=LiveConfig)
    clock: Clock = field(default_factory=Clock)
