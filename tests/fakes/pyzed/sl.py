"""Fake `pyzed.sl`: the calls devices/zed.py makes, with the SDK's types and behaviour.

An "SVO file" here is an .npz written by `write_svo` (left BGRA images, DEPTH_U16_MM, timestamps,
calibration); grab() walks through it and returns END_OF_SVOFILE_REACHED at the end, and
get_data() returns a view that the next grab overwrites, as the real Mat does.
"""

from __future__ import annotations

import enum
from types import SimpleNamespace
from typing import ClassVar

import numpy as np


class ERROR_CODE(enum.Enum):  # noqa: N801 - the SDK's names
    SUCCESS = 0
    END_OF_SVOFILE_REACHED = 1
    CAMERA_NOT_DETECTED = 2
    INVALID_SVO_FILE = 3


class RESOLUTION(enum.Enum):
    VGA = (672, 376)
    HD720 = (1280, 720)


class DEPTH_MODE(enum.Enum):  # noqa: N801
    ULTRA = 1
    NEURAL = 2


class UNIT(enum.Enum):
    MILLIMETER = 1
    METER = 2


class VIEW(enum.Enum):
    LEFT = 0


class MEASURE(enum.Enum):
    DEPTH = 1
    DEPTH_U16_MM = 2


class TIME_REFERENCE(enum.Enum):  # noqa: N801
    IMAGE = 0


class InitParameters:
    def __init__(self) -> None:
        self.camera_resolution = RESOLUTION.HD720
        self.camera_fps = 30
        self.depth_mode = DEPTH_MODE.NEURAL
        self.coordinate_units = UNIT.MILLIMETER
        self.depth_minimum_distance = -1.0
        self.depth_maximum_distance = -1.0
        self.svo_real_time_mode = False
        self.svo: str | None = None
        self.serial: int | None = None

    def set_from_svo_file(self, path: str) -> None:
        self.svo = path

    def set_from_serial_number(self, serial: int) -> None:
        self.serial = serial


class RuntimeParameters:
    pass


class Timestamp:
    def __init__(self, ns: int) -> None:
        self._ns = ns

    def get_nanoseconds(self) -> int:
        return self._ns


class Mat:
    def __init__(self) -> None:
        self._data: np.ndarray | None = None

    def get_data(self) -> np.ndarray:
        assert self._data is not None, "Mat is empty: retrieve into it first"
        return self._data  # a view, like the SDK's


def write_svo(
    path: str,
    bgra: np.ndarray,
    depth_mm: np.ndarray,
    t_ns: np.ndarray,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
) -> None:
    np.savez(path, bgra=bgra, depth=depth_mm, t_ns=t_ns, calib=np.array([fx, fy, cx, cy]))


class Camera:
    devices: ClassVar[list[SimpleNamespace]] = []

    def __init__(self) -> None:
        self._pos = -1
        self._opened = False

    @staticmethod
    def get_device_list() -> list[SimpleNamespace]:
        return list(Camera.devices)

    def open(self, init: InitParameters) -> ERROR_CODE:
        if init.svo is None:
            return ERROR_CODE.CAMERA_NOT_DETECTED
        try:
            data = np.load(init.svo)
        except (OSError, ValueError):
            return ERROR_CODE.INVALID_SVO_FILE
        self._bgra, self._depth, self._t = data["bgra"], data["depth"], data["t_ns"]
        self._calib = data["calib"]
        self._units = init.coordinate_units
        self._buf_img = np.zeros_like(self._bgra[0])
        self._buf_depth = np.zeros_like(self._depth[0])
        self._opened = True
        return ERROR_CODE.SUCCESS

    def grab(self, runtime: RuntimeParameters) -> ERROR_CODE:
        self._pos += 1
        if self._pos >= len(self._bgra):
            return ERROR_CODE.END_OF_SVOFILE_REACHED
        self._buf_img[...] = self._bgra[self._pos]
        self._buf_depth[...] = self._depth[self._pos]
        return ERROR_CODE.SUCCESS

    def retrieve_image(self, mat: Mat, view: VIEW) -> ERROR_CODE:
        mat._data = self._buf_img
        return ERROR_CODE.SUCCESS

    def retrieve_measure(self, mat: Mat, measure: MEASURE) -> ERROR_CODE:
        assert measure is MEASURE.DEPTH_U16_MM
        mat._data = self._buf_depth
        return ERROR_CODE.SUCCESS

    def get_timestamp(self, ref: TIME_REFERENCE) -> Timestamp:
        return Timestamp(int(self._t[self._pos]))

    def get_camera_information(self) -> SimpleNamespace:
        fx, fy, cx, cy = self._calib
        h, w = self._bgra.shape[1:3]
        left = SimpleNamespace(fx=fx, fy=fy, cx=cx, cy=cy)
        cfg = SimpleNamespace(
            calibration_parameters=SimpleNamespace(left_cam=left),
            resolution=SimpleNamespace(width=w, height=h),
        )
        return SimpleNamespace(
            camera_configuration=cfg, serial_number=12345678, camera_model="ZED-M"
        )

    def close(self) -> None:
        self._opened = False
