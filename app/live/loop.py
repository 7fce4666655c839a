"""`LiveLoop`: the stages of `assist run` wired together, and the feedback thread's tick.

The feedback thread takes each segmented frame (`Guidance.frame`), the newest frame's depth
(`Guidance.depth_check`) and the repeat button's presses, and at least every `tick_s` is the
watchdog: a call blocked too long is abandoned (`Supervisor.unstick`), nothing usable for the
watchdog's limit is said as `lost` (`watch_tick`), and the sound card and the vibration device
are checked (`Channels.check`). Nothing here raises mid-walk: every failure is caught, logged
to `events.jsonl` and stderr, counted in `latency.json`, and the loop goes on.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable
from typing import Any

from tqdm import tqdm

from app.live.capture import Capture, close_quietly
from app.live.config import RunOptions
from app.live.context import StageContext
from app.live.cpus import CpuPlan, pin_threads
from app.live.guidance import Guidance, watch_tick
from app.live.health import Channels
from app.live.model import Segment, SegmenterLike, add_calm_session, warm_up
from app.live.outputs import Outputs, OverlayItem
from app.live.queues import DropQueue, Job
from app.live.report import Report, RunResult
from app.live.supervisor import Supervisor
from app.live.watchdog import Watchdog
from devices.camera import Camera
from feedback.audio import SpeechUnavailable, speech
from feedback.planner import warm_up as warm_up_planner
from feedback.profile import FeedbackProfile
from feedback.scheduler import LOST, Cue, direction_words


class LiveLoop:
    """One run of the live loop. `run()` blocks until the source ends, `frames` or `stop()`."""

    def __init__(
        self,
        open_camera: Callable[[], Camera],
        open_segmenter: Callable[[], SegmenterLike],
        opts: RunOptions,
    ) -> None:
        self.o = opts
        self.p = opts.profile
        self.clock = opts.clock
        cfg = opts.config
        self.stop_event = threading.Event()
        depth = 2 if opts.fast else 1
        clock = self.clock
        self.seg_q: DropQueue[Job] = DropQueue(depth, clock)
        self.fb_q: DropQueue[Job] = DropQueue(depth, clock)
        self.out_q: DropQueue[OverlayItem] = DropQueue(32, clock)
        # new frames, for their depth-only check
        self.depth_q: DropQueue[Job] = DropQueue(1, clock)
        # "say that again" presses not yet served
        self.repeats: DropQueue[int] = DropQueue(4, clock)
        self.report = Report(self.clock)
        # when the camera and the model last delivered, and why either is down
        self.watch = Watchdog(cfg.watchdog, fast=opts.fast)
        self.sup = Supervisor(cfg, self.clock, self.report, self.stop_event)
        ctx = StageContext(
            cfg, self.clock, self.report, self.watch, self.sup, self.stop_event, opts.fast
        )
        self.capture = Capture(
            open_camera, ctx, out=self.seg_q, depth_out=self.depth_q, wake=self.fb_q
        )
        self.segment = Segment(open_segmenter, ctx, inp=self.seg_q, out=self.fb_q)
        self.sup.add("camera", self.capture.run, "capture", "reopening")
        self.sup.add("model", self.segment.run, "segment", "reloading")
        self.outputs = Outputs(opts, self.report, self.out_q, self.stop_event)
        self.guidance: Guidance | None = None  # made by the feedback thread
        self.channels: Channels | None = None
        self.duration_s = 0.0

    @property
    def t_start(self) -> float:
        """Clock time when the run started: session time (cues' `t_s`) counts from here."""
        return self.report.t_start

    @property
    def counts(self) -> Any:
        return self.report.counts

    # -- the feedback thread ---------------------------------------------------------------

    def _feedback(self) -> None:
        o = self.o
        self.channels = channels = Channels(o, self.report, self._session_now)
        self.guidance = g = Guidance(
            o, self.report, channels, self.out_q, (o.out / "cues.jsonl").open("w")
        )
        bar = tqdm(
            total=o.frames or o.total_frames,
            desc="assist run",
            unit="frame",
            disable=not o.progress,
        )
        try:
            while True:
                job = self.fb_q.get(o.config.tick_s)
                if (job is not None and job.frame is None) or self.stop_event.is_set():
                    break  # the end of the source, or enough frames, or stop()
                self._tick(g, channels, job, bar)
        finally:
            bar.close()
            self.stop_event.set()
            self.report.audio_latency_ms = channels.close(g.t_session)
            g.close()
            self.duration_s = g.t_session

    def _tick(self, g: Guidance, channels: Channels, job: Job | None, bar: tqdm) -> None:
        now = self.clock.now()
        o, report = self.o, self.report
        new: list[Cue] = []
        if job is not None:
            try:
                new = g.frame(job, now, self.watch)
                bar.update(1)
                channels.wav.advance(max(0.0, g.t_session - 1.0))
                if o.frames is not None and report.counts["processed"] >= o.frames:
                    self.stop_event.set()
            except Exception as exc:  # a bug or a malformed frame: log it, go on
                self._feedback_error("", exc)
        # a new frame's depth alone, against the last full frame's ground plane: close
        # obstacles and drop-offs are cued before (or without) the model's result
        dj = self.depth_q.get(0.0)
        if dj is not None:
            try:
                g.depth_check(dj, now)
            except Exception as exc:  # a malformed frame: log it, go on
                self._feedback_error("depth check: ", exc)
        if self.repeats.get(0.0) is not None:
            g.repeat()
        self._unstick(now)
        busy = bool(new) or len(self.fb_q) > 0  # a result just came: plan it before judging
        watch_tick(g, self.watch, self.sup, now, self.t_start, busy)
        channels.check(now, g.alert)

    def _unstick(self, now: float) -> None:
        """A camera or model call blocked too long is abandoned (the stage restarted): the
        camera is also closed from the side, which unblocks some SDKs. Announced as `camera
        lost` / `vision stopped` by the watchdog."""
        cam = self.sup.unstick("camera", now)
        if cam is not None:
            self.watch.camera_down = cam.why
            threading.Thread(target=close_quietly, args=(cam.call.device,), daemon=True).start()
        model = self.sup.unstick("model", now, self.watch.model_s)
        if model is not None:
            self.watch.model_down = model.why

    def _feedback_error(self, what: str, exc: Exception) -> None:
        """A bug or a malformed frame in the feedback stage: counted, the first three logged."""
        counts = self.report.counts
        counts["feedback_errors"] += 1
        if counts["feedback_errors"] <= 3:
            self.report.event("error", "feedback", f"{what}{type(exc).__name__}: {exc}")

    def _session_now(self) -> float:
        if self.guidance is not None:
            return self.guidance.session_now()
        return 0.0 if self.o.fast else self.clock.now() - self.t_start

    def _read_repeats(self) -> None:
        """Count the pedestrian's repeat presses (lines of `repeat_input`) until it ends."""
        try:
            for _line in self.o.repeat_input:
                self.repeats.put(1)
                if self.stop_event.is_set():
                    return
        except (OSError, ValueError):  # the terminal went away: no more presses
            return

    # -- run -------------------------------------------------------------------------------

    def run(self) -> RunResult:
        """Run the walk; the calling thread is one of the clock's threads meanwhile."""
        with self.clock.member():
            return self._run()

    def _run(self) -> RunResult:
        o = self.o
        report = self.report
        o.out.mkdir(parents=True, exist_ok=True)
        # a camera or model that cannot start is a clear error now, not a retry loop
        self.segment.segmenter = segmenter = self.segment.open_segmenter()
        warm_up(segmenter)  # the first frames are not the slow ones
        warm_up_planner()  # nor is the planner's first call (numpy's own imports on first use)
        report.open_events((o.out / "events.jsonl").open("w"))  # before any notice is said
        self._say_fixed_phrases()
        # opened last, just before capture starts: a camera streams from open(), and frames
        # waiting while the walk was prepared would reach the walker late
        cam = self.capture.open_camera()
        if cam.cpu_stereo and not o.fast:  # its matching may run beside the model
            self.segment.adaptive = add_calm_session(segmenter)
        cpus = self._pin_threads(cam)
        try:
            cam.open()
        except BaseException:
            if cpus is not None:
                cpus.release()
            raise
        self.capture.camera = cam
        report.t_start = self.clock.now()
        cpu0 = time.process_time()
        if o.repeat_input is not None:
            # not one of the clock's threads: it blocks on the terminal, outside the clock
            threading.Thread(target=self._read_repeats, name="repeat", daemon=True).start()
        self.sup.start("camera")
        self.sup.start("model")
        outputs = self.clock.spawn(self.sup.guard(self.outputs.run, "outputs"), "outputs")
        try:
            self.sup.guard(self._feedback, "feedback")()
        except KeyboardInterrupt:
            report.event("info", "run", "interrupted (Ctrl-C)")
        finally:
            self.stop_event.set()
            self.clock.join(outputs, 10.0)
            self.sup.join(10.0)
            if cpus is not None:
                cpus.release()
        report.cpu_s["process"] = time.process_time() - cpu0
        summary = self._summary(self.clock.now() - report.t_start)
        try:
            (o.out / "latency.json").write_text(json.dumps(summary, indent=1) + "\n")
        except OSError as exc:
            report.output_failed("latency.json", exc)
        report.close_events()
        return RunResult(o.out, self.cues, summary, report.notices)

    @property
    def cues(self) -> list[Cue]:
        return self.guidance.cues if self.guidance is not None else []

    def stop(self) -> None:
        self.stop_event.set()

    def _pin_threads(self, cam: Camera) -> CpuPlan | None:
        """For a camera that matches stereo on the CPU, in real time: the capture thread's
        core and OpenCV's workers' (`app.live.cpus`), said in events.jsonl; None when nothing
        is pinned. Other cameras leave every thread to the operating system: pinning was
        measured to help only the stereo backends (docs/cameras.md)."""
        if self.o.fast or not self.o.pin_threads or not cam.cpu_stereo:
            return None
        plan = pin_threads()
        self.report.event("info", "threads", plan if isinstance(plan, str) else plan.describe())
        self.capture.cpus = None if isinstance(plan, str) else plan
        return self.capture.cpus

    def _say_fixed_phrases(self) -> None:
        """The phrases every walk needs, synthesised before it starts."""
        if not self.p.modalities.speech:
            return
        for text in fixed_phrases(self.p):
            try:
                speech(text, self.p.speech_rate_wpm, self.p.voice)
            except SpeechUnavailable as exc:
                self.report.notice(str(exc))
                return

    def _summary(self, wall_s: float) -> dict[str, Any]:
        return self.report.summary(
            wall_s,
            self.duration_s,
            self.o.fast,
            self.cues,
            dropped={
                "capture_queue": self.seg_q.dropped,
                "model_queue": self.fb_q.dropped,
                "overlay_queue": self.out_q.dropped,
            },
            audio={
                "live": self.channels is not None and self.channels.live is not None,
                "device_latency_ms": self.report.audio_latency_ms,
            },
        )


def fixed_phrases(p: FeedbackProfile) -> list[str]:
    """Every phrase a walk may need at once (lost, back, directions), for the speech cache."""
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
