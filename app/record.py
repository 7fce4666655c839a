"""Recording a camera into a walk folder: capture never waits for the disk.

The capture loop hands frames to a writer thread through a queue; the writer (WalkWriter) is
crash-safe, so a recorder killed mid-walk leaves every written frame readable. For a live source
a full queue (the disk cannot keep up) drops the frame and counts it; the count is reported.
"""

from __future__ import annotations

import errno
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from devices.camera import Camera, EndOfStream
from devices.frame import Frame
from devices.walk import CameraInfo, WalkError, WalkWriter


@dataclass
class RecordStats:
    frames: int = 0
    dropped: int = 0
    seconds: float = 0.0


class _Writer:
    """The walk's writer on its own thread, fed through a bounded queue; an error it meets
    (a full disk) is kept in `errors` for the capture loop to report."""

    def __init__(self, maxsize: int, open_writer: Callable[[], WalkWriter]) -> None:
        self.q: queue.Queue[Frame | None] = queue.Queue(maxsize=maxsize)
        self.errors: list[BaseException] = []
        self._open = open_writer
        self.thread = threading.Thread(target=self._loop, name="walk-writer", daemon=True)
        self.thread.start()

    def _loop(self) -> None:
        try:
            with self._open() as writer:
                while True:
                    item = self.q.get()
                    if item is None:
                        return
                    writer.write(item)
        except BaseException as exc:  # reported by the capture loop
            self.errors.append(exc)

    def offer(self, frame: Frame) -> bool:
        """Hand `frame` over if there is room now; False: the queue is full (dropped)."""
        try:
            self.q.put_nowait(frame)
            return True
        except queue.Full:
            return False

    def put(self, item: Frame | None) -> bool:
        """Hand `item` over, waiting while the queue is full, unless the writer has died."""
        while True:
            try:
                self.q.put(item, timeout=0.1)
                return True
            except queue.Full:
                if self.errors or not self.thread.is_alive():
                    return False

    def close(self) -> None:
        self.put(None)
        self.thread.join()


def record(
    camera: Camera,
    out: Path,
    camera_info: CameraInfo,
    fps: float,
    frames: int | None = None,
    seconds: float | None = None,
    labels: str | None = None,
    provenance: dict[str, object] | None = None,
    queue_frames: int = 90,
    progress: bool = True,
    drop_when_full: bool = True,
) -> RecordStats:
    """Record from an open camera until `frames`, `seconds`, the end of the source or Ctrl-C.

    drop_when_full: a live source cannot wait, so a full queue drops (and counts) the frame; a
    file or synthetic source read as fast as possible waits for the writer instead.
    """
    stats = RecordStats()
    first = camera.read()
    writer = _Writer(
        queue_frames,
        lambda: WalkWriter(
            out,
            intrinsics=first.intrinsics,
            fps=fps,
            camera=camera_info,
            labels=labels,
            provenance=provenance or {},
        ),
    )
    t0 = time.monotonic()
    bar = tqdm(total=frames, desc=f"record {out.name}", unit="frame", disable=not progress)
    frame: Frame | None = first
    try:
        while frame is not None and not writer.errors:
            if drop_when_full and not writer.offer(frame):
                stats.dropped += 1
            elif not drop_when_full and not writer.put(frame):
                break
            else:
                stats.frames += 1
            bar.update(1)
            if (frames is not None and stats.frames + stats.dropped >= frames) or (
                seconds is not None and time.monotonic() - t0 >= seconds
            ):
                break
            try:
                frame = camera.read()
            except EndOfStream:
                frame = None
    except KeyboardInterrupt:
        pass
    finally:
        bar.close()
        writer.close()
        stats.seconds = time.monotonic() - t0
    if writer.errors:
        exc = writer.errors[0]
        if isinstance(exc, OSError):  # a full disk, a lost drive: the frames before it stay
            why = "disk full" if exc.errno == errno.ENOSPC else (exc.strerror or str(exc))
            raise WalkError(
                f"{out}: recording stopped: {why}; the frames written before it are kept "
                f"(assist walk info {out})"
            ) from None
        raise exc
    return stats
