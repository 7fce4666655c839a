"""The capture stage: read the camera, stamp each frame, hand it on; reopen a lost camera.

Each frame is stamped when the camera delivers it, less the time its backend says passed since
its image arrived (a stereo backend's matching, `meta["stereo_ms"]`, and for a video played in
real time any wait of a frame read late, `meta["since_image_ms"]`), so glass-to-cue counts
that stage too. A full queue drops its oldest frame, so
capture never waits and the model always gets the newest view; the depth-only check gets every
frame. For `--fast` replay there is no glass to keep up with: the replay is read ahead
losslessly and a frame counts as captured when the model takes it.

A corrupt frame is skipped (counted, logged) and the camera kept; a failed open or read
(unplugged, timed out, an SDK error) marks the camera down for the watchdog and the camera is
reopened with the one backoff (`devices.recovery.Backoff`).
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable
from typing import Any

import numpy as np

from app.live.context import Stage, StageContext
from app.live.cpus import CpuPlan
from app.live.queues import DropQueue, Job
from devices.camera import Camera, EndOfStream
from devices.frame import Frame, FrameError
from devices.recovery import Backoff
from devices.walk import WalkError


def _backend_s(frame: Frame) -> float:
    """Seconds from `frame`'s image arriving to its delivery, as its backend says: the time
    since the image arrived (`meta["since_image_ms"]`, which counts a late read's wait), else
    the time computing it (`meta["stereo_ms"]`), else 0."""
    for key in ("since_image_ms", "stereo_ms"):
        ms = frame.meta.get(key)
        if isinstance(ms, (int, float)) and 0 < ms < 10_000:
            return float(ms) / 1000.0
    return 0.0


class Capture(Stage):
    STAGE = "camera"

    def __init__(
        self,
        open_camera: Callable[[], Camera],
        ctx: StageContext,
        *,
        out: DropQueue[Job],
        depth_out: DropQueue[Job],
        wake: DropQueue[Job],
    ) -> None:
        self.open_camera = open_camera
        super().__init__(ctx)
        self.out = out  # to the model
        self.depth_out = depth_out  # to the depth-only check
        self.wake = wake  # the feedback thread's queue, woken for each new frame
        self.camera: Camera | None = None  # an open camera for the first generation to use
        self.cpus: CpuPlan | None = None  # where this thread runs, in real time

    def run(self, gen: int) -> None:
        """Capture until the source ends, the run stops or this generation is abandoned."""
        cam, self.camera = self.camera, None
        retry = Backoff(self.config.backoff_s)
        t0_ns: int | None = None
        if self.cpus is not None:
            with contextlib.suppress(OSError):  # the core was taken from the process meanwhile
                self.cpus.pin_capture()
        while not self.stop.is_set() and self.sup.current(self.STAGE, gen):
            if cam is None:
                cam = self._open(gen, retry)
                if cam is None:
                    if not self.sup.current(self.STAGE, gen):
                        return
                    continue
            try:
                with self.sup.watched(self.STAGE, gen, "read()", cam):
                    frame = cam.read()
                if not self.sup.current(self.STAGE, gen):  # abandoned while blocked
                    close_quietly(cam)
                    return
            except EndOfStream:
                self._skipped_by_camera(cam)
                break
            except (FrameError, WalkError) as exc:  # one bad frame: skip it, keep the camera
                self._corrupt(f"corrupt frame skipped ({exc})")
                continue
            except Exception as exc:  # disconnected, timed out, SDK failure: reopen
                if not self.sup.current(self.STAGE, gen):
                    return
                self.report.counts["camera_errors"] += 1
                self.watch.camera_down = f"{type(exc).__name__}: {exc}"
                self.report.event("error", "camera", f"read failed ({exc}); reopening")
                close_quietly(cam)
                cam = None
                retry.reset()
                self.clock.wait(self.stop, retry.failed(self.clock.now()))
                continue
            self._skipped_by_camera(cam)
            problem = frame_problem(frame)
            if problem is not None:
                self._corrupt(f"corrupt frame {frame.index} skipped ({problem})")
                continue
            t0_ns = frame.t_ns if t0_ns is None else t0_ns
            if not self._deliver(frame, t0_ns):
                break
        if not self.sup.current(self.STAGE, gen):
            return  # abandoned: the thread that took over ends the stream
        if cam is not None:
            close_quietly(cam)
        put_end(self.out, self.fast, self.stop)

    def _open(self, gen: int, retry: Backoff) -> Camera | None:
        """A newly opened camera, or None after a failure (and its backoff wait)."""
        cam: Camera | None = None
        try:
            cam = self.open_camera()
            with self.sup.watched(self.STAGE, gen, "open()", cam):
                cam.open()
            if not self.sup.current(self.STAGE, gen):  # abandoned while it opened
                close_quietly(cam)
                return None
            attempts = retry.reset()
            if attempts:
                self.report.event("info", "camera", f"reopened after {attempts} attempt(s)")
                self.report.counts["camera_reopens"] += 1
            return cam
        except Exception as exc:  # any SDK error: try again later
            if not self.sup.current(self.STAGE, gen):
                return None
            wait = retry.failed(self.clock.now())
            self.watch.camera_down = f"{type(exc).__name__}: {exc}"
            self.report.event("error", "camera", f"cannot open ({exc}); retrying in {wait:.1f} s")
            self.clock.wait(self.stop, wait)
            return None

    def _deliver(self, frame: Frame, t0_ns: int) -> bool:
        """Hand a good frame on; False when the run stopped while `--fast` waited for room."""
        self.watch.camera_down = None
        self.report.counts["captured"] += 1
        if self.fast:
            return self.out.put_wait(Job(frame, t_s=(frame.t_ns - t0_ns) * 1e-9), self.stop)
        now = self.clock.now()
        self.watch.last_frame = now
        cap = now - _backend_s(frame)
        job = Job(frame, t_s=now - self.report.t_start, cap=cap)
        self.out.put(job)
        self.depth_out.put(job)  # its depth is checked at once, whatever the model's pace
        self.wake.wake()
        return True

    def _corrupt(self, message: str) -> None:
        self.report.counts["corrupt_frames"] += 1
        self.report.event("warning", "camera", message)

    def _skipped_by_camera(self, cam: Any) -> None:
        """Count and log the frames the camera skipped itself (replay skips unreadable files),
        as the loop's own skips are."""
        problems = getattr(cam, "problems", None)
        if not isinstance(problems, list) or not problems:
            return
        taken = list(problems)
        problems.clear()
        for problem in taken:
            self._corrupt(f"corrupt frame skipped ({problem})")


def put_end(q: DropQueue[Job], fast: bool, stop: threading.Event) -> None:
    """The end of a finite source, passed down the loop."""
    if fast:
        q.put_wait(Job(None), stop)
    else:
        q.put(Job(None))


def close_quietly(cam: Camera) -> None:
    with contextlib.suppress(Exception):
        cam.close()


def frame_problem(f: Frame) -> str | None:
    """Why a delivered frame cannot be used (beyond what Frame itself checks), else None."""
    if f.color.size == 0:
        return "empty colour image"
    if np.isinf(f.depth).any():
        return "infinite depth values"
    if (f.depth < 0).any():
        return "negative depth"
    return None
