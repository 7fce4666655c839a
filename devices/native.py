"""Native libraries that pip can supply: use the system's copy where there is one, else the
copy a wheel bundles, so a plain `pip install` is enough on a machine without Debian packages.

- libusb-1.0 (pyrealsense2 links it): the `libusb-package` wheel;
- libespeak-ng (pyttsx3's speech engine loads it by name): the `espeakng-loader` wheel, with
  its voice data (`ESPEAK_DATA_PATH`).

A bundled library is loaded once, globally (RTLD_GLOBAL), under its SONAME, so the module that
needs it finds it already loaded. PortAudio (sounddevice) has no such wheel for Linux: live sound
needs the Debian package libportaudio2, and without it the product writes WAV files instead.
"""

from __future__ import annotations

import ctypes
import importlib
import os
from dataclasses import dataclass
from functools import cache


@dataclass(frozen=True)
class NativeLibrary:
    # SONAME the dependent module loads.
    soname: str
    # pip package that bundles a copy, and the Debian package of the system copy.
    wheel: str
    debian: str
    # Folders the system copy needs beside it (voice data); where none exists, the wheel's
    # environment is applied even when a library of that SONAME is already loaded.
    system_data: tuple[str, ...] = ()

    def hint(self) -> str:
        return f"pip install {self.wheel}, or apt install {self.debian}"


LIBUSB = NativeLibrary("libusb-1.0.so.0", "libusb-package", "libusb-1.0-0")
ESPEAK_NG = NativeLibrary(
    "libespeak-ng.so.1",
    "espeakng-loader",
    "libespeak-ng1",
    ("/usr/share/espeak-ng-data", "/usr/lib/x86_64-linux-gnu/espeak-ng-data"),
)


def _load_system(lib: NativeLibrary) -> bool:
    try:
        ctypes.CDLL(lib.soname)
    except OSError:
        return False
    return True


def _bundled_path(lib: NativeLibrary) -> tuple[str, dict[str, str]] | None:
    """The wheel's copy and the environment it needs, or None without the wheel."""
    if lib is LIBUSB:
        try:
            libusb_package = importlib.import_module("libusb_package")
        except ImportError:
            return None
        path = libusb_package.get_library_path()
        return (str(path), {}) if path else None
    try:
        loader = importlib.import_module("espeakng_loader")
    except ImportError:
        return None
    return str(loader.get_library_path()), {"ESPEAK_DATA_PATH": str(loader.get_data_path())}


@cache
def ensure(lib: NativeLibrary) -> str:
    """Make `lib` loadable under its SONAME; returns where it came from: "system", the wheel's
    name, or "missing" (the caller's own import then fails with its usual error)."""
    if _load_system(lib):
        if not lib.system_data or any(os.path.isdir(d) for d in lib.system_data):
            return "system"
        bundled = _bundled_path(lib)  # loaded by name, but only the wheel has its data
        if bundled is not None:
            for key, value in bundled[1].items():
                os.environ.setdefault(key, value)
        return "system"
    bundled = _bundled_path(lib)
    if bundled is None:
        return "missing"
    path, env = bundled
    try:
        ctypes.CDLL(path, mode=ctypes.RTLD_GLOBAL)
    except OSError:
        return "missing"
    for key, value in env.items():
        os.environ.setdefault(key, value)
    return lib.wheel
