"""The one frame type that flows from every camera backend to segmentation and feedback.

Camera coordinates follow OpenCV: x right, y down, z forward (metres). Pixel (u, v) has its
centre at image coordinates (u, v), so a ray is ((u - cx) / fx, (v - cy) / fy, 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

#: Depth stored on disk is uint16 millimetres; 0 means invalid.
DEPTH_MM_MAX = 65535


class FrameError(ValueError):
    """A frame's arrays do not agree with each other or with its intrinsics."""


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of the colour image (depth is aligned to it)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_fov(cls, width: int, height: int, hfov_deg: float, vfov_deg: float) -> Intrinsics:
        """Intrinsics of an undistorted image with the given horizontal and vertical FOV."""
        fx = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
        fy = (height / 2.0) / math.tan(math.radians(vfov_deg) / 2.0)
        return cls(width, height, fx, fy, (width - 1) / 2.0, (height - 1) / 2.0)

    def scaled(self, width: int, height: int) -> Intrinsics:
        """The intrinsics of this image resized to width x height (pixel centres kept)."""
        sx, sy = width / self.width, height / self.height
        return Intrinsics(
            width,
            height,
            self.fx * sx,
            self.fy * sy,
            (self.cx + 0.5) * sx - 0.5,
            (self.cy + 0.5) * sy - 0.5,
        )

    @property
    def hfov_deg(self) -> float:
        return math.degrees(2.0 * math.atan(self.width / (2.0 * self.fx)))

    @property
    def vfov_deg(self) -> float:
        return math.degrees(2.0 * math.atan(self.height / (2.0 * self.fy)))

    def rays(self) -> tuple[np.ndarray, np.ndarray]:
        """Normalised ray coordinates: float32 HxW x/z and y/z for every pixel."""
        u = (np.arange(self.width, dtype=np.float32) - self.cx) / self.fx
        v = (np.arange(self.height, dtype=np.float32) - self.cy) / self.fy
        return np.broadcast_to(u, (self.height, self.width)), np.broadcast_to(
            v[:, None], (self.height, self.width)
        )

    def backproject(self, depth: np.ndarray) -> np.ndarray:
        """Camera-frame points, float32 HxWx3 metres (NaN where depth is NaN)."""
        if depth.shape != (self.height, self.width):
            raise FrameError(
                f"depth is {depth.shape[1]}x{depth.shape[0]}, intrinsics are "
                f"{self.width}x{self.height}"
            )
        rx, ry = self.rays()
        z = depth.astype(np.float32, copy=False)
        return np.stack([rx * z, ry * z, z], axis=-1)


@dataclass
class Imu:
    """Inertial data at a frame: gravity direction (unit, camera frame) at least."""

    gravity: np.ndarray  # float64 (3,), unit vector pointing down in the camera frame
    gyro_rad_s: np.ndarray | None = None  # float64 (3,), angular rate in the camera frame
    accel_m_s2: np.ndarray | None = None  # float64 (3,), specific force in the camera frame


@dataclass
class Frame:
    """One aligned RGB-D frame.

    color: uint8 HxWx3, RGB.
    depth: float32 HxW metres, NaN where invalid, aligned to color.
    labels: optional uint8 HxW class ids of the walk's label set (255 = ignore).
    pose: optional 4x4 camera-to-world transform (synthetic walks, recorded poses.csv).
    route_s_m: optional distance along the synthetic route at this frame, metres.
    """

    color: np.ndarray
    depth: np.ndarray
    t_ns: int
    index: int
    intrinsics: Intrinsics
    imu: Imu | None = None
    labels: np.ndarray | None = None
    pose: np.ndarray | None = None
    route_s_m: float | None = None
    meta: dict[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        h, w = self.intrinsics.height, self.intrinsics.width
        c, d = self.color, self.depth
        if c.dtype != np.uint8 or c.ndim != 3 or c.shape[2] != 3:
            raise FrameError(f"color must be uint8 HxWx3 RGB, found {c.dtype} {c.shape}")
        if d.dtype != np.float32 or d.ndim != 2:
            raise FrameError(f"depth must be float32 HxW metres, found {d.dtype} {d.shape}")
        if c.shape[:2] != (h, w) or d.shape != (h, w):
            raise FrameError(
                f"sizes disagree: color {c.shape[1]}x{c.shape[0]}, depth {d.shape[1]}x{d.shape[0]}, "
                f"intrinsics {w}x{h}"
            )
        if self.labels is not None and self.labels.shape != (h, w):
            raise FrameError(
                f"labels are {self.labels.shape[1]}x{self.labels.shape[0]}, frame is {w}x{h}"
            )

    @property
    def t_s(self) -> float:
        return self.t_ns * 1e-9


def depth_to_mm(depth: np.ndarray) -> np.ndarray:
    """float32 metres (NaN invalid) -> uint16 millimetres (0 invalid), rounded."""
    mm = np.nan_to_num(depth, nan=0.0, posinf=0.0, neginf=0.0) * 1000.0
    mm = np.rint(mm)
    mm[(mm < 0) | (mm > DEPTH_MM_MAX)] = 0
    return mm.astype(np.uint16)


def mm_to_depth(mm: np.ndarray) -> np.ndarray:
    """uint16 millimetres (0 invalid) -> float32 metres (NaN invalid)."""
    depth = mm.astype(np.float32) * np.float32(0.001)
    depth[mm == 0] = np.nan
    return depth
