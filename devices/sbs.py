"""Side-by-side stereo cameras through OpenCV: the ZED family without its SDK, and generic ones.

`zedmini-uvc` and `zed-uvc` open a Stereolabs ZED Mini or ZED as the UVC camera it also is
(both eyes side by side in one frame; 1344x376 at VGA, 2560x720 at HD), rectify the eyes with
the unit's factory calibration `SN<serial>.conf` and compute depth on the CPU with OpenCV
stereo matching (devices/stereo.py, settings in the camera profile's `stereo:` section). No
CUDA, no GPU, no ZED SDK. `stereo-uvc` is the same for any side-by-side USB stereo camera with
an OpenCV stereo calibration (`assist calibrate` makes one).

`device` is a /dev/video index or path, or a side-by-side video file, which is played at its
frame rate (as live) unless `realtime` is off, and ends with EndOfStream. Frames carry the
rectified left image, depth in metres aligned to it (NaN where invalid) and the rectified
intrinsics. The ZED Mini's IMU is a USB HID device: `zedmini-uvc` on a live camera reads it
where the hid module is installed (`assist[zedimu]`, devices/zed_hid.py) and gives frames its
gravity; without it, from a video file, and on the other cameras frames have no gravity and the
planner takes the ground plane from depth alone. Each frame says which in `meta["gravity"]`
(the live loop says it once among its notices).
"""

from __future__ import annotations

import collections
import glob
import os
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from devices.camera import Camera, CameraError, DeviceInfo, EndOfStream, resolve_profile
from devices.frame import Frame, Imu
from devices.profiles import CameraProfile
from devices.stereo import (
    ZED_RESOLUTIONS,
    CalibrationError,
    Rectifier,
    StereoCalibration,
    StereoMatcher,
    find_zed_calibration,
    load_calibration,
)

NO_IMU = "none: the ground plane is taken from depth alone (this backend does not read an IMU)"
ZED_IMU = (
    "ZED Mini IMU over USB HID (axes assumed, checked against the ground seen in depth every frame)"
)


STEREO_MS_KEPT = 1000

#: Stereolabs' USB vendor id: the ZED's video, its HID sensors and its MCU report it.
STEREOLABS_VENDOR = "2b03"


def zed_serials(sysfs: Path = Path("/sys/bus/usb/devices")) -> list[str]:
    """Serial numbers of attached Stereolabs USB devices (the camera's, as in SN<serial>.conf)."""
    found = set()
    for dev in sysfs.glob("*"):
        try:
            if (dev / "idVendor").read_text().strip() != STEREOLABS_VENDOR:
                continue
            serial = (dev / "serial").read_text().strip()
        except OSError:
            continue
        if serial.isdigit():
            found.add(serial)
    return sorted(found)


def calibration_folders() -> list[Path]:
    """Where a ZED's `SN<serial>.conf` is looked for, in order: $ASSIST_CALIBRATION_DIR,
    ~/.config/assist/calibration, and the ZED SDK's settings folder (/usr/local/zed/settings)."""
    folders = []
    if os.environ.get("ASSIST_CALIBRATION_DIR"):
        folders.append(Path(os.environ["ASSIST_CALIBRATION_DIR"]))
    folders.append(Path.home() / ".config" / "assist" / "calibration")
    folders.append(Path("/usr/local/zed/settings"))
    return folders


class SideBySideCamera(Camera):
    """A side-by-side stereo camera or video with an OpenCV stereo calibration (`stereo-uvc`)."""

    name = "stereo-uvc"
    cpu_stereo = True
    default_profile = "zedmini"

    def __init__(
        self,
        profile: str | CameraProfile | None = None,
        device: int | str = 0,
        calibration: Path | str | None = None,
        serial: str | None = None,
        eye_size: tuple[int, int] | None = None,
        realtime: bool = True,
        timeout_s: float = 1.0,
    ) -> None:
        self.profile = resolve_profile(profile or self.default_profile)
        self.device = device
        self.calibration = Path(calibration) if calibration else None
        self.serial = serial
        self.eye_size = eye_size
        self.realtime = realtime
        self.timeout_s = timeout_s
        self._file = (
            isinstance(device, str) and not device.isdigit() and not device.startswith("/dev/")
        )
        self._cap: Any = None
        self._index = 0
        # rectification + matching per frame (ms), the latest STEREO_MS_KEPT frames'
        self.stereo_ms: collections.deque[float] = collections.deque(maxlen=STEREO_MS_KEPT)
        self._imu: Any = None  # a ZedImu, where the camera has one and it could be opened
        self._imu_note = NO_IMU

    @classmethod
    def list_devices(cls) -> list[DeviceInfo]:
        return [
            DeviceInfo(cls.name, path, "UVC video device (side-by-side stereo?)")
            for path in sorted(glob.glob("/dev/video*"))
        ]

    def calibration_file(self) -> Path:
        if self.calibration is None:
            raise CameraError(
                f"camera '{self.name}' needs --calibration FILE: the OpenCV stereo calibration "
                "YAML that `assist calibrate` writes"
            )
        return self.calibration

    def open(self) -> None:
        src: int | str = self.device
        if self._file:
            if not Path(str(src)).is_file():
                raise CameraError(f"{src}: no such side-by-side video file")
        elif isinstance(src, str) and src.isdigit():
            src = int(src)
        path = self.calibration_file()  # fail before touching the camera
        cap = self._video(src)
        if not cap.isOpened():
            raise CameraError(
                f"cannot open the stereo camera or video '{self.device}' "
                "(is it plugged in? see assist cameras)"
            )
        if not self._file and self.eye_size is not None:
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, 2 * self.eye_size[0])
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self.eye_size[1])
            cap.set(cv2.CAP_PROP_FPS, self.profile.fps)
        self._cap = cap
        self.fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0) if self._file else self.profile.fps
        if not 0.5 <= self.fps <= 240:
            self.fps = self.profile.fps
        self._pending: np.ndarray | None = self._grab()
        h, w = self._pending.shape[:2]
        if w % 2:
            self.close()
            raise CameraError(
                f"'{self.device}' gives {w}x{h} frames: an odd width is not a side-by-side pair"
            )
        eye = (w // 2, h)
        try:
            calib = load_calibration(path, eye)
        except CalibrationError as exc:
            self.close()
            raise CameraError(str(exc)) from None
        self._setup(calib)
        self._index = 0
        self._clock0 = time.monotonic()
        if not self._file:
            self._open_imu()

    def _video(self, src: int | str) -> Any:
        """The video source: an OpenCV capture of the device or file (its read() gives BGR)."""
        return cv2.VideoCapture(src)

    def _open_imu(self) -> None:
        """Start the camera's IMU, if it has one this backend can read (the ZED Mini)."""

    def _setup(self, calib: StereoCalibration) -> None:
        s = self.profile.stereo
        w, h = calib.size
        out = (min(s.width, w), round(min(s.width, w) * h / w / 2) * 2)
        self.calib = calib
        self.rectifier = Rectifier(calib, out)
        self.intrinsics = self.rectifier.intrinsics
        d = self.profile.depth
        self.matcher = StereoMatcher(
            s, self.intrinsics.fx, self.rectifier.baseline_m, (d.min_m, d.max_m)
        )

    def _grab(self) -> np.ndarray:
        start = time.monotonic()
        while True:
            ok, bgr = self._cap.read()
            if ok and bgr is not None:
                return np.asarray(bgr)
            if self._file:
                raise EndOfStream(f"{self.device}: end of video")
            if time.monotonic() - start > self.timeout_s:
                raise CameraError(
                    f"no frame from stereo camera '{self.device}' within {self.timeout_s:.1f} s"
                )
            time.sleep(0.01)

    def stereo(self, bgr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rectified left BGR image, depth in metres aligned to it) of one side-by-side frame."""
        w = self.calib.size[0]
        eyes = bgr[:, :w], bgr[:, w:]
        grey = self.rectifier.grey_pair(*eyes, self.profile.stereo.blur_px)
        return self.rectifier.left(eyes[0]), self.matcher.depth(*grey)

    def read(self) -> Frame:
        if self._cap is None:
            raise CameraError(f"{self.name} camera is not open; call open() first")
        k = self._index
        if self._pending is not None:
            bgr, self._pending = self._pending, None
        else:
            bgr = self._grab()
        due: float | None = None  # when a file's frame is due, as a camera's would arrive
        if self._file and self.realtime:
            due = self._clock0 + k / self.fps
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        w, h = self.calib.size
        if bgr.shape[:2] != (h, 2 * w):
            raise CameraError(
                f"'{self.device}' changed its frame size to {bgr.shape[1]}x{bgr.shape[0]} "
                f"(was {2 * w}x{h})"
            )
        t0 = time.perf_counter()
        left, depth = self.stereo(bgr)
        stereo_ms = 1000 * (time.perf_counter() - t0)
        # a frame read late (the reader was still busy with the last one) waited for it too
        since_ms = stereo_ms if due is None else max(stereo_ms, 1000 * (time.monotonic() - due))
        self.stereo_ms.append(stereo_ms)
        t_ns = round(k / self.fps * 1e9) if self._file else time.monotonic_ns()
        self._index += 1
        g = self._imu.gravity() if self._imu is not None else None
        if self._imu is not None and self._imu.error:
            self._imu_note = f"none: {self._imu.error}; the ground plane is taken from depth alone"
        return Frame(
            color=cv2.cvtColor(left, cv2.COLOR_BGR2RGB),
            depth=depth,
            t_ns=t_ns,
            index=k,
            intrinsics=self.intrinsics,
            imu=None if g is None else Imu(gravity=g),
            meta={
                "source": str(self.device),
                "calibration": self.calib.source,
                "depth": f"OpenCV {self.profile.stereo.matcher} on the CPU",
                "stereo_ms": round(stereo_ms, 2),
                "since_image_ms": round(since_ms, 2),
                "gravity": ZED_IMU if g is not None else self._imu_note,
                "depth_noise": {
                    "fb_px_m": self.matcher.fb,
                    "disparity_px": self.profile.stereo.disparity_noise_px,
                },
            },
        )

    def close(self) -> None:
        if self._imu is not None:
            self._imu.close()
            self._imu = None
        if self._cap is not None:
            self._cap.release()
            self._cap = None


class ZedUvcCamera(SideBySideCamera):
    """A ZED Mini as a UVC stereo camera with its factory calibration (`zedmini-uvc`).

    resolution: VGA (672x376 per eye, the default) or HD720 (1280x720). The calibration is
    `calibration` when given, else `SN<serial>.conf` in `calibration_folders()`, the serial
    being `serial` or that of the one ZED attached (from sysfs), else the only SN*.conf there.
    """

    name = "zedmini-uvc"
    default_profile = "zedmini"

    def __init__(
        self,
        profile: str | CameraProfile | None = None,
        device: int | str = 0,
        calibration: Path | str | None = None,
        serial: str | None = None,
        resolution: str = "VGA",
        realtime: bool = True,
        timeout_s: float = 1.0,
        hid_module: Any = None,
    ) -> None:
        self.hid_module = hid_module  # replaces the hidapi module (tests)
        names = {"VGA": "VGA", "HD720": "HD"}
        if resolution not in names:
            raise CameraError(f"ZED resolution '{resolution}': expected VGA or HD720")
        super().__init__(
            profile,
            device,
            calibration,
            serial,
            eye_size=ZED_RESOLUTIONS[names[resolution]],
            realtime=realtime,
            timeout_s=timeout_s,
        )

    @classmethod
    def list_devices(cls) -> list[DeviceInfo]:
        return [DeviceInfo(cls.name, s, "Stereolabs ZED (USB)") for s in zed_serials()]

    def _open_imu(self) -> None:
        from devices.zed_hid import ImuError, ZedImu

        imu = ZedImu(self.serial, hid_module=self.hid_module)
        try:
            imu.open()
        except ImuError as exc:
            self._imu_note = f"none: {exc}; the ground plane is taken from depth alone"
            return
        self._imu = imu

    def calibration_file(self) -> Path:
        if self.calibration is not None:
            return self.calibration
        serial = self.serial
        if serial is None and not self._file:
            attached = zed_serials()
            serial = attached[0] if len(attached) == 1 else None
        try:
            return find_zed_calibration(serial, calibration_folders())
        except CalibrationError as exc:
            raise CameraError(str(exc)) from None


class ZedUvcPrgbdCamera(ZedUvcCamera):
    """The ZED-based pRGB-D sensor as a UVC stereo camera (`zed-uvc`, profile prgbd)."""

    name = "zed-uvc"
    default_profile = "prgbd"

    def _open_imu(self) -> None:
        """The original ZED has no IMU."""
