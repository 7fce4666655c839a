"""Smart glasses (`glasses`): a UVC colour camera through OpenCV, with or without depth.

The KR-Vision glasses' R200 has no maintained Python path (librealsense 1.x only), so colour
comes in as a UVC device (or a video file) and depth, when there is any, from a paired camera
backend whose frames are taken as aligned and resized to the colour image. Without a depth source
the backend runs RGB-only and says so on every frame (`meta["degraded"]`): downstream planning
then relies on segmentation, with the ground plane from the intrinsics and the mounting height and
pitch of the camera profile (given in `meta["mount"]` and as an assumed gravity direction).
Intrinsics come from a calibration file when given, else from the profile's nominal FOV.
"""

from __future__ import annotations

import glob
import math
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml

from devices.camera import Camera, CameraError, DeviceInfo, EndOfStream, resolve_profile
from devices.frame import Frame, Imu, Intrinsics
from devices.profiles import CameraProfile

RGB_ONLY = "rgb-only: no depth source; plan from segmentation and the ground plane from the mounting height"


class GlassesCamera(Camera):
    """device: a /dev/video index or path, or a video file; depth: an open-able Camera or None."""

    name = "glasses"

    def __init__(
        self,
        profile: str | CameraProfile = "glasses",
        device: int | str = 0,
        depth: Camera | None = None,
        calibration: Path | str | None = None,
        timeout_s: float = 1.0,
    ) -> None:
        self.profile = resolve_profile(profile)
        self.device = device
        self.depth_source = depth
        self.calibration = Path(calibration) if calibration else None
        self.timeout_s = timeout_s
        self._cap: Any = None
        self._index = 0
        self._file = isinstance(device, str) and Path(device).is_file()

    @classmethod
    def list_devices(cls) -> list[DeviceInfo]:
        return [
            DeviceInfo(cls.name, path, "UVC video device")
            for path in sorted(glob.glob("/dev/video*"))
        ]

    def _intrinsics(self, w: int, h: int) -> tuple[Intrinsics, str]:
        if self.calibration is None:
            return self.profile.intrinsics(w, h), "nominal (camera profile FOV)"
        try:
            c = yaml.safe_load(self.calibration.read_text())
            k = Intrinsics(
                int(c["width"]),
                int(c["height"]),
                float(c["fx"]),
                float(c["fy"]),
                float(c["cx"]),
                float(c["cy"]),
            )
        except (OSError, KeyError, TypeError, ValueError, yaml.YAMLError) as exc:
            raise CameraError(
                f"{self.calibration}: expected YAML with width, height, fx, fy, cx, cy ({exc})"
            ) from None
        return (
            k if (k.width, k.height) == (w, h) else k.scaled(w, h)
        ), f"calibrated ({self.calibration})"

    def open(self) -> None:
        src = self.device
        if isinstance(src, str) and src.isdigit():
            src = int(src)
        cap = cv2.VideoCapture(src)
        if not cap.isOpened():
            raise CameraError(
                f"cannot open UVC camera or video '{self.device}' (is it plugged in? see assist cameras)"
            )
        if not self._file:
            p = self.profile
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, p.width)
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, p.height)
            cap.set(cv2.CAP_PROP_FPS, p.fps)
        self._cap = cap
        if self.depth_source is not None:
            self.depth_source.open()
        self._index = 0
        pitch = math.radians(self.profile.mount.pitch_deg)
        # gravity in the camera frame for a camera pitched down by `pitch` (no roll): y down, z
        # forward, so a camera looking down has gravity partly along +z
        self._assumed_gravity = np.array([0.0, math.cos(pitch), math.sin(pitch)])

    def read(self) -> Frame:
        if self._cap is None:
            raise CameraError("glasses camera is not open; call open() first")
        start = time.monotonic()
        while True:
            ok, bgr = self._cap.read()
            if ok:
                break
            if self._file:
                raise EndOfStream(f"{self.device}: end of video")
            if time.monotonic() - start > self.timeout_s:
                raise CameraError(
                    f"no frame from UVC camera '{self.device}' within {self.timeout_s:.1f} s"
                )
            time.sleep(0.01)
        rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        h, w = rgb.shape[:2]
        intr, intr_source = self._intrinsics(w, h)
        meta: dict[str, object] = {
            "intrinsics": intr_source,
            "source": str(self.device),
            "mount": {
                "height_m": self.profile.mount.height_m,
                "pitch_deg": self.profile.mount.pitch_deg,
            },
        }
        imu = None
        if self.depth_source is not None:
            try:
                paired = self.depth_source.read()
            except EndOfStream:
                raise EndOfStream("the paired depth source ended") from None
            depth = paired.depth
            if depth.shape != (h, w):
                depth = cv2.resize(depth, (w, h), interpolation=cv2.INTER_NEAREST)
            imu = paired.imu
            meta["depth"] = "paired source"
        else:
            depth = np.full((h, w), np.nan, np.float32)
            meta["degraded"] = RGB_ONLY
            imu = Imu(gravity=self._assumed_gravity)
            meta["gravity"] = "assumed from the profile's mounting pitch"
        frame = Frame(
            color=rgb,
            depth=depth.astype(np.float32),
            t_ns=time.monotonic_ns(),
            index=self._index,
            intrinsics=intr,
            imu=imu,
            meta=meta,
        )
        self._index += 1
        return frame

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None
        if self.depth_source is not None:
            self.depth_source.close()
