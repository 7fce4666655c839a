"""The ZED Mini's IMU over USB HID, against a fake of the hidapi module's calls."""

import struct
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from devices.zed_hid import (
    ACC_SCALE,
    CMD_PING,
    REPORT_REQUEST,
    REPORT_STREAM,
    ImuError,
    ZedImu,
    axis_matrix,
    parse_report,
)


def report(accel: tuple[float, float, float], valid: bool = True, rid: int = 1) -> list[int]:
    counts = [round(a / ACC_SCALE) for a in accel]
    raw = struct.pack("<BBQ6h", rid, 0 if valid else 1, 1000, 10, -20, 30, *counts)
    return list(raw + bytes(64 - len(raw)))


class FakeDevice:
    def __init__(self, accel: tuple[float, float, float]) -> None:
        self.accel = accel
        self.features: list[list[int]] = []
        self.opened: Any = None
        self.lock = threading.Lock()

    def open_path(self, path: bytes) -> None:
        self.opened = path

    def send_feature_report(self, data: list[int]) -> int:
        with self.lock:
            self.features.append(list(data))
        return len(data)

    def read(self, n: int, timeout_ms: int = 0) -> list[int]:
        time.sleep(0.0025)  # about 400 Hz
        return report(self.accel)

    def close(self) -> None:
        self.opened = None


class FakeHid:
    def __init__(self, serials: list[str], accel: tuple[float, float, float]) -> None:
        self.serials = serials
        self.dev = FakeDevice(accel)

    def enumerate(self, vid: int, pid: int) -> list[dict[str, Any]]:
        assert (vid, pid) == (0x2B03, 0xF681)
        return [
            {"path": f"/dev/hidraw{k}".encode(), "serial_number": s}
            for k, s in enumerate(self.serials)
        ]

    def device(self) -> FakeDevice:
        return self.dev


def test_a_sensor_report_is_scaled_and_other_reports_are_not_samples() -> None:
    s = parse_report(report((0.0, -9.81, 0.5)))
    assert s is not None and s.t_ns == int(1000 * 39062.5)
    assert np.allclose(s.accel_m_s2, [0.0, -9.81, 0.5], atol=0.003)
    assert np.allclose(s.gyro_deg_s, np.array([10, -20, 30]) * 1000 / 32768)
    assert parse_report(report((0, 9.8, 0), valid=False)) is None
    assert parse_report(report((0, 9.8, 0), rid=2)) is None
    assert parse_report([1, 0, 3]) is None


def test_axis_maps_are_signed_permutations() -> None:
    assert np.array_equal(axis_matrix((1, -3, 2)) @ np.array([1.0, 2.0, 3.0]), [1.0, -3.0, 2.0])
    with pytest.raises(ValueError, match="each of 1, 2, 3 once"):
        axis_matrix((1, 1, 3))


def test_gravity_is_the_opposite_of_the_specific_force_in_camera_axes() -> None:
    hid = FakeHid(["12345"], (0.0, -9.6, -2.0))  # at rest: the force points up (camera -y)
    imu = ZedImu("12345", axes=(1, 2, 3), hid_module=hid)
    imu.open()
    try:
        deadline = time.monotonic() + 2.0
        while imu.gravity() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        g = imu.gravity()
        assert g is not None and np.allclose(
            g, np.array([0.0, 9.6, 2.0]) / np.hypot(9.6, 2.0), atol=1e-3
        )
        assert hid.dev.features[0] == [REPORT_STREAM, 1]  # the stream was enabled first
        time.sleep(1.1)
        assert [REPORT_REQUEST, CMD_PING] in hid.dev.features  # and kept alive
    finally:
        imu.close()
    assert hid.dev.features[-1] == [REPORT_STREAM, 0] and hid.dev.opened is None


def test_a_missing_or_ambiguous_sensor_device_is_one_clear_reason() -> None:
    with pytest.raises(ImuError, match=r"no ZED Mini sensor device .* with serial 999"):
        ZedImu("999", hid_module=FakeHid(["12345"], (0, -9.8, 0))).open()
    with pytest.raises(ImuError, match="2 ZED Mini sensor devices attached: give --serial"):
        ZedImu(None, hid_module=FakeHid(["1", "2"], (0, -9.8, 0))).open()


def test_the_uvc_backend_says_why_it_has_no_imu(tmp_path: Path) -> None:
    from devices.sbs import ZedUvcCamera, ZedUvcPrgbdCamera

    cam = ZedUvcCamera(serial="999", hid_module=FakeHid(["12345"], (0, -9.8, 0)))
    cam._open_imu()
    assert cam._imu is None and "no ZED Mini sensor device" in cam._imu_note
    assert "the ground plane is taken from depth alone" in cam._imu_note
    cam = ZedUvcCamera(serial="12345", hid_module=FakeHid(["12345"], (0, -9.8, 0)))
    cam._open_imu()
    try:
        assert isinstance(cam._imu, ZedImu)
    finally:
        cam._imu.close()
    prgbd = ZedUvcPrgbdCamera(hid_module=FakeHid(["12345"], (0, -9.8, 0)))
    prgbd._open_imu()  # the original ZED has no IMU to look for
    assert prgbd._imu is None
