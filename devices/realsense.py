"""Intel RealSense D435 (`d435`) through pyrealsense2: live, or playback of a recording.

Colour (rgb8) and depth (z16) at the camera profile's resolution and rate; depth is post-
processed (optional chain in the documented order: decimation, disparity, spatial, temporal,
back to depth, hole filling) and aligned to the colour image, then scaled by the device's depth
scale to metres (0 -> NaN). Playback reads rosbag2 `.db3` files (what librealsense 2.58+
records) and legacy `.bag` files with no camera attached, not in real time unless asked.
"""

from __future__ import annotations

import contextlib
import datetime
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from devices.camera import SDKS, Camera, CameraError, DeviceInfo, EndOfStream, resolve_profile
from devices.frame import Frame, Intrinsics
from devices.profiles import CameraProfile


@dataclass
class Filters:
    """The post-processing chain; every step on or off (defaults: the live-use set)."""

    decimation: bool = False
    spatial: bool = True
    temporal: bool = True
    hole_filling: bool = False

    @classmethod
    def none(cls) -> Filters:
        return cls(False, False, False, False)


class RealSenseCamera(Camera):
    """A RealSense camera (`serial` selects one) or a recording (`playback`)."""

    name = "d435"

    def __init__(
        self,
        profile: str | CameraProfile = "d435",
        serial: str | None = None,
        playback: Path | str | None = None,
        filters: Filters | None = None,
        realtime: bool = False,
        timeout_ms: int = 1000,
    ) -> None:
        self.profile = resolve_profile(profile)
        self.serial = serial
        self.playback = Path(playback) if playback else None
        self.filters = (
            filters if filters is not None else (Filters.none() if self.playback else Filters())
        )
        self.realtime = realtime
        self.timeout_ms = timeout_ms
        self._pipe: Any = None
        self._index = 0

    @classmethod
    def list_devices(cls) -> list[DeviceInfo]:
        if not SDKS["pyrealsense2"].available():
            return []
        rs = SDKS["pyrealsense2"].require(cls.name)
        out = []
        for dev in rs.context().query_devices():
            info = rs.camera_info
            out.append(
                DeviceInfo(
                    cls.name,
                    dev.get_info(info.serial_number),
                    dev.get_info(info.name),
                    f"firmware {dev.get_info(info.firmware_version)}",
                )
            )
        return out

    def open(self) -> None:
        rs = SDKS["pyrealsense2"].require(self.name)
        cfg = rs.config()
        if self.playback is not None:
            if not self.playback.exists():
                raise CameraError(f"{self.playback}: no such recording")
            if self.playback.suffix not in (".db3", ".bag"):
                raise CameraError(f"{self.playback}: expected a RealSense recording (.db3 or .bag)")
            cfg.enable_device_from_file(str(self.playback), repeat_playback=False)
        else:
            if not rs.context().query_devices():
                raise CameraError(
                    "no RealSense camera attached (check USB 3 and the udev rules); "
                    "use --playback FILE.db3 to replay a recording"
                )
            if self.serial:
                cfg.enable_device(self.serial)
            p = self.profile
            cfg.enable_stream(rs.stream.depth, p.width, p.height, rs.format.z16, int(p.fps))
            cfg.enable_stream(rs.stream.color, p.width, p.height, rs.format.rgb8, int(p.fps))
        self._pipe = rs.pipeline()
        if self.playback is not None:
            # The pipeline reuses the playback device that resolving the config loads, so the
            # file can leave real time before its first frame is read: nothing dispatched in
            # real time can then be dropped, or arrive after a rewind out of order.
            try:
                resolved = cfg.resolve(self._pipe)
            except RuntimeError as exc:
                raise CameraError(f"RealSense could not open {self.playback}: {exc}") from None
            resolved.get_device().as_playback().set_real_time(self.realtime)
        try:
            started = self._pipe.start(cfg)
        except RuntimeError as exc:
            raise CameraError(
                f"RealSense could not start{' ' + str(self.playback) if self.playback else ''}: {exc}"
            ) from None
        device = started.get_device()
        self._last_t = -math.inf
        if self.playback is not None:
            playback = device.as_playback()
            if playback.is_real_time() != self.realtime:
                # a librealsense that started another device: it plays in real time, so frames
                # dispatched before the switch may already be dropped; discard what it queued,
                # then rewind and replay from the start (read() skips what came out of order)
                playback.set_real_time(self.realtime)
                while self._pipe.poll_for_frames():
                    pass
                playback.seek(datetime.timedelta(0))
        self.depth_scale = float(device.first_depth_sensor().get_depth_scale())

        def info(key: Any) -> str | None:
            return str(device.get_info(key)) if device.supports(key) else None

        self.model = info(rs.camera_info.name) or self.profile.model
        self.device_serial: str | None = info(rs.camera_info.serial_number)
        streams = {sp.stream_type(): sp.as_video_stream_profile() for sp in started.get_streams()}
        di, ci = (
            streams[rs.stream.depth].get_intrinsics(),
            streams[rs.stream.color].get_intrinsics(),
        )
        same = (di.width, di.height, di.fx, di.fy, di.ppx, di.ppy) == (
            ci.width,
            ci.height,
            ci.fx,
            ci.fy,
            ci.ppx,
            ci.ppy,
        )
        # streams that share intrinsics were recorded aligned already; re-projecting them would
        # only punch rounding holes into the depth
        self._align = None if same else rs.align(rs.stream.color)
        f = self.filters
        chain: list[Any] = []
        if f.decimation:
            chain.append(rs.decimation_filter())
        if f.spatial or f.temporal:
            chain.append(rs.disparity_transform(True))
            if f.spatial:
                chain.append(rs.spatial_filter())
            if f.temporal:
                chain.append(rs.temporal_filter())
            chain.append(rs.disparity_transform(False))
        if f.hole_filling:
            chain.append(rs.hole_filling_filter())
        self._chain = chain
        self._index = 0

    def read(self) -> Frame:
        if self._pipe is None:
            raise CameraError("RealSense camera is not open; call open() first")
        while True:
            ok, frames = self._pipe.try_wait_for_frames(self.timeout_ms)
            if not ok:
                if self.playback is not None:
                    raise EndOfStream(f"{self.playback}: end of recording")
                raise CameraError(f"no frame from the RealSense camera within {self.timeout_ms} ms")
            raw = frames.get_color_frame()
            if self.playback is not None and raw:
                t = float(raw.get_timestamp())
                if t <= self._last_t:
                    continue  # replayed, or dispatched before the rewind in open()
            for step in self._chain:
                frames = step.process(frames).as_frameset()
            if self._align is not None:
                frames = self._align.process(frames)
            depth, color = frames.get_depth_frame(), frames.get_color_frame()
            if depth and color:
                break
        if self.playback is not None and raw:
            self._last_t = t
        z = np.asanyarray(depth.get_data()).astype(np.float32) * np.float32(self.depth_scale)
        z[z == 0] = np.nan
        rgb = np.ascontiguousarray(np.asanyarray(color.get_data())[..., :3])
        vi = color.profile.as_video_stream_profile().intrinsics
        intr = Intrinsics(vi.width, vi.height, vi.fx, vi.fy, vi.ppx, vi.ppy)
        if z.shape != rgb.shape[:2]:  # decimation without alignment support: resize to colour
            import cv2

            z = cv2.resize(z, (rgb.shape[1], rgb.shape[0]), interpolation=cv2.INTER_NEAREST)
        frame = Frame(
            color=rgb,
            depth=z,
            t_ns=round(color.get_timestamp() * 1e6),
            index=self._index,
            intrinsics=intr,
            meta={
                "frame_number": int(color.get_frame_number()),
                "source": str(self.playback or self.serial or "live"),
            },
        )
        self._index += 1
        return frame

    def close(self) -> None:
        if self._pipe is not None:
            with contextlib.suppress(RuntimeError):
                self._pipe.stop()
            self._pipe = None
