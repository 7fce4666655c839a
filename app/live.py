"""The live loop (`assist run`): capture -> segment -> plan -> schedule -> render, in real time.

Threads joined by bounded queues:

    capture --(1 frame)--> segment --(1 result)--> feedback --(32 frames)--> outputs
       +-------------(1 frame, depth only)-----------+    |
                                                     speech

- capture reads the camera and stamps each frame when the camera delivers it. A full queue
  drops its oldest frame, so capture never waits and the model always gets the newest view.
  For `--fast` replay there is no glass to keep up with: the replay is read ahead losslessly
  and a frame counts as captured when the model takes it, so latency measures the pipeline
  (realtime replay and live cameras include the queue wait).
- segment runs the ONNX model. A model exception is logged and that frame goes on without
  masks; five in a row reload the model, with backoff.
- feedback checks each new frame's depth at once (live cameras and real-time replay), against
  the last full frame's ground plane: a close obstacle or a drop-off is cued within a few ms of
  capture, whatever the model's pace (`depth_hazards`; frames the model skips are still
  checked; `--fast` replay, where every frame is planned in turn, has no such check). Then it
  plans the model's results (ground, free space, hazards), schedules cues, renders them
  (earcons, sonification and haptics at once; speech on its own thread) and is the watchdog:
  it wakes at least every 50 ms, and when no usable scene has come for 300 ms (camera stalled or
  disconnected, model failing, depth missing), or for the model's own limit while the model is
  only slow (1.0-1.3 s, from its recent calls), it says so with a `lost` cue naming the cause,
  then `perception back` when scenes return. Rendering a cue never waits on its logging: an
  output file that cannot be written stops that output only, said once. A camera read blocked
  for 2 s (an open for 20 s) is abandoned and the camera reopened from a new capture thread; a
  model call blocked for 3 s and ten times its median (a load for 20 s) likewise, the model
  loaded again in a new segment thread; at most 3 abandoned calls per stage may still be blocked. A lost
  audio device is announced the same way (on haptics and in the log) and reopened with
  backoff. A live haptic device (`RunOptions.haptics`, `--haptics`) gets each pulse at its
  time from its own thread; one that
  fails is announced (`vibration lost`; a profile without sound or speech then speaks and
  sounds until it is back), reopened with backoff (`vibration back`), and the pulses still go
  to `haptics.jsonl`.
- outputs draws the overlay video, keeps the walk (`--record`) and shows the window (`--show`),
  off the cue path: a full queue drops overlay frames and counts them.

Nothing here raises mid-walk: every failure is caught, logged to `events.jsonl` and stderr,
counted in `latency.json`, and the loop goes on. Outputs in the run folder: `cues.jsonl`,
`audio.wav`, `overlay.mp4`, `latency.json`, `events.jsonl` (and `haptics.jsonl`, `walk/`).
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import errno
import functools
import json
import logging
import statistics
import sys
import threading
import time
from array import array
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any, Generic, Protocol, TypeVar

import cv2
import numpy as np
from tqdm import tqdm

from app.bench.stats import percentiles
from app.reopen import Reopener
from app.viewer import overlay_image
from app.watchdog import Watchdog, WatchdogLimits
from assist.ground import Plane
from devices.camera import Camera, EndOfStream
from devices.frame import Frame, FrameError, Intrinsics
from devices.recovery import Backoff
from devices.walk import CameraInfo, WalkError, WalkWriter
from feedback.audio import SpeechUnavailable, WavStream, speech
from feedback.guide import Guide, RoleMasks
from feedback.haptics import Fanout, RecordingSink, Sink, TimedSink
from feedback.output import LiveOutput, Tee, open_live_output
from feedback.planner import DepthNoise, Scene, depth_hazards, ground_depth
from feedback.planner import warm_up as warm_up_planner
from feedback.profile import FeedbackProfile
from feedback.render import CueRenderer, SpeechThread
from feedback.scheduler import LOST, Cue, Scheduler, direction_words

log = logging.getLogger("assist.run")

T = TypeVar("T")
TICK_S = 0.05  # the feedback thread wakes at least this often
STALL_S = WatchdogLimits().stall_s  # no usable scene for this long = perception lost (app.watchdog)
MIN_DEPTH_VALID = 0.02  # below this share of valid depth pixels a frame has "no depth"
MODEL_RELOAD_AFTER = 5  # consecutive model exceptions before the model is reloaded
DEPTH_PLANE_MAX_AGE_S = 1.0  # depth-only checks use a full frame's ground plane this recent
READ_STUCK_S = 2.0  # a camera read blocked this long is abandoned and the camera reopened
OPEN_STUCK_S = 20.0  # likewise a camera (re)open; SDKs take up to a few seconds to open
MODEL_STUCK_S = 3.0  # a model call running this long (and 10x its median) is abandoned
LOAD_STUCK_S = 20.0  # likewise a model (re)load and its warm-up
MAX_ABANDONED = 3  # abandoned calls still blocked, per stage, before no more are abandoned


class SegmenterLike(Protocol):
    def segment(self, frame: Frame) -> Any: ...


class DropQueue(Generic[T]):
    """A bounded FIFO whose `put` never blocks: when full it drops the oldest item (counted).

    `put_wait` instead waits for room (lossless; for `--fast` replay, which has no glass).
    """

    def __init__(self, maxsize: int) -> None:
        self.maxsize = maxsize
        self._items: collections.deque[T] = collections.deque()
        self._cv = threading.Condition()
        self.dropped = 0

    def put(self, item: T) -> None:
        with self._cv:
            if len(self._items) >= self.maxsize:
                self._items.popleft()
                self.dropped += 1
            self._items.append(item)
            self._cv.notify_all()

    def wake(self) -> None:
        """Wake a waiting `get` now (it returns None if there is still nothing)."""
        with self._cv:
            self._cv.notify_all()

    def put_wait(self, item: T, stop: threading.Event) -> bool:
        with self._cv:
            while len(self._items) >= self.maxsize:
                if stop.is_set():
                    return False
                self._cv.wait(0.05)
            self._items.append(item)
            self._cv.notify_all()
            return True

    def get(self, timeout_s: float) -> T | None:
        with self._cv:
            if not self._items:
                self._cv.wait(timeout_s)
            if not self._items:
                return None
            item = self._items.popleft()
            self._cv.notify_all()
            return item

    def __len__(self) -> int:
        return len(self._items)


@dataclass
class Job:
    """A frame on its way through the loop, with its wall-clock stamps (perf_counter s)."""

    frame: Frame | None  # None: the end of a finite source
    t_s: float = 0.0  # session time: walk time for --fast replay, else wall time since start
    cap: float | None = None
    seg0: float = 0.0
    seg1: float = 0.0
    seg: Any = None
    error: str | None = None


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
    out: Path
    cues: list[Cue]
    summary: dict[str, Any]
    notices: list[str] = field(default_factory=list)


class LiveLoop:
    """One run of the live loop. `run()` blocks until the source ends, `frames` or `stop()`."""

    def __init__(
        self,
        open_camera: Callable[[], Camera],
        open_segmenter: Callable[[], SegmenterLike],
        opts: RunOptions,
    ) -> None:
        self.open_camera = open_camera
        self.open_segmenter = open_segmenter
        self.o = opts
        self.p = opts.profile
        self.stop_event = threading.Event()
        self.seg_q: DropQueue[Job] = DropQueue(1 if not opts.fast else 2)
        self.fb_q: DropQueue[Job] = DropQueue(1 if not opts.fast else 2)
        self.out_q: DropQueue[tuple[Job, Scene | None, str, str]] = DropQueue(32)
        self.depth_q: DropQueue[Job] = DropQueue(1)  # new frames, for their depth-only check
        self.stages = Stages()
        self.glass_to_cue: array[float] = array("d")
        self.lost_delays: list[dict[str, Any]] = []
        self.counts: collections.Counter[str] = collections.Counter()
        self.cues: list[Cue] = []
        self.notices: list[str] = []
        self._events: Any = None  # the events.jsonl file
        self._lock = threading.Lock()
        self._t_start = time.perf_counter()
        # when the camera and the model last delivered, and why either is down
        self.watch = Watchdog(fast=self.o.fast)
        self._cap_of: dict[int, float] = {}  # frame index -> capture stamp (recent frames)
        self._tick_cues: set[int] = set()  # cues the watchdog made, with no frame of their own
        self._live: LiveOutput | None = None
        self.audio_latency_ms: float | None = None
        self.duration_s = 0.0
        self._t_session = 0.0
        self._camera: Camera | None = None
        # per stage ("camera": the capture thread, "model": the segment thread): the current
        # thread's generation (older ones were abandoned), every thread started, and the call
        # the current one is in, as (gen, since, call, camera) while `_watched`
        self._gen = {"camera": 0, "model": 0}
        self._threads: dict[str, list[threading.Thread]] = {"camera": [], "model": []}
        self._calls: dict[str, tuple[int, float, str, Camera | None] | None] = dict.fromkeys(
            self._gen
        )
        self._abandon_held: set[str] = set()  # stages at MAX_ABANDONED blocked calls (logged)
        self._resumed_at: dict[str, float] = {}  # when a held stage's recovery went on
        self._segmenter: SegmenterLike | None = None
        self._failed_outputs: set[str] = set()  # output files an I/O error stopped
        self._guide: Guide | None = None  # the guidance step (made by the feedback thread)
        self._repeats: DropQueue[int] = DropQueue(4)  # "say that again" presses not yet served
        self.cpu_s: dict[str, float] = {}  # CPU seconds per stage thread, and the process's

    @property
    def t_start(self) -> float:
        """perf_counter when the loop was made: session time (cues' `t_s`) counts from here."""
        return self._t_start

    def _read_repeats(self) -> None:
        """Count the pedestrian's repeat presses (lines of `repeat_input`) until it ends."""
        try:
            for _line in self.o.repeat_input:
                self._repeats.put(1)
                if self.stop_event.is_set():
                    return
        except (OSError, ValueError):  # the terminal went away: no more presses
            return

    # -- logging ---------------------------------------------------------------------------

    def _skipped_by_camera(self, cam: Any) -> None:
        """Count and log the frames the camera skipped itself, as the loop's own skips are."""
        for problem in _drain(cam):
            self.counts["corrupt_frames"] += 1
            self.event("warning", "camera", f"corrupt frame skipped ({problem})")

    def event(self, level: str, source: str, message: str) -> None:
        """Log and surface one problem (stderr for warnings and errors, events.jsonl always)."""
        self.counts[f"{source}_{level}"] += 1
        rec = {
            "wall_s": round(time.perf_counter() - self._t_start, 3),
            "level": level,
            "source": source,
            "message": message,
        }
        failed: OSError | None = None
        with self._lock:
            if self._events is not None:
                try:
                    self._events.write(json.dumps(rec) + "\n")
                    self._events.flush()
                except OSError as exc:  # the log stops, never the walk
                    failed, events, self._events = exc, self._events, None
                    with contextlib.suppress(OSError):
                        events.close()
        if failed is not None:
            self._output_failed("events.jsonl", failed)
        getattr(log, "error" if level == "error" else "warning" if level == "warning" else "info")(
            "%s: %s", source, message
        )

    # -- capture ---------------------------------------------------------------------------

    def _capture(self, gen: int = 0) -> None:
        cam, self._camera = self._camera, None
        retry = Backoff()
        t0_ns: int | None = None
        while not self.stop_event.is_set() and gen == self._gen["camera"]:
            if cam is None:
                try:
                    cam = self.open_camera()
                    with self._watched("camera", gen, "open()", cam):
                        cam.open()
                    if gen != self._gen["camera"]:  # abandoned while it opened: another took over
                        _close_quietly(cam)
                        return
                    attempts = retry.reset()
                    if attempts:
                        self.event("info", "camera", f"reopened after {attempts} attempt(s)")
                        self.counts["camera_reopens"] += 1
                except Exception as exc:  # any SDK error: try again later
                    if gen != self._gen["camera"]:
                        return
                    cam = None
                    wait = retry.failed(time.perf_counter())
                    self.watch.camera_down = f"{type(exc).__name__}: {exc}"
                    self.event("error", "camera", f"cannot open ({exc}); retrying in {wait:.1f} s")
                    self.stop_event.wait(wait)
                    continue
            try:
                with self._watched("camera", gen, "read()", cam):
                    frame = cam.read()
                if gen != self._gen["camera"]:  # abandoned while blocked: another took over
                    _close_quietly(cam)
                    return
            except EndOfStream:
                self._skipped_by_camera(cam)
                break
            except (FrameError, WalkError) as exc:  # one bad frame: skip it, keep the camera
                self.counts["corrupt_frames"] += 1
                self.event("warning", "camera", f"corrupt frame skipped ({exc})")
                continue
            except Exception as exc:  # disconnected, timed out, SDK failure: reopen
                if gen != self._gen["camera"]:
                    return
                self.counts["camera_errors"] += 1
                self.watch.camera_down = f"{type(exc).__name__}: {exc}"
                self.event("error", "camera", f"read failed ({exc}); reopening")
                _close_quietly(cam)
                cam = None
                retry.reset()
                self.stop_event.wait(retry.failed(time.perf_counter()))
                continue
            self._skipped_by_camera(cam)
            problem = _frame_problem(frame)
            if problem is not None:
                self.counts["corrupt_frames"] += 1
                self.event("warning", "camera", f"corrupt frame {frame.index} skipped ({problem})")
                continue
            self.watch.camera_down = None
            self.counts["captured"] += 1
            now = time.perf_counter()
            if self.o.fast:
                t0_ns = frame.t_ns if t0_ns is None else t0_ns
                job = Job(frame, t_s=(frame.t_ns - t0_ns) * 1e-9)
                if not self.seg_q.put_wait(job, self.stop_event):
                    break
            else:
                self.watch.last_frame = now
                job = Job(frame, t_s=now - self._t_start, cap=now)
                self.seg_q.put(job)
                self.depth_q.put(job)  # its depth is checked at once, whatever the model's pace
                self.fb_q.wake()
        if gen != self._gen["camera"]:
            return  # abandoned: the thread that took over ends the stream
        if cam is not None:
            _close_quietly(cam)
        self._put_end(self.seg_q)

    @contextlib.contextmanager
    def _watched(
        self, stage: str, gen: int, call: str, cam: Camera | None = None
    ) -> Iterator[None]:
        """The body is `stage`'s call `call`: the watchdog may abandon it (`_unstick`)."""
        self._calls[stage] = (gen, time.perf_counter(), call, cam)
        try:
            yield
        finally:
            if gen == self._gen[stage]:
                self._calls[stage] = None

    def _unstick(self, stage: str, now: float) -> None:
        """The watchdog's part for a call that never returns (a hung SDK call the backends'
        own timeouts missed, a hung accelerator or runtime): a camera read() after
        READ_STUCK_S, an open() after OPEN_STUCK_S, a model call after MODEL_STUCK_S and ten
        times its recent median, a model load and warm-up after LOAD_STUCK_S. That thread is
        abandoned (a camera is also closed from the side, which unblocks some SDKs) and a new
        one opens the camera (loads the model) again, with backoff. Announced as `camera
        lost` / `vision stopped` already."""
        running = self._calls[stage]
        if running is None or self.stop_event.is_set():
            return
        gen, since, call, cam = running
        limit = {
            "read()": READ_STUCK_S,
            "open()": OPEN_STUCK_S,
            "segment()": MODEL_STUCK_S,
            "load": LOAD_STUCK_S,
        }[call]
        # a call that was held (MAX_ABANDONED blocked) is timed from when recovery resumed: the
        # device that released the old calls most likely releases this one in the same moment
        since = max(since, self._resumed_at.get(stage, 0.0))
        if gen != self._gen[stage] or now - since < limit:
            return
        if call == "segment()" and now - since < 10.0 * statistics.median(
            self.watch.model_s or [0.0]
        ):
            return  # a slow model, not a stuck one
        if not self._may_abandon(stage, now):
            return
        self._gen[stage] += 1
        self._calls[stage] = None
        if stage == "camera":
            self.watch.camera_down = self._abandon(stage, call, now - since, "reopening")
            threading.Thread(target=_close_quietly, args=(cam,), daemon=True).start()
        else:
            self.watch.model_down = self._abandon(stage, call, now - since, "reloading")
        self._start(stage)

    def _may_abandon(self, source: str, now: float) -> bool:
        """At most MAX_ABANDONED of a stage's abandoned calls may still be blocked: a device
        that hangs every call must not cost a thread every few seconds of a long walk. When
        one returns, recovery goes on, the current call timed afresh from then (`_resumed_at`);
        until then the stage stays down (and announced)."""
        threads = self._threads[source]
        blocked = sum(th.is_alive() for th in threads[:-1])  # the last one is the current one
        if blocked < MAX_ABANDONED:
            if source in self._abandon_held:
                self._abandon_held.discard(source)
                self._resumed_at[source] = now
                return False
            return True
        if source not in self._abandon_held:
            self._abandon_held.add(source)
            self.event(
                "error",
                source,
                f"{blocked} abandoned calls are still blocked; no more recovery attempts "
                "until one returns (restart assist if this persists)",
            )
        return False

    def _abandon(self, source: str, call: str, blocked_s: float, then: str) -> str:
        """Count and log an abandoned call; returns why the stage is down."""
        why = f"{call} blocked for {blocked_s:.1f} s"
        self.counts[f"{source}_stuck"] += 1
        self.event("error", source, f"{why}; abandoning it, {then}")
        return why

    def _start(self, stage: str) -> None:
        """A thread of the stage's current generation: capture ("camera") or segment ("model")."""
        gen = self._gen[stage]
        if stage == "camera":
            body, name = (lambda: self._capture(gen)), "capture"
        else:
            body, name = (lambda: self._segment(gen)), "segment"
        th = threading.Thread(target=self._guard(body, name), name=name, daemon=True)
        self._threads[stage].append(th)
        th.start()

    def _put_end(self, q: DropQueue[Job]) -> None:
        if self.o.fast:
            q.put_wait(Job(None), self.stop_event)
        else:
            q.put(Job(None))

    # -- segment ---------------------------------------------------------------------------

    def _segment(self, gen: int = 0) -> None:
        segmenter, self._segmenter = self._segmenter, None
        failures = 0
        reload = Backoff()  # never reset: a model that keeps failing is reloaded ever more rarely
        while gen == self._gen["model"]:
            job = self.seg_q.get(TICK_S)
            if job is None:
                if self.stop_event.is_set():
                    break
                continue
            if job.frame is None:
                self._put_end(self.fb_q)
                return
            now = time.perf_counter()
            if job.cap is None:  # --fast replay: captured when the model takes it
                job.cap = now
                self.watch.last_frame = now
            job.seg0 = now
            if segmenter is None and reload.due(now):
                try:
                    with self._watched("model", gen, "load"):
                        segmenter = self.open_segmenter()
                        _warm_up(segmenter)
                    if gen != self._gen["model"]:
                        return  # abandoned while it loaded: a new thread took over
                    if reload.failures:
                        self.event("info", "model", "reloaded")
                    self.watch.model_down = None
                except Exception as exc:
                    if gen != self._gen["model"]:
                        return
                    wait = reload.failed(now)
                    self.watch.model_down = str(exc)
                    self.event("error", "model", f"cannot load ({exc}); retrying in {wait:.1f} s")
            if segmenter is None:
                job.error = f"model unavailable: {self.watch.model_down}"
            else:
                try:
                    t0 = time.perf_counter()
                    with self._watched("model", gen, "segment()"):
                        job.seg = segmenter.segment(job.frame)
                    if gen != self._gen["model"]:
                        return  # abandoned while it ran: a new thread with a new model took over
                    self.watch.model_s.append(time.perf_counter() - t0)
                    failures = 0
                    self.watch.model_down = None
                except Exception as exc:  # never let one frame take the loop down
                    if gen != self._gen["model"]:
                        return
                    failures += 1
                    self.counts["model_errors"] += 1
                    job.error = f"{type(exc).__name__}: {exc}"
                    self.watch.model_down = job.error
                    if failures <= 3 or failures % 50 == 0:
                        self.event("error", "model", f"frame {job.frame.index}: {job.error}")
                    if failures >= MODEL_RELOAD_AFTER:
                        self.counts["model_reloads"] += 1
                        segmenter, failures = None, 0
                        reload.failed(time.perf_counter())
            job.seg1 = time.perf_counter()
            if job.seg is not None:
                self.watch.last_seg = job.seg1
            if self.o.fast:
                if not self.fb_q.put_wait(job, self.stop_event):
                    break
            else:
                self.fb_q.put(job)

    # -- feedback and watchdog -------------------------------------------------------------

    def _cue_out(self, cue: Cue) -> None:
        """The renderer handed `cue`'s first sound or pulse to an output: glass-to-cue.

        Called once per cue (the renderer reports only the first output), possibly from the
        speech thread; cues the watchdog made have no frame of their own and are not timed.
        """
        now = time.perf_counter()
        with self._lock:
            cap = self._cap_of.get(cue.frame)
        if cap is not None and cue.kind != "lost" and id(cue) not in self._tick_cues:
            self.glass_to_cue.append((now - cap) * 1000.0)

    def _cue_silent(self, cue: Cue, why: str) -> None:
        """A cue reached no output (`CueRenderer.on_silent`): logged and counted, not timed."""
        self.counts["undelivered_cues"] += 1
        self.event("warning", "output", f"{cue.kind} cue '{cue.text}' not delivered ({why})")

    def _note_capture(self, index: int, cap: float) -> None:
        """Frame `index`'s capture stamp, for its cues' glass-to-cue; the latest 512 kept (the
        depth-only checks note frames the model skips, so more can come than are planned)."""
        with self._lock:
            self._cap_of[index] = cap
            while len(self._cap_of) > 512:  # insertion order: the oldest first
                del self._cap_of[next(iter(self._cap_of))]

    def _feedback_error(self, what: str, exc: Exception) -> None:
        """A bug or a malformed frame in the feedback stage: counted, the first three logged."""
        self.counts["feedback_errors"] += 1
        if self.counts["feedback_errors"] <= 3:
            self.event("error", "feedback", f"{what}{type(exc).__name__}: {exc}")

    def _session_now(self) -> float:
        return time.perf_counter() - self._t_start if not self.o.fast else self._t_session

    def _feedback(self) -> None:
        p, o = self.p, self.o
        guide = self._guide = Guide(p, Scheduler(p, lost_after_s=STALL_S))
        sched = guide.scheduler
        self._t_session = 0.0
        wav = WavStream(str(o.out / "audio.wav"), p.volume_db, p.balance)
        live: LiveOutput | None = None
        if o.live_audio and not o.fast and (p.modalities.sound or p.modalities.speech):
            live, notice = open_live_output(p.volume_db, sd=o.sd)
            if notice:
                self.notice(f"{notice} ({o.out / 'audio.wav'})")
        elif o.fast:
            self.notice("--fast replay: audio goes to audio.wav only")
        sounds = Tee(wav, live, self._session_now)
        haptics = RecordingSink()
        timed: TimedSink | None = None
        if p.modalities.haptics and o.haptics is not None and not o.fast:
            timed = TimedSink(o.haptics, self._session_now, reopen=o.haptics_reopen)
        elif p.modalities.haptics:
            reason = "--fast replay" if o.fast else "no --haptics device given"
            self.notice(f"no live vibration ({reason}): pulses go to haptics.jsonl only")
        elif o.haptics is not None:
            self.notice(f"profile '{p.name}' has haptics off: the --haptics device stays unused")
        out_haptics: Sink = haptics if timed is None else Fanout([haptics, timed])
        renderer = CueRenderer(
            p, sounds, out_haptics, on_output=self._cue_out, on_silent=self._cue_silent
        )
        haptics_down = False
        speaker = SpeechThread(renderer) if p.modalities.speech else None
        self._live = live
        audio = Reopener("audio", self.event)
        last_index = -1
        last_good_wall: float | None = None
        last_plane: tuple[Plane | None, float] | None = None  # the last good scene's, when
        last_good_t = 0.0
        caption, caption_until = "", -1.0
        cues_file = (o.out / "cues.jsonl").open("w")
        bar = tqdm(
            total=o.frames or o.total_frames,
            desc="assist run",
            unit="frame",
            disable=not o.progress,
        )
        try:
            while True:
                job = self.fb_q.get(TICK_S)
                now = time.perf_counter()
                if (job is not None and job.frame is None) or self.stop_event.is_set():
                    break  # the end of the source, or enough frames, or stop()
                new: list[Cue] = []
                scene: Scene | None = None
                if job is not None:
                    try:
                        assert job.frame is not None and job.cap is not None
                        f = job.frame
                        t = max(job.t_s, self._t_session) if o.fast else job.t_s
                        self._t_session = t
                        last_index = f.index
                        self._note_capture(f.index, job.cap)
                        fb0 = time.perf_counter()
                        why = job.error and "vision stopped, stop and wait"
                        if job.seg is not None:
                            if isinstance(f.meta.get("gravity"), str):  # no or assumed IMU
                                self.notice(f"gravity: {f.meta['gravity']}")
                            valid = float(np.isfinite(f.depth[::4, ::4]).mean())
                            rgb_only = (
                                _rgb_only_ground(f, job.seg) if valid < MIN_DEPTH_VALID else None
                            )
                            if rgb_only is not None:
                                f = rgb_only
                                self.counts["rgb_only_frames"] += 1
                                self.notice(RGB_ONLY_NOTICE)
                            if valid < MIN_DEPTH_VALID and rgb_only is None:
                                why = "no depth, stop and wait"
                                self.counts["no_depth_frames"] += 1
                            else:
                                scene = guide.plan(f, RoleMasks.from_segmentation(job.seg))
                                if guide.distrust is not None:
                                    self.counts["gravity_distrusted"] += 1
                                    self.event("warning", "imu", guide.distrust)
                                    self.notice(f"gravity: {guide.distrust}")
                                    guide.distrust = None
                        plan1 = time.perf_counter()
                        good = scene is not None and scene.ok
                        self.watch.frame_why = why or None
                        new = guide.schedule(t, f.index, scene, why or LOST)
                        if good:
                            last_good_wall, last_good_t = now, t
                            assert scene is not None
                            last_plane = (scene.plane, now)
                        # sounds go out now: at the frame's time for --fast replay, else the wall's
                        t_out = t if o.fast else self._session_now()
                        for c in new:
                            self._render(renderer, c, t_out, cues_file)
                            caption, caption_until = c.text, t + 2.0
                        if scene is not None:
                            renderer.frame(scene, t_out)
                        fb1 = time.perf_counter()
                        st = self.stages
                        st.add("queue_wait", job.seg0 - job.cap)
                        st.add("model", job.seg1 - job.seg0)
                        st.add("handoff", fb0 - job.seg1)
                        st.add("plan", plan1 - fb0)
                        st.add("schedule_render", fb1 - plan1)
                        st.add("glass_to_feedback", fb1 - job.cap)
                        self.counts["processed"] += 1
                        bar.update(1)
                        wav.advance(max(0.0, t - 1.0))
                        if o.video or o.record or o.show:
                            cap_text = caption if t < caption_until else ""
                            self.out_q.put((job, scene, cap_text, sched.state.value))
                        if o.frames is not None and self.counts["processed"] >= o.frames:
                            self.stop_event.set()
                    except Exception as exc:  # a bug or a malformed frame: log it, go on
                        self._feedback_error("", exc)
                # a new frame's depth alone, against the last full frame's ground plane: close
                # obstacles and drop-offs are cued before (or without) the model's result
                dj = self.depth_q.get(0.0)
                if dj is not None and last_plane is not None:
                    self._depth_check(dj, last_plane, last_index, now, sched, renderer, cues_file)
                # the pedestrian asked to hear the last cue again
                if self._repeats.get(0.0) is not None:
                    again = sched.repeat_last(self._session_now(), last_index)
                    if again is not None:
                        self.counts["repeats"] += 1
                        self._render(renderer, again, again.t_s, cues_file)
                # the watchdog: nothing usable for STALL_S says so, naming the cause
                self._unstick("camera", now)
                self._unstick("model", now)
                model = self._calls["model"]
                stalled_since = self.watch.stalled_since(
                    now, last_good_wall, self._t_start, last_index >= 0, model is not None
                )
                waiting = len(self.fb_q) > 0  # a result just came: plan it before judging
                limit = self.watch.limit_s(now, model[2] if model is not None else None)
                if now - stalled_since >= limit and not new and not waiting:
                    t_tick = (
                        now - self._t_start
                        if not o.fast
                        else max(self._t_session, last_good_t + (now - stalled_since))
                    )
                    self._t_session = t_tick if o.fast else self._t_session
                    lost = sched.update(
                        t_tick,
                        last_index,
                        None,
                        self.watch.why(now, model is not None),
                        stalled=True,
                    )
                    for c in lost:
                        self._tick_cues.add(id(c))  # a cue with no frame of its own
                        self.lost_delays.append(
                            {
                                "t_s": round(c.t_s, 3),
                                "text": c.text,
                                "after_last_scene_ms": round((now - stalled_since) * 1000.0, 1),
                            }
                        )
                        self._render(renderer, c, t_tick, cues_file)
                        caption, caption_until = c.text, t_tick + 2.0
                # the haptic device: lost and back are announced (pulses, and sound and speech
                # where the profile has them); a profile with neither speaks and sounds while
                # the device is down, so a vibration-only walker is never left with nothing
                if timed is not None and haptics_down == timed.healthy():
                    haptics_down = not haptics_down
                    text = "vibration lost" if haptics_down else "vibration back"
                    if haptics_down:
                        how = "; reopening" if o.haptics_reopen else ""
                        self.event(
                            "error", "haptics", f"vibration device lost ({timed.error}){how}"
                        )
                        self.counts["haptics_lost"] += 1
                        if not (p.modalities.sound or p.modalities.speech):
                            text += ", using sound"
                            live = self._sound_fallback(renderer, sounds, live)
                            if speaker is None:
                                speaker = SpeechThread(renderer)
                    else:
                        self.event("info", "haptics", "vibration device back")
                        self.counts["haptics_reopens"] += 1
                    c = sched.alert(
                        self._session_now(), last_index, "lost" if haptics_down else "info", text
                    )
                    self._render(renderer, c, c.t_s, cues_file)
                    if not haptics_down:
                        renderer.p = p  # the profile's own modalities again
                # the audio device: lost and back are said, and it is reopened meanwhile
                said = audio.check(live, now) if live is not None else None
                if said is not None:
                    c = sched.alert(self._session_now(), last_index, *said)
                    self._render(renderer, c, c.t_s, cues_file)
                    if said[0] == "lost":
                        self.counts["audio_lost"] += 1
                        assert live is not None
                        live.close()
        finally:
            bar.close()
            self.stop_event.set()
            if speaker is not None:
                speaker.close()
                if speaker.errors:
                    self.event("error", "speech", speaker.errors[0])
            if timed is not None:
                timed.close()
                if timed.reopen_errors:
                    self.event(
                        "error",
                        "haptics",
                        f"reopening the vibration device failed {timed.reopen_failures} time(s), "
                        f"first: {timed.reopen_errors[0]}",
                    )
            if live is not None:
                self.audio_latency_ms = round(live.latency_s * 1000.0, 1)
                self.counts["audio_underflows"] += live.underflows
                live.close()
            self.counts["late_sounds"] += wav.late
            wav.close(self._t_session + 0.5)
            if wav.error is not None:
                self._output_failed("audio.wav", wav.error)
            for n in wav.notices:
                if not n.startswith("recording stopped"):  # said by _output_failed
                    self.notice(n)
            try:
                cues_file.close()
            except OSError as exc:
                self._output_failed("cues.jsonl", exc)
            if p.modalities.haptics:
                (o.out / "haptics.jsonl").write_text(haptics.to_jsonl())
            self.duration_s = self._t_session

    def _depth_check(
        self,
        job: Job,
        last_plane: tuple[Plane | None, float],
        last_index: int,
        now: float,
        sched: Scheduler,
        renderer: CueRenderer,
        cues_file: Any,
    ) -> None:
        """Depth-only hazards of a new frame (newer than the last fully planned one) against
        the last ground plane, if that is recent (under a second)."""
        plane, plane_wall = last_plane
        f = job.frame
        if f is None or job.cap is None or plane is None or f.index <= last_index:
            return
        if self._guide is not None:
            f = self._guide.gravity.apply(f)
        if now - plane_wall > DEPTH_PLANE_MAX_AGE_S:
            return
        try:
            hazards = depth_hazards(
                f.depth,
                f.intrinsics,
                plane,
                f.imu.gravity if f.imu else None,
                noise=DepthNoise.from_meta(f.meta),
            )
            self.counts["depth_checks"] += 1
            self._note_capture(f.index, job.cap)
            for c in sched.update_hazards(job.t_s, f.index, hazards):
                self.counts["depth_cues"] += 1
                self._render(renderer, c, self._session_now(), cues_file)
            self.stages.add("depth_check", time.perf_counter() - job.cap)
        except Exception as exc:  # a malformed frame: log it, go on
            self._feedback_error("depth check: ", exc)

    def _sound_fallback(
        self, renderer: CueRenderer, sounds: Tee, live: LiveOutput | None
    ) -> LiveOutput | None:
        """Sound and speech for a profile without them while its vibration device is down:
        the renderer's modalities widened, the sound card opened if it was not. Returns the
        live output (None: audio.wav only, said once)."""
        p = self.p
        renderer.p = dataclasses.replace(
            p, modalities=dataclasses.replace(p.modalities, sound=True, speech=True)
        )
        if live is None and self.o.live_audio and not self.o.fast:
            live, notice = open_live_output(p.volume_db, sd=self.o.sd)
            if notice:
                self.notice(f"{notice} ({self.o.out / 'audio.wav'})")
            sounds.live = self._live = live
        return live

    def _render(self, renderer: CueRenderer, c: Cue, t: float, cues_file: Any) -> None:
        """Guidance first: the cue goes to the walker, then to the log (a log that fails, a
        full disk say, stops that output only, `_output_failed`)."""
        self.cues.append(c)
        self.counts[f"cue_{c.kind}"] += 1
        try:
            renderer.cue(c, t)
        except Exception as exc:
            self.event("error", "render", f"{c.kind} cue: {exc}")
        if "cues.jsonl" not in self._failed_outputs:
            try:
                cues_file.write(c.to_json() + "\n")
                cues_file.flush()
            except OSError as exc:
                self._output_failed("cues.jsonl", exc)

    def _output_failed(self, name: str, exc: OSError) -> None:
        """An output file cannot be written: that output stops, said once (stderr, the
        summary's notices, events.jsonl while it works) and counted; guidance goes on."""
        if name in self._failed_outputs:
            return
        self._failed_outputs.add(name)
        self.counts["output_errors"] += 1
        why = "disk full" if exc.errno == errno.ENOSPC else (exc.strerror or str(exc))
        self.notice(f"recording stopped: {name}: {why}")

    def notice(self, text: str) -> None:
        if text not in self.notices:
            self.notices.append(text)
            self.event("info", "notice", text)

    # -- outputs ---------------------------------------------------------------------------

    def _outputs(self) -> None:
        o = self.o
        video: Any = None
        writer: WalkWriter | None = None
        last_t: float | None = None
        fps = o.fps
        show = o.show and _can_show(self)
        while True:
            item = self.out_q.get(TICK_S)
            if item is None:
                if self.stop_event.is_set() and len(self.out_q) == 0:
                    break
                continue
            job, scene, caption, state = item
            f = job.frame
            assert f is not None
            try:
                if o.record:
                    if writer is None:
                        writer = WalkWriter(
                            o.out / "walk",
                            intrinsics=f.intrinsics,
                            fps=fps,
                            camera=o.camera_info or CameraInfo(profile="unknown", model="unknown"),
                            provenance={"tool": "assist run --record"},
                            overwrite=o.overwrite,
                        )
                    writer.write(f)
                if not (o.video or show):
                    continue
                seg = job.seg
                shape = f.depth.shape
                none = np.zeros(shape, bool)
                img = overlay_image(
                    f,
                    seg.traversable if seg is not None else none,
                    seg.curb if seg is not None else none,
                    seg.obstacle if seg is not None else none,
                    scene.best_bearing_deg if scene is not None and scene.ok else None,
                    caption,
                    state,
                )
                bgr = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
                if o.video:
                    if video is None:
                        video = cv2.VideoWriter(
                            str(o.out / "overlay.mp4"),
                            cv2.VideoWriter.fourcc(*"mp4v"),
                            fps,
                            (bgr.shape[1], bgr.shape[0]),
                        )
                    # keep the video in step with the audio: repeat a frame over dropped ones
                    repeats = 1 if last_t is None else max(1, round((job.t_s - last_t) * fps))
                    for _ in range(min(repeats, int(2 * fps))):
                        video.write(bgr)
                    last_t = job.t_s
                if show:
                    cv2.imshow("assist", bgr)
                    cv2.waitKey(1)
            except Exception as exc:
                self.event("error", "outputs", str(exc))
        if video is not None:
            video.release()
        if writer is not None:
            writer.close()

    # -- run -------------------------------------------------------------------------------

    def run(self) -> RunResult:
        o = self.o
        o.out.mkdir(parents=True, exist_ok=True)
        # a camera or model that cannot start is a clear error now, not a retry loop
        self._segmenter = self.open_segmenter()
        _warm_up(self._segmenter)  # the first frames are not the slow ones
        warm_up_planner()  # nor is the planner's first call (numpy's own imports on first use)
        cam = self.open_camera()
        cam.open()
        self._camera = cam
        self._events = (o.out / "events.jsonl").open("w")
        if self.p.modalities.speech:  # the phrases every walk needs, synthesised before it starts
            for text in _fixed_phrases(self.p):
                try:
                    speech(text, self.p.speech_rate_wpm, self.p.voice)
                except SpeechUnavailable as exc:
                    self.notice(str(exc))
                    break
        self._t_start = time.perf_counter()
        cpu0 = time.process_time()
        outputs = threading.Thread(target=self._guard(self._outputs), name="outputs", daemon=True)
        if self.o.repeat_input is not None:
            threading.Thread(target=self._read_repeats, name="repeat", daemon=True).start()
        self._start("camera")
        self._start("model")
        outputs.start()
        try:
            self._guard(self._feedback)()
        except KeyboardInterrupt:
            self.event("info", "run", "interrupted (Ctrl-C)")
        finally:
            self.stop_event.set()
            outputs.join(10.0)
            for ths in self._threads.values():
                for th in ths:  # an abandoned one may stay blocked: no waiting for it
                    th.join(10.0 if th is ths[-1] else 0.1)
        self.cpu_s["process"] = time.process_time() - cpu0
        wall = time.perf_counter() - self._t_start
        summary = self._summary(wall)
        try:
            (o.out / "latency.json").write_text(json.dumps(summary, indent=1) + "\n")
        except OSError as exc:
            self._output_failed("latency.json", exc)
        with self._lock:
            events, self._events = self._events, None
        if events is not None:
            try:
                events.close()
            except OSError as exc:
                self._output_failed("events.jsonl", exc)
        return RunResult(o.out, self.cues, summary, self.notices)

    def stop(self) -> None:
        self.stop_event.set()

    def _guard(self, fn: Callable[[], None], name: str | None = None) -> Callable[[], None]:
        """A thread body that logs an unexpected exception and stops the run cleanly."""

        name = name or fn.__name__.strip("_")

        def body() -> None:
            t0 = time.thread_time()
            try:
                fn()
            except Exception as exc:
                self.event("error", name, f"stopped: {type(exc).__name__}: {exc}")
                self.stop_event.set()
            finally:
                with self._lock:
                    self.cpu_s[name] = self.cpu_s.get(name, 0.0) + time.thread_time() - t0

        return body

    def _cpu_per_frame(self, frames: int, wall_s: float) -> dict[str, float | None]:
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

    def _summary(self, wall_s: float) -> dict[str, Any]:
        c = self.counts
        processed = c["processed"]
        stages = {n: percentiles(v) for n, v in self.stages.ms.items()}
        kinds = {k[4:]: v for k, v in sorted(c.items()) if k.startswith("cue_")}
        return {
            "frames_captured": c["captured"],
            "frames_processed": processed,
            "wall_s": round(wall_s, 3),
            "session_s": round(self.duration_s, 3),
            "throughput_fps": round(processed / wall_s, 2) if wall_s > 0 else 0.0,
            "pacing": "fast (lossless, captured when the model takes the frame)"
            if self.o.fast
            else "real time (captured when the camera delivers; full queues drop the oldest)",
            "stages_ms": stages,
            "glass_to_cue_ms": percentiles(self.glass_to_cue),
            "lost_cues": self.lost_delays,
            "undelivered_cues": c["undelivered_cues"],
            "cues": len(self.cues),
            "cues_by_kind": kinds,
            "dropped": {
                "capture_queue": self.seg_q.dropped,
                "model_queue": self.fb_q.dropped,
                "overlay_queue": self.out_q.dropped,
            },
            "faults": {
                k: c[k]
                for k in (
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
            },
            "depth_only": {"checks": c["depth_checks"], "cues": c["depth_cues"]},
            "rgb_only_frames": c["rgb_only_frames"],
            "cpu_ms_per_frame": self._cpu_per_frame(processed, wall_s),
            "audio": {
                "live": self._live is not None,
                "device_latency_ms": self.audio_latency_ms,
            },
            "notices": self.notices,
        }


#: Said once when a camera without depth (RGB-only glasses) is guided from segmentation alone.
RGB_ONLY_NOTICE = (
    "RGB only: guiding from the segmentation on the ground plane (mounting height and gravity); "
    "obstacles are not detected without depth"
)


@functools.lru_cache(maxsize=4)
def _ground_depth(K: Intrinsics, gravity: tuple[float, ...], height_m: float) -> np.ndarray:
    """planner.ground_depth, once per camera, gravity (to 1e-4) and height: an RGB-only camera
    assumes one gravity for the whole walk, so it is not recomputed every frame."""
    out = ground_depth(K, np.array(gravity), height_m)
    out.flags.writeable = False
    return out


def _rgb_only_ground(f: Frame, seg: Any) -> Frame | None:
    """A frame from a camera without depth (meta "degraded" with a mount and gravity), its
    depth made from the ground plane for the pixels segmented as walkable or curb: the planner
    then finds the walkable bearing and the curbs of the curb class; everything else stays
    unseen, so obstacles end the free space where they hide the ground, but are not detected."""
    mount = f.meta.get("mount")
    if not (f.meta.get("degraded") and isinstance(mount, dict) and f.imu is not None):
        return None
    g = tuple(round(float(v), 4) for v in f.imu.gravity)
    ground = _ground_depth(f.intrinsics, g, float(mount["height_m"]))
    depth = np.where(seg.traversable | seg.curb, ground, np.float32(np.nan)).astype(np.float32)
    return dataclasses.replace(f, depth=depth)


def _drain(cam: Any) -> list[str]:
    """Frames a camera skipped by itself (replay skips unreadable files), taken from it."""
    problems = getattr(cam, "problems", None)
    if not isinstance(problems, list) or not problems:
        return []
    taken = list(problems)
    problems.clear()
    return taken


def _warm_up(segmenter: SegmenterLike) -> None:
    """A segmenter's own warm-up (the ONNX runtime's first runs are slow), if it has one."""
    warm = getattr(segmenter, "warm_up", None)
    if callable(warm):
        warm()


def _close_quietly(cam: Camera) -> None:
    with contextlib.suppress(Exception):
        cam.close()


def _frame_problem(f: Frame) -> str | None:
    """Why a delivered frame cannot be used (beyond what Frame itself checks), else None."""
    if f.color.size == 0:
        return "empty colour image"
    if np.isinf(f.depth).any():
        return "infinite depth values"
    if (f.depth < 0).any():
        return "negative depth"
    return None


def _fixed_phrases(p: FeedbackProfile) -> list[str]:
    words = [
        "stop",
        "perception back",
        "camera lost, stop and wait",
        "vision stopped, stop and wait",
        "no depth, stop and wait",
        LOST,
        "audio back",
    ]
    if p.modalities.haptics:
        words += ["vibration lost", "vibration back"]
    bearings = range(-45, 46, 5) if p.direction_style != "degrees" else range(-45, 46, 15)
    words += sorted({direction_words(float(b), p.direction_style) for b in bearings})
    return words


def _can_show(loop: LiveLoop) -> bool:
    """Whether `--show` can open a window; if not, one notice saying why."""
    import os

    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        loop.notice("--show: no display here (DISPLAY is not set); watch overlay.mp4 instead")
        return False
    try:
        cv2.namedWindow("assist")
        return True
    except cv2.error:
        loop.notice(
            "--show: this OpenCV has no window support (opencv-python-headless); "
            "pip install opencv-python for a window, or watch overlay.mp4"
        )
        return False


def format_summary(r: RunResult) -> str:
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
