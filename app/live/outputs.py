"""The outputs stage, off the cue path: the overlay video, the recorded walk (`--record`) and the
window (`--show`). Its queue is bounded and drops the oldest overlay frame when full (counted),
so drawing never delays a cue; a frame that cannot be drawn or written is logged and skipped.
"""

from __future__ import annotations

import os
import sys
import threading

import cv2
import numpy as np

from app.live.config import RunOptions
from app.live.queues import DropQueue, Job
from app.live.report import Report
from app.viewer import VideoOut, overlay_image
from devices.walk import CameraInfo, WalkWriter
from feedback.planner import Scene

OverlayItem = tuple[Job, Scene | None, str, str]  # the job, its scene, caption, scheduler state


class Outputs:
    def __init__(
        self,
        opts: RunOptions,
        report: Report,
        inp: DropQueue[OverlayItem],
        stop: threading.Event,
    ) -> None:
        self.o = opts
        self.report = report
        self.inp = inp
        self.stop = stop
        self._video = VideoOut(opts.out / "overlay.mp4", opts.fps) if opts.video else None
        self._writer: WalkWriter | None = None
        self._last_t: float | None = None

    def run(self) -> None:
        """Draw and write each overlay item until the run stops and the queue is empty."""
        show = self.o.show and can_show(self.report)
        while True:
            item = self.inp.get(self.o.config.tick_s)
            if item is None:
                if self.stop.is_set() and len(self.inp) == 0:
                    break
                continue
            try:
                self._one(item, show)
            except Exception as exc:
                self.report.event("error", "outputs", str(exc))
        if self._video is not None:
            self._video.close()
        if self._writer is not None:
            self._writer.close()

    def _one(self, item: OverlayItem, show: bool) -> None:
        o = self.o
        job, scene, caption, state = item
        f = job.frame
        assert f is not None
        if o.record:
            if self._writer is None:
                self._writer = WalkWriter(
                    o.out / "walk",
                    intrinsics=f.intrinsics,
                    fps=o.fps,
                    camera=o.camera_info or CameraInfo(profile="unknown", model="unknown"),
                    provenance={"tool": "assist run --record"},
                    overwrite=o.overwrite,
                )
            self._writer.write(f)
        if not (o.video or show):
            return
        seg = job.seg
        none = np.zeros(f.depth.shape, bool)
        img = overlay_image(
            f,
            seg.traversable if seg is not None else none,
            seg.curb if seg is not None else none,
            seg.obstacle if seg is not None else none,
            scene.best_bearing_deg if scene is not None and scene.ok else None,
            caption,
            state,
        )
        if self._video is not None:
            # keep the video in step with the audio: repeat a frame over dropped ones
            fps, last = self.o.fps, self._last_t
            repeats = 1 if last is None else max(1, round((job.t_s - last) * fps))
            self._video.write(img, min(repeats, int(2 * fps)))
            self._last_t = job.t_s
        if show:
            cv2.imshow("assist", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
            cv2.waitKey(1)


def can_show(report: Report) -> bool:
    """Whether `--show` can open a window; if not, one notice saying why."""
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        report.notice("--show: no display here (DISPLAY is not set); watch overlay.mp4 instead")
        return False
    try:
        cv2.namedWindow("assist")
        return True
    except cv2.error:
        report.notice(
            "--show: this OpenCV has no window support (opencv-python-headless); "
            "pip install opencv-python for a window, or watch overlay.mp4"
        )
        return False
