"""Stereolabs ZED cameras (`zedmini`; `zed` for the ZED-based pRGB-D sensor) through pyzed.sl.

`pyzed.sl` comes with the ZED SDK (its get_python_api.py) and needs CUDA and an NVIDIA GPU;
the PyPI package called `pyzed` is unrelated and breaks `import pyzed.sl`. Left image (BGRA)
and depth as DEPTH_U16_MM aligned to it, at VGA or HD720; SVO/SVO2 playback with the SDK.
`Mat.get_data()` returns a view into SDK memory, so every array is copied.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from devices.camera import SDKS, Camera, CameraError, DeviceInfo, EndOfStream, resolve_profile
from devices.frame import Frame, Intrinsics
from devices.profiles import CameraProfile


class ZedCamera(Camera):
    """A ZED camera (`serial` selects one) or an SVO recording (`playback`)."""

    name = "zedmini"
    default_profile = "zedmini"

    def __init__(
        self,
        profile: str | CameraProfile | None = None,
        serial: str | None = None,
        playback: Path | str | None = None,
        resolution: str = "VGA",
        realtime: bool = False,
    ) -> None:
        self.profile = resolve_profile(profile or self.default_profile)
        if resolution not in ("VGA", "HD720"):
            raise CameraError(f"ZED resolution '{resolution}': expected VGA or HD720")
        self.serial = serial
        self.playback = Path(playback) if playback else None
        self.resolution = resolution
        self.realtime = realtime
        self._cam: Any = None
        self._index = 0

    @classmethod
    def list_devices(cls) -> list[DeviceInfo]:
        if not SDKS["pyzed.sl"].available():
            return []
        sl = SDKS["pyzed.sl"].require(cls.name)
        return [
            DeviceInfo(cls.name, str(d.serial_number), str(d.camera_model))
            for d in sl.Camera.get_device_list()
        ]

    def open(self) -> None:
        sl = SDKS["pyzed.sl"].require(self.name)
        init = sl.InitParameters()
        init.camera_resolution = getattr(sl.RESOLUTION, self.resolution)
        init.camera_fps = int(self.profile.fps)
        init.depth_mode = sl.DEPTH_MODE.ULTRA
        init.coordinate_units = sl.UNIT.MILLIMETER
        init.depth_minimum_distance = self.profile.depth.min_m * 1000.0
        init.depth_maximum_distance = self.profile.depth.max_m * 1000.0
        if self.playback is not None:
            if not self.playback.exists():
                raise CameraError(f"{self.playback}: no such SVO recording")
            init.set_from_svo_file(str(self.playback))
            init.svo_real_time_mode = self.realtime
        elif self.serial:
            init.set_from_serial_number(int(self.serial))
        cam = sl.Camera()
        err = cam.open(init)
        if err != sl.ERROR_CODE.SUCCESS:
            what = str(self.playback) if self.playback else "the ZED camera"
            raise CameraError(
                f"could not open {what}: {err} (the ZED SDK needs CUDA and an NVIDIA GPU)"
            )
        self._sl, self._cam = sl, cam
        info = cam.get_camera_information()
        cfg = info.camera_configuration
        left = cfg.calibration_parameters.left_cam
        self.intrinsics = Intrinsics(
            int(cfg.resolution.width),
            int(cfg.resolution.height),
            float(left.fx),
            float(left.fy),
            float(left.cx),
            float(left.cy),
        )
        self.model = str(info.camera_model)
        self.device_serial: str | None = str(info.serial_number)
        self._image, self._depth = sl.Mat(), sl.Mat()
        self._runtime = sl.RuntimeParameters()
        self._index = 0

    def read(self) -> Frame:
        if self._cam is None:
            raise CameraError("ZED camera is not open; call open() first")
        sl = self._sl
        err = self._cam.grab(self._runtime)
        if err == sl.ERROR_CODE.END_OF_SVOFILE_REACHED:
            raise EndOfStream(f"{self.playback}: end of SVO recording")
        if err != sl.ERROR_CODE.SUCCESS:
            raise CameraError(f"ZED grab failed: {err}")
        self._cam.retrieve_image(self._image, sl.VIEW.LEFT)
        self._cam.retrieve_measure(self._depth, sl.MEASURE.DEPTH_U16_MM)
        bgra = np.array(self._image.get_data(), copy=True)
        mm = np.array(self._depth.get_data(), copy=True)
        depth = mm.astype(np.float32) * np.float32(0.001)
        depth[mm == 0] = np.nan
        rgb = np.ascontiguousarray(bgra[..., 2::-1])
        t_ns = int(self._cam.get_timestamp(sl.TIME_REFERENCE.IMAGE).get_nanoseconds())
        frame = Frame(
            color=rgb,
            depth=depth,
            t_ns=t_ns,
            index=self._index,
            intrinsics=self.intrinsics,
            meta={"source": str(self.playback or self.serial or "live")},
        )
        self._index += 1
        return frame

    def close(self) -> None:
        if self._cam is not None:
            self._cam.close()
            self._cam = None


class PrgbdCamera(ZedCamera):
    """The pRGB-D sensor of the paper: a ZED, worn on the chest (profile `prgbd`)."""

    name = "zed"
    default_profile = "prgbd"
