"""Luxonis OAK-D (`oakd`) through depthai 3.x: live, or host-side replay of message recordings.

Live: Camera nodes on CAM_A (colour) and CAM_B/CAM_C (the stereo pair), StereoDepth with its
depth aligned to CAM_A (`inputAlignTo`), and a Sync node pairing colour and depth; intrinsics
come from the device's calibration. `dai.Pipeline()` connects to a device at once, so without
one the backend says so plainly.

Playback (no device needed): a folder with `color.mcap` (RGB888i ImgFrames) and `depth.mcap`
(RAW16 millimetres, aligned to colour) recorded by depthai's RecordMessage node, and the
device's `calib.json` (CalibrationHandler.eepromToJsonFile). Frames are paired by sequence number.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from devices.camera import SDKS, Camera, CameraError, DeviceInfo, EndOfStream, resolve_profile
from devices.frame import Frame, Intrinsics
from devices.profiles import CameraProfile


def intrinsics_from_calibration(dai: Any, calib: Any, width: int, height: int) -> Intrinsics:
    """CAM_A intrinsics at width x height from a depthai CalibrationHandler."""
    k = calib.getCameraIntrinsics(dai.CameraBoardSocket.CAM_A, width, height)
    return Intrinsics(width, height, float(k[0][0]), float(k[1][1]), float(k[0][2]), float(k[1][2]))


class OakCamera(Camera):
    """An OAK-D (`serial` selects one) or a recorded folder (`playback`)."""

    name = "oakd"

    def __init__(
        self,
        profile: str | CameraProfile = "oakd",
        serial: str | None = None,
        playback: Path | str | None = None,
        timeout_s: float = 2.0,
    ) -> None:
        self.profile = resolve_profile(profile)
        self.serial = serial
        self.playback = Path(playback) if playback else None
        self.timeout_s = timeout_s
        self._pipeline: Any = None
        self._index = 0

    @classmethod
    def list_devices(cls) -> list[DeviceInfo]:
        if not SDKS["depthai"].available():
            return []
        dai = SDKS["depthai"].require(cls.name)
        return [
            DeviceInfo(cls.name, d.getDeviceId(), "OAK", str(d.state))
            for d in dai.Device.getAllAvailableDevices()
        ]

    def open(self) -> None:
        dai = SDKS["depthai"].require(self.name)
        self._dai = dai
        self._index = 0
        self._queue_closed: type[BaseException] = getattr(
            getattr(dai, "MessageQueue", None), "QueueException", RuntimeError
        )
        if self.playback is not None:
            self._open_playback(dai, self.playback)
        else:
            self._open_live(dai)

    def _open_playback(self, dai: Any, folder: Path) -> None:
        files = {n: folder / n for n in ("color.mcap", "depth.mcap", "calib.json")}
        missing = [n for n, p in files.items() if not p.exists()]
        if missing:
            raise CameraError(
                f"{folder}: OAK playback needs color.mcap, depth.mcap and calib.json; missing {missing}"
            )
        self._calib = dai.CalibrationHandler(str(files["calib.json"]))
        p = dai.Pipeline(False)  # host-side nodes only: no device
        queues = {}
        for key in ("color", "depth"):
            rep = p.create(dai.node.ReplayMessage)
            rep.setReplayFile(str(files[f"{key}.mcap"]))
            rep.setLoop(False)
            queues[key] = rep.out.createOutputQueue(maxSize=64, blocking=True)
        p.start()
        self._pipeline, self._queues, self._sync = p, queues, None

    def _open_live(self, dai: Any) -> None:
        try:
            p = dai.Pipeline(dai.Device(self.serial)) if self.serial else dai.Pipeline()
        except RuntimeError as exc:
            raise CameraError(
                f"no OAK device could be opened ({exc}); plug one in, or use --playback FOLDER"
            ) from None
        prof = self.profile
        size = (prof.width, prof.height)
        rgb = (
            p.create(dai.node.Camera)
            .build(dai.CameraBoardSocket.CAM_A)
            .requestOutput(size, dai.ImgFrame.Type.RGB888i, fps=prof.fps)
        )
        left = (
            p.create(dai.node.Camera)
            .build(dai.CameraBoardSocket.CAM_B)
            .requestOutput((640, 400), fps=prof.fps)
        )
        right = (
            p.create(dai.node.Camera)
            .build(dai.CameraBoardSocket.CAM_C)
            .requestOutput((640, 400), fps=prof.fps)
        )
        stereo = p.create(dai.node.StereoDepth)
        left.link(stereo.left)
        right.link(stereo.right)
        rgb.link(stereo.inputAlignTo)
        sync = p.create(dai.node.Sync)
        rgb.link(sync.inputs["rgb"])
        stereo.depth.link(sync.inputs["depth"])
        self._sync = sync.out.createOutputQueue(maxSize=4, blocking=False)
        p.start()
        self._calib = p.getDefaultDevice().readCalibration()
        self._pipeline, self._queues = p, {}

    def _next(self) -> tuple[Any, Any]:
        if self._sync is not None:
            group = self._sync.get()
            return group["rgb"], group["depth"]
        try:
            color, depth = self._queues["color"].get(), self._queues["depth"].get()
            while color.getSequenceNum() != depth.getSequenceNum():  # pair by sequence number
                if color.getSequenceNum() < depth.getSequenceNum():
                    color = self._queues["color"].get()
                else:
                    depth = self._queues["depth"].get()
        except self._queue_closed:  # depthai closes the queues at the end of a replay
            raise EndOfStream(f"{self.playback}: end of OAK recording") from None
        return color, depth

    def read(self) -> Frame:
        if self._pipeline is None:
            raise CameraError("OAK camera is not open; call open() first")
        color, depth = self._next()
        w, h = color.getWidth(), color.getHeight()
        rgb = np.frombuffer(color.getData(), np.uint8).reshape(h, w, 3).copy()
        mm = np.frombuffer(depth.getData(), np.uint16).reshape(depth.getHeight(), depth.getWidth())
        if mm.shape != (h, w):
            raise CameraError(
                f"OAK depth is {mm.shape[1]}x{mm.shape[0]}, colour {w}x{h}: depth must be aligned to CAM_A"
            )
        z = mm.astype(np.float32) * np.float32(0.001)
        z[mm == 0] = np.nan
        stamp = color.getTimestamp().total_seconds()
        t_ns = round(stamp * 1e9) if stamp > 0 else self._index * round(1e9 / self.profile.fps)
        frame = Frame(
            color=rgb,
            depth=z,
            t_ns=t_ns,
            index=self._index,
            intrinsics=intrinsics_from_calibration(self._dai, self._calib, w, h),
            meta={
                "sequence": int(color.getSequenceNum()),
                "source": str(self.playback or self.serial or "live"),
            },
        )
        self._index += 1
        return frame

    def close(self) -> None:
        if self._pipeline is not None:
            self._pipeline.stop()
            self._pipeline = None
