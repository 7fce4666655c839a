"""The ZED Mini's IMU without the ZED SDK: its sensor MCU is a USB HID device.

The ZED Mini shows up as two USB devices: the UVC camera and a HID "MCU" (vendor 0x2b03,
product 0xf681) that streams IMU samples at about 400 Hz once asked to. Stereolabs' own
open-source capture library (zed-open-capture) documents the protocol this module follows:
- feature report 0x32 (sensor stream status) with 1 enables the stream, 0 disables it;
- feature report 0x21 (request) with 0xF2 is a keep-alive ping, due about once a second, or
  the MCU stops streaming;
- input report 0x01 carries one sample, packed little-endian: struct id (= report id),
  imu_not_valid (0 valid), timestamp (u64, 39.0625 us ticks), gyro x, y, z and accelerometer
  x, y, z (int16; 1000/32768 deg/s and 9.8189 * 8/32768 m/s^2 per count), then fields this
  module does not read (frame sync, temperature, magnetometer).

`ZedImu` reads it on its own thread with the `hid` module of the hidapi package (the optional
extra `assist[zedimu]`) and keeps the last fraction of a second of accelerometer samples: at
rest or walking, their mean is the specific force, whose opposite is gravity. `gravity()`
gives that direction (unit, pointing down) in the camera frame (x right, y down, z forward),
through the signed axis map `axes`; the default map is an assumption not yet checked on a
unit, so the planner checks every frame's gravity against the ground it fits from depth and
plans from depth alone where they disagree (feedback.planner, `Scene.gravity_rejected`).
"""

from __future__ import annotations

import collections
import logging
import struct
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

log = logging.getLogger(__name__)

VENDOR = 0x2B03
ZED_MINI_MCU = 0xF681
REPORT_SENSOR = 0x01
REPORT_REQUEST = 0x21
REPORT_STREAM = 0x32
CMD_PING = 0xF2
RAW = struct.Struct("<BBQ6h")  # struct_id, imu_not_valid, ticks, gX gY gZ, aX aY aZ
ACC_SCALE = 9.8189 * 8.0 / 32768.0  # m/s^2 per count
GYRO_SCALE = 1000.0 / 32768.0  # deg/s per count
TICK_NS = 39062.5
PING_S = 1.0
WINDOW_S = 0.3  # gravity: the mean specific force over this long (walking sway averages out)
STALE_S = 0.5  # no sample for this long: no gravity
#: The assumed map from the IMU's axes to the camera's (x right, y down, z forward): row i is
#: camera axis i as a signed IMU axis (1-based). Unverified on hardware.
DEFAULT_AXES = (1, 2, 3)


class ImuError(RuntimeError):
    """The hid module or the ZED Mini's sensor device is missing, or it cannot be opened."""


@dataclass
class Sample:
    t_ns: int  # the MCU's clock
    accel_m_s2: np.ndarray  # IMU axes
    gyro_deg_s: np.ndarray  # IMU axes


def parse_report(report: bytes | list[int]) -> Sample | None:
    """One input report -> a sample, or None for another report type or an invalid sample."""
    data = bytes(report)
    if len(data) < RAW.size or data[0] != REPORT_SENSOR:
        return None
    _, not_valid, ticks, gx, gy, gz, ax, ay, az = RAW.unpack_from(data)
    if not_valid:
        return None
    return Sample(
        t_ns=int(ticks * TICK_NS),
        accel_m_s2=np.array([ax, ay, az], float) * ACC_SCALE,
        gyro_deg_s=np.array([gx, gy, gz], float) * GYRO_SCALE,
    )


def axis_matrix(axes: tuple[int, int, int] | list[int]) -> np.ndarray:
    """3x3 signed permutation from signed 1-based IMU axes per camera axis, e.g. (1, -3, 2)."""
    if sorted(abs(int(a)) for a in axes) != [1, 2, 3]:
        raise ValueError(f"imu axes {list(axes)}: expected each of 1, 2, 3 once, signed")
    m = np.zeros((3, 3))
    for row, a in enumerate(axes):
        m[row, abs(int(a)) - 1] = np.sign(a)
    return m


def _import_hid() -> Any:
    try:
        import hid
    except ImportError:
        raise ImuError(
            "reading the ZED Mini's IMU needs the hid module: pip install 'assist[zedimu]'"
        ) from None
    return hid


class ZedImu:
    """Gravity from a ZED Mini's sensor MCU over USB HID, read on a background thread.

    serial: the camera's serial number (the MCU reports the same one); None takes the only
    attached unit. `hid_module` replaces the hidapi module (tests)."""

    def __init__(
        self,
        serial: str | None = None,
        axes: tuple[int, int, int] = DEFAULT_AXES,
        hid_module: Any = None,
    ) -> None:
        self.serial = serial
        self.axes = axis_matrix(axes)
        self._hid = hid_module
        self._dev: Any = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._acc: collections.deque[tuple[float, np.ndarray]] = collections.deque()
        self.samples = 0
        self.error: str | None = None

    def open(self) -> None:
        hid = self._hid if self._hid is not None else _import_hid()
        found = [
            d
            for d in hid.enumerate(VENDOR, ZED_MINI_MCU)
            if self.serial is None or str(d.get("serial_number") or "") == str(self.serial)
        ]
        if not found:
            which = f" with serial {self.serial}" if self.serial else ""
            raise ImuError(f"no ZED Mini sensor device (USB 2b03:f681){which} found")
        if len(found) > 1:
            raise ImuError(
                f"{len(found)} ZED Mini sensor devices attached: give --serial to pick one"
            )
        dev = hid.device()
        try:
            dev.open_path(found[0]["path"])
            dev.send_feature_report([REPORT_STREAM, 1])
        except OSError as exc:
            raise ImuError(
                f"cannot open the ZED Mini's sensor device ({exc}); udev rules for 2b03:f681?"
            ) from None
        self._dev = dev
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="zed-imu", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        dev = self._dev
        next_ping = time.monotonic() + PING_S
        while not self._stop.is_set():
            try:
                now = time.monotonic()
                if now >= next_ping:
                    dev.send_feature_report([REPORT_REQUEST, CMD_PING])
                    next_ping = now + PING_S
                report = dev.read(64, 100)
            except (OSError, ValueError) as exc:
                self.error = f"ZED Mini IMU read failed ({exc})"
                log.warning("%s", self.error)
                return
            s = parse_report(report) if report else None
            if s is None:
                continue
            now = time.monotonic()
            with self._lock:
                self._acc.append((now, s.accel_m_s2))
                while self._acc and self._acc[0][0] < now - WINDOW_S:
                    self._acc.popleft()
                self.samples += 1

    def gravity(self) -> np.ndarray | None:
        """Unit gravity (pointing down) in the camera frame, None without fresh samples."""
        now = time.monotonic()
        with self._lock:
            recent = [a for t, a in self._acc if t >= now - STALE_S]
        if not recent:
            return None
        f = self.axes @ np.mean(recent, axis=0)
        norm = float(np.linalg.norm(f))
        if not 0.5 * 9.81 <= norm <= 1.5 * 9.81:  # free fall or a jolt: no direction to trust
            return None
        g: np.ndarray = -f / norm
        return g

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        if self._dev is not None:
            try:
                self._dev.send_feature_report([REPORT_STREAM, 0])
                self._dev.close()
            except (OSError, ValueError):
                pass
            self._dev = None
