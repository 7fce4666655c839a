"""The segment stage: run the model on the newest frame, hand the result on; reload a failing model.

A model exception is logged and that frame goes on without masks (the watchdog then says
`vision stopped` if no usable scene follows); `model_reload_after` in a row reload the model,
with the one backoff, never reset: a model that keeps failing is reloaded ever more rarely.
Every (re)load is followed by the segmenter's own warm-up, so no walker waits on a cold model.

With a camera that matches stereo on the CPU, in real time (`adaptive`), a call that follows
one during which a new frame was delivered runs on the segmenter's calm session, whose threads
never spin (`Segmenter.add_calm_session`): the loop is then not keeping up with the camera, and
the next frame's matching runs beside the model; while the frames come after the model's call
ends, the calls run on the threads that spin within a run, the faster with the cores to
themselves (docs/cameras.md gives both measurements).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

from app.live.capture import put_end
from app.live.context import Stage, StageContext
from app.live.queues import DropQueue, Job
from devices.frame import Frame
from devices.recovery import Backoff


class SegmenterLike(Protocol):
    def segment(self, frame: Frame) -> Any: ...


@runtime_checkable
class CalmSegmenter(Protocol):
    """A segmenter with a second session whose threads never spin (`Segmenter`)."""

    calm: bool

    def add_calm_session(self) -> None: ...


def add_calm_session(segmenter: SegmenterLike) -> bool:
    """Give the segmenter its calm session if it can have one; whether it has."""
    if not isinstance(segmenter, CalmSegmenter):
        return False
    segmenter.add_calm_session()
    return True


class Segment(Stage):
    STAGE = "model"

    def __init__(
        self,
        open_segmenter: Callable[[], SegmenterLike],
        ctx: StageContext,
        *,
        inp: DropQueue[Job],
        out: DropQueue[Job],
    ) -> None:
        self.open_segmenter = open_segmenter
        super().__init__(ctx)
        self.inp = inp
        self.out = out
        self.segmenter: SegmenterLike | None = None  # a loaded model for the first generation
        self.adaptive = False  # calm calls after a call that a new frame overlapped

    def run(self, gen: int) -> None:
        """Segment until the source ends, the run stops or this generation is abandoned."""
        segmenter, self.segmenter = self.segmenter, None
        failures = 0
        reload = Backoff(self.config.backoff_s)
        overlapped = False  # a frame was delivered during the last call

        def current() -> bool:
            return self.sup.current(self.STAGE, gen)

        while current():
            job = self.inp.get(self.config.tick_s)
            if job is None:
                if self.stop.is_set():
                    break
                continue
            if job.frame is None:
                put_end(self.out, self.fast, self.stop)
                return
            now = self.clock.now()
            if job.cap is None:  # --fast replay: captured when the model takes it
                job.cap = now
                self.watch.last_frame = now
            job.seg0 = now
            if segmenter is None and reload.due(now):
                segmenter = self._load(gen, reload, now)
                if not current():
                    return  # abandoned while it loaded: a new thread took over
            if segmenter is None:
                job.error = f"model unavailable: {self.watch.model_down}"
            else:
                try:
                    if self.adaptive and isinstance(segmenter, CalmSegmenter):
                        segmenter.calm = overlapped
                        self.report.counts["model_calm_calls"] += overlapped
                    delivered = self.report.counts["captured"]
                    t0 = self.clock.now()
                    with self.sup.watched(self.STAGE, gen, "segment()"):
                        job.seg = segmenter.segment(job.frame)
                    overlapped = self.report.counts["captured"] != delivered
                    if not current():
                        return  # abandoned while it ran: a new thread with a new model took over
                    self.watch.model_s.append(self.clock.now() - t0)
                    failures = 0
                    self.watch.model_down = None
                except Exception as exc:  # never let one frame take the loop down
                    if not current():
                        return
                    failures += 1
                    if self._failed(job, exc, failures):
                        segmenter, failures = None, 0
                        reload.failed(self.clock.now())
            job.seg1 = self.clock.now()
            if job.seg is not None:
                self.watch.last_seg = job.seg1
            if self.fast:
                if not self.out.put_wait(job, self.stop):
                    break
            else:
                self.out.put(job)

    def _load(self, gen: int, reload: Backoff, now: float) -> SegmenterLike | None:
        try:
            with self.sup.watched(self.STAGE, gen, "load"):
                segmenter = self.open_segmenter()
                warm_up(segmenter)
                if self.adaptive:
                    add_calm_session(segmenter)
        except Exception as exc:
            if self.sup.current(self.STAGE, gen):
                wait = reload.failed(now)
                self.watch.model_down = str(exc)
                self.report.event(
                    "error", "model", f"cannot load ({exc}); retrying in {wait:.1f} s"
                )
            return None
        if self.sup.current(self.STAGE, gen):
            if reload.failures:
                self.report.event("info", "model", "reloaded")
            self.watch.model_down = None
        return segmenter

    def _failed(self, job: Job, exc: Exception, failures: int) -> bool:
        """A failed model call: counted, logged (the first three, then every 50th); whether
        the model is to be reloaded."""
        assert job.frame is not None
        self.report.counts["model_errors"] += 1
        job.error = f"{type(exc).__name__}: {exc}"
        self.watch.model_down = job.error
        if failures <= 3 or failures % 50 == 0:
            self.report.event("error", "model", f"frame {job.frame.index}: {job.error}")
        if failures < self.config.model_reload_after:
            return False
        self.report.counts["model_reloads"] += 1
        return True


def warm_up(segmenter: SegmenterLike) -> None:
    """A segmenter's own warm-up (the ONNX runtime's first runs are slow), if it has one."""
    warm = getattr(segmenter, "warm_up", None)
    if callable(warm):
        warm()
