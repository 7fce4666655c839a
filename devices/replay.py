"""Replay of a recorded walk (folder or rosbag2/MCAP) as a camera backend."""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Protocol

from devices.camera import Camera, CameraError, EndOfStream
from devices.frame import Frame, Intrinsics
from devices.walk import Walk, WalkError, WalkMeta

log = logging.getLogger(__name__)


class FrameSource(Protocol):
    """What replay needs of a recording: random access to frames and their metadata."""

    meta: WalkMeta
    t_ns: list[int]

    def __len__(self) -> int: ...

    def frame(self, index: int, labels: bool = True) -> Frame: ...

    @property
    def intrinsics(self) -> Intrinsics: ...


def open_recording(path: Path | str) -> FrameSource:
    """A walk folder, a rosbag2 folder with MCAP storage, or a bare .mcap file."""
    path = Path(path)
    if path.suffix == ".mcap" or (path.is_dir() and (path / "metadata.yaml").exists()):
        from devices.rosbag import McapWalk

        return McapWalk.open(path)
    return Walk.open(path)


class ReplayCamera(Camera):
    """Plays a recording back. Unreadable frames are skipped with a warning, never fatal.

    realtime: pace frames by their timestamps (else as fast as possible).
    loop: start again at the end; indices and timestamps keep increasing.
    labels: read the walk's label images too, if it has them (the live loop does not need them).
    """

    name = "replay"

    def __init__(
        self, walk: Path | str, realtime: bool = False, loop: bool = False, labels: bool = True
    ) -> None:
        self.path = Path(walk)
        self.labels = labels
        self.realtime = realtime
        self.loop = loop
        self.source: FrameSource | None = None
        self.problems: list[str] = []
        self._pos = 0
        self._emitted = 0
        self._offset_ns = 0
        self._clock0: float | None = None

    def open(self) -> None:
        try:
            self.source = open_recording(self.path)
        except WalkError as exc:
            raise CameraError(str(exc)) from None
        if len(self.source) == 0:
            raise CameraError(f"{self.path}: the recording has no frames")
        self._pos, self._emitted, self._offset_ns, self._clock0 = 0, 0, 0, None

    @property
    def intrinsics(self) -> Intrinsics:
        if self.source is None:
            raise CameraError("replay camera is not open")
        return self.source.intrinsics

    def read(self) -> Frame:
        src = self.source
        if src is None:
            raise CameraError("replay camera is not open; call open() first")
        for _ in range(len(src) + 1):
            if self._pos >= len(src):
                if not self.loop:
                    raise EndOfStream(f"{self.path}: end of recording")
                span = src.t_ns[-1] - src.t_ns[0]
                self._offset_ns += span + int(1e9 / max(src.meta.fps, 1e-3))
                self._pos = 0
            k = self._pos
            self._pos += 1
            try:
                frame = src.frame(k, labels=self.labels)
            except WalkError as exc:
                self.problems.append(str(exc))
                log.warning("skipping frame: %s", exc)
                continue
            frame.t_ns += self._offset_ns - src.t_ns[0]
            frame.meta["walk_index"] = k
            frame.index = self._emitted
            self._emitted += 1
            if self.realtime:
                self._pace(frame.t_ns)
            return frame
        raise CameraError(f"{self.path}: no readable frame in the recording")

    def _pace(self, t_ns: int) -> None:
        now = time.monotonic()
        if self._clock0 is None:
            self._clock0 = now - t_ns * 1e-9
        delay = self._clock0 + t_ns * 1e-9 - now
        if delay > 0:
            time.sleep(delay)

    def close(self) -> None:
        self.source = None
