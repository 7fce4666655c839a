"""Pictures of a walk for people: colour | depth | labels side by side, as a video or a sheet."""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from devices.frame import Frame
from devices.labels import LabelSet
from devices.schema import ConfigError

VIEW_SUFFIXES = (".mp4", ".avi", ".png", ".jpg", ".jpeg")


def depth_image(depth: np.ndarray, max_m: float = 12.0) -> np.ndarray:
    """float32 metres (NaN invalid) -> RGB turbo colour map, invalid black."""
    valid = np.isfinite(depth)
    scaled = np.clip(np.nan_to_num(depth, nan=0.0) / max_m * 255.0, 0, 255).astype(np.uint8)
    rgb = cv2.cvtColor(cv2.applyColorMap(scaled, cv2.COLORMAP_TURBO), cv2.COLOR_BGR2RGB)
    rgb[~valid] = 0
    return rgb


def panel(frame: Frame, labels: LabelSet | None, max_m: float = 12.0) -> np.ndarray:
    """One RGB row: colour, depth and (if present) labels, with a caption."""
    tiles = [frame.color, depth_image(frame.depth, max_m)]
    if frame.labels is not None and labels is not None:
        tiles.append(labels.colorize(frame.labels))
    row = np.hstack(tiles)
    text = f"frame {frame.index}  t={frame.t_s:.2f}s"
    scale = max(0.35, frame.color.shape[1] / 900)
    for color, thick in (((0, 0, 0), 3), ((255, 255, 255), 1)):
        cv2.putText(
            row,
            text,
            (6, int(18 * scale / 0.45)),
            cv2.FONT_HERSHEY_SIMPLEX,
            scale,
            color,
            thick,
            cv2.LINE_AA,
        )
    return row


def legend(labels: LabelSet, width: int) -> np.ndarray:
    """A strip naming the label colours."""
    h = 22
    strip = np.full((h, width, 3), 255, np.uint8)
    x = 6
    for c in labels.classes:
        cv2.rectangle(strip, (x, 5), (x + 12, 17), tuple(int(v) for v in c.color), -1)
        cv2.putText(
            strip, c.name, (x + 16, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA
        )
        x += 22 + 8 * len(c.name)
        if x > width - 60:
            break
    return strip


def overlay_image(
    f: Any,
    trav: np.ndarray,
    curb: np.ndarray,
    obst: np.ndarray,
    bearing: float | None,
    caption: str,
    state: str,
) -> np.ndarray:
    """One frame of the overlay video (`assist run`, `profile try`): the walkable, curb and
    obstacle masks over the colour image, the walkable bearing as an arrow, the depth as an
    inset, the scheduler's state and the current cue's caption as text."""
    img: np.ndarray = np.array(f.color, np.uint8)
    for mask, col in ((trav, (0, 200, 0)), (curb, (255, 160, 0)), (obst, (230, 30, 30))):
        # 55 % of the image and 45 % of the mask's colour where the mask is, in uint8 whole-plane
        # OpenCV calls (about 0.3 ms a mask at 448x250; float32 with masked indexing took 7 ms)
        tinted = cv2.add(cv2.convertScaleAbs(img, alpha=0.55), (*(0.45 * c for c in col), 0.0))
        img = cv2.copyTo(tinted, np.ascontiguousarray(mask, np.uint8), img)
    h, w = img.shape[:2]
    if bearing is not None:
        base = (w // 2, h - 8)
        tip = (
            int(base[0] + 0.35 * h * math.sin(math.radians(bearing))),
            int(base[1] - 0.35 * h * math.cos(math.radians(bearing))),
        )
        cv2.arrowedLine(img, base, tip, (255, 255, 255), 3, cv2.LINE_AA, tipLength=0.25)
        cv2.arrowedLine(img, base, tip, (0, 120, 255), 1, cv2.LINE_AA, tipLength=0.25)
    small = depth_image(cv2.resize(f.depth, (w // 4, h // 4), interpolation=cv2.INTER_NEAREST))
    img[: small.shape[0], w - small.shape[1] :] = small
    scale = max(0.4, w / 800)
    for text, y in ((state, int(18 * scale / 0.45)), (caption, h - int(40 * scale / 0.45))):
        if text:
            cv2.putText(
                img, text, (8, y), cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 3, cv2.LINE_AA
            )
            cv2.putText(
                img, text, (8, y), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA
            )
    return img


#: OpenCV's codec for each video suffix this product writes.
FOURCC = {".mp4": "mp4v", ".webm": "VP80", ".avi": "MJPG"}


class VideoOut:
    """A video file opened at the first frame's size (RGB frames in, written as BGR); a suffix
    or codec OpenCV cannot write is a ValueError naming the file."""

    def __init__(self, path: Path, fps: float) -> None:
        self.path, self.fps = Path(path), fps
        self._writer: Any = None

    def write(self, rgb: np.ndarray, times: int = 1) -> None:
        """The frame, `times` times (a frame held over dropped ones keeps video and sound in
        step)."""
        if self._writer is None:
            code = FOURCC.get(self.path.suffix.lower())
            w = (
                None
                if code is None
                else cv2.VideoWriter(
                    str(self.path),
                    cv2.VideoWriter.fourcc(*code),
                    self.fps,
                    (rgb.shape[1], rgb.shape[0]),
                )
            )
            if w is None or not w.isOpened():
                raise ValueError(
                    f"{self.path}: OpenCV cannot write this video type; use {', '.join(FOURCC)}"
                )
            self._writer = w
        bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
        for _ in range(times):
            self._writer.write(bgr)

    def close(self) -> None:
        if self._writer is not None:
            self._writer.release()
            self._writer = None


def write_view(
    frames: Iterable[Frame],
    out: Path,
    labels: LabelSet | None,
    fps: float,
    count: int,
    sheet_rows: int = 6,
) -> int:
    """A video (.mp4/.avi) of every frame, or a contact sheet (.png/.jpg) of `sheet_rows` frames.
    Any other suffix is a ConfigError before anything is read or written."""
    if out.suffix.lower() not in VIEW_SUFFIXES:
        raise ConfigError(
            f"{out}: cannot write a '{out.suffix or 'suffix-less'}' file; "
            f"use {', '.join(VIEW_SUFFIXES)}"
        )
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix.lower() in (".png", ".jpg", ".jpeg"):
        picks = set(
            np.linspace(0, max(count - 1, 0), min(sheet_rows, count)).round().astype(int).tolist()
        )
        rows = [panel(f, labels) for k, f in enumerate(frames) if k in picks]
        if not rows:
            raise ValueError("the walk has no readable frames to show")
        sheet = np.vstack(rows)
        if labels is not None:
            sheet = np.vstack([sheet, legend(labels, sheet.shape[1])])
        cv2.imwrite(str(out), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
        return len(rows)
    video = VideoOut(out, fps)
    n = 0
    try:
        for f in frames:
            video.write(panel(f, labels))
            n += 1
    finally:
        video.close()
    return n
