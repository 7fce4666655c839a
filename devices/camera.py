"""The Camera base class and the one registry from CLI name to backend.

Backends are imported lazily by module path, so listing cameras never imports an SDK. A
backend whose SDK is missing says which pip extra (or install step) brings it.
"""

from __future__ import annotations

import importlib
import importlib.util
from abc import ABC, abstractmethod
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

from devices.frame import Frame
from devices.native import LIBUSB, NativeLibrary, ensure

if TYPE_CHECKING:
    from devices.profiles import CameraProfile


class CameraError(RuntimeError):
    """A camera could not be opened or read; the message says what to do."""


class EndOfStream(CameraError):  # noqa: N818 - an event, not a failure
    """A finite source (a recorded walk, a synthetic walk of N frames) has no more frames."""


@dataclass(frozen=True)
class DeviceInfo:
    """An attached device a backend can open."""

    backend: str
    serial: str
    model: str
    detail: str = ""


@dataclass(frozen=True)
class Sdk:
    """A camera SDK: the module a backend imports and how a person installs it."""

    module: str
    install: str
    # A native library the module links that a wheel can supply (devices.native).
    native: NativeLibrary | None = None

    def available(self) -> bool:
        try:
            return importlib.util.find_spec(self.module) is not None
        except (ImportError, ValueError):
            return False

    def require(self, backend: str) -> Any:
        """Import the SDK module or raise a CameraError naming the install step."""
        if self.native is not None:
            ensure(self.native)
        try:
            return importlib.import_module(self.module)
        except ImportError as exc:
            raise CameraError(
                f"camera '{backend}' needs the {self.module} module ({exc}); {self.install}"
            ) from None


#: The SDKs of the live cameras, by module name.
SDKS: dict[str, Sdk] = {
    "pyrealsense2": Sdk(
        "pyrealsense2", "pip install 'assist[realsense]' (it brings libusb-package)", LIBUSB
    ),
    "depthai": Sdk("depthai", "pip install 'assist[oak]'"),
    # Optional: the ZED Mini's IMU for zedmini-uvc (without it: the ground from depth alone).
    "hid": Sdk("hid", "pip install 'assist[zedimu]' (the ZED Mini's IMU without the ZED SDK)"),
    "pyzed.sl": Sdk(
        "pyzed.sl",
        "install the ZED SDK (needs CUDA and an NVIDIA GPU) and run its get_python_api.py; "
        "never `pip install pyzed`, an unrelated package that breaks `import pyzed.sl`",
    ),
}


def resolve_profile(profile: str | CameraProfile) -> CameraProfile:
    """A CameraProfile, or one loaded by name or path; config errors become CameraErrors."""
    from devices.profiles import CameraProfile, load_profile
    from devices.schema import ConfigError

    if isinstance(profile, CameraProfile):
        return profile
    try:
        return load_profile(profile)
    except ConfigError as exc:
        raise CameraError(str(exc)) from None


class Camera(ABC):
    """An RGB-D source delivering `Frame`s: open, read, close; a context manager and iterator."""

    #: Name in the registry.
    name: ClassVar[str] = ""
    #: Whether read() computes depth on the CPU with OpenCV (stereo matching): its large
    #: OpenCV calls then come right after each wait for a frame.
    cpu_stereo: ClassVar[bool] = False

    @abstractmethod
    def open(self) -> None: ...

    @abstractmethod
    def read(self) -> Frame:
        """The next frame; raises EndOfStream at the end of a finite source."""

    @abstractmethod
    def close(self) -> None: ...

    @classmethod
    def list_devices(cls) -> list[DeviceInfo]:
        """Attached devices this backend can open (none for file and synthetic backends)."""
        return []

    def __enter__(self) -> Camera:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __iter__(self) -> Iterator[Frame]:
        while True:
            try:
                yield self.read()
            except EndOfStream:
                return


@dataclass(frozen=True)
class Backend:
    """A registry entry: where the backend class lives and what it needs."""

    module: str
    cls: str
    summary: str
    sdk: str | None = None
    # A backend that serves the same camera without the SDK (the ZED as a UVC stereo camera).
    fallback: str | None = None
    # The camera profile (config/cameras) of the device, when none is named.
    profile: str = "d435"
    # The keyword options the backend class takes of those the commands offer (replay's walk,
    # the pacing, the synthetic seed and length, a UVC device, a stereo calibration, a serial
    # number, a recording to play back, a camera profile).
    takes: tuple[str, ...] = ("serial", "playback", "profile")

    def load(self) -> type[Camera]:
        module = importlib.import_module(self.module)
        cam: type[Camera] = getattr(module, self.cls)
        return cam


SIDE_BY_SIDE = ("device", "calibration", "serial", "profile", "realtime")

#: The one registry: CLI name -> backend.
REGISTRY: dict[str, Backend] = {
    "replay": Backend(
        "devices.replay",
        "ReplayCamera",
        "a recorded walk folder or .mcap file",
        takes=("walk", "realtime", "loop"),
    ),
    "synthetic": Backend(
        "devices.synthetic.camera",
        "SyntheticCamera",
        "procedural street walks with ground truth",
        takes=("profile", "seed", "frames", "realtime"),
    ),
    "zedmini": Backend(
        "devices.zed",
        "ZedCamera",
        "Stereolabs ZED Mini, live or --playback FILE.svo/.svo2",
        sdk="pyzed.sl",
        fallback="zedmini-uvc",
        profile="zedmini",
    ),
    "zed": Backend(
        "devices.zed",
        "PrgbdCamera",
        "ZED-based pRGB-D sensor (profile prgbd)",
        sdk="pyzed.sl",
        fallback="zed-uvc",
        profile="prgbd",
    ),
    "zedmini-uvc": Backend(
        "devices.sbs",
        "ZedUvcCamera",
        "ZED Mini without the SDK: UVC stereo + factory calibration, depth on the CPU",
        profile="zedmini",
        takes=SIDE_BY_SIDE,
    ),
    "zed-uvc": Backend(
        "devices.sbs",
        "ZedUvcPrgbdCamera",
        "ZED (pRGB-D sensor) without the SDK: UVC stereo, depth on the CPU",
        profile="prgbd",
        takes=SIDE_BY_SIDE,
    ),
    "stereo-uvc": Backend(
        "devices.sbs",
        "SideBySideCamera",
        "any side-by-side USB stereo camera or video + --calibration (assist calibrate)",
        profile="zedmini",
        takes=SIDE_BY_SIDE,
    ),
    "glasses": Backend(
        "devices.uvc",
        "GlassesCamera",
        "smart glasses: UVC colour via OpenCV, depth paired or RGB-only",
        profile="glasses",
        takes=("device", "profile"),
    ),
    "oakd": Backend(
        "devices.oak",
        "OakCamera",
        "Luxonis OAK-D (depthai 3), live or --playback FOLDER",
        sdk="depthai",
        profile="oakd",
    ),
    "d435": Backend(
        "devices.realsense",
        "RealSenseCamera",
        "Intel RealSense D435, live or --playback FILE.db3/.bag",
        sdk="pyrealsense2",
    ),
}


def backend(name: str) -> Backend:
    try:
        return REGISTRY[name]
    except KeyError:
        raise CameraError(
            f"unknown camera '{name}'; known cameras: {', '.join(sorted(REGISTRY))}"
        ) from None


def pick_backend(name: str, without_sdk: bool = False) -> tuple[str, str | None]:
    """The backend to open for camera `name`, and a notice when it is not `name` itself.

    A camera whose SDK is missing (or `without_sdk`: options only the fallback understands,
    such as a calibration file or a side-by-side video) is served by its registry fallback.
    """
    entry = backend(name)
    if entry.fallback is None or entry.sdk is None:
        return name, None
    if without_sdk:
        return entry.fallback, None
    if SDKS[entry.sdk].available():
        return name, None
    return entry.fallback, (
        f"notice: {entry.sdk} is not installed; camera '{name}' runs as '{entry.fallback}': "
        f"{backend(entry.fallback).summary}"
    )


def create_camera(name: str, **options: Any) -> Camera:
    """Instantiate the backend registered as `name` with backend-specific options."""
    entry = backend(name)
    if entry.sdk is not None and not SDKS[entry.sdk].available():
        SDKS[entry.sdk].require(name)
    return entry.load()(**options)
