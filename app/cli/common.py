"""Shared pieces of the command line: argument types, device options, error lines."""

from __future__ import annotations

import argparse
import errno
from collections.abc import Callable
from pathlib import Path

from devices.camera import CameraError
from devices.schema import ConfigError
from devices.walk import WalkError

#: Errors that are the user's to fix: printed as one line, exit code 2, no traceback.
USER_ERRORS: tuple[type[Exception], ...] = (
    CameraError,
    ConfigError,
    WalkError,
)


def ranged_arg(kind: type, low: float, high: float, what: str) -> Callable[[str], float]:
    """An argparse type: a number of `kind` within [low, high], else a one-line error."""

    def parse(text: str) -> float:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got '{text}'") from None
        if not (low <= value <= high) or value != value:  # NaN fails both ways
            raise argparse.ArgumentTypeError(
                f"expected {what} from {low:g} to {high:g}, got {text}"
            )
        return value

    return parse


count_arg = ranged_arg(int, 1, 10**7, "a whole number")


threads_arg = ranged_arg(int, 1, 256, "a number of threads")


rate_arg = ranged_arg(float, 0.1, 1000.0, "a frame rate in Hz")


duration_arg = ranged_arg(float, 0.01, 10**6, "a duration in seconds")


MAX_SIDE = 8192  # pixels: larger sizes are a typo, not a camera


def board_arg(text: str) -> tuple[int, int]:
    try:
        cols, rows = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected inner corners COLSxROWS such as 9x6, got '{text}'"
        ) from None
    if not (2 <= cols <= 64 and 2 <= rows <= 64):
        raise argparse.ArgumentTypeError(f"board {text}: expected 2 to 64 corners each way")
    return cols, rows


def size_arg(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected WIDTHxHEIGHT such as 320x240, got '{text}'"
        ) from None
    if w < 16 or h < 16:
        raise argparse.ArgumentTypeError(f"size {text} is too small (at least 16x16)")
    if w > MAX_SIDE or h > MAX_SIDE:
        raise argparse.ArgumentTypeError(
            f"size {text} is too large (at most {MAX_SIDE}x{MAX_SIDE})"
        )
    return w, h


def quiet_argument(p: argparse.ArgumentParser, what: str = "no progress bar") -> None:
    """`-q/--quiet`, the one spelling every long-running command takes."""
    p.add_argument("-q", "--quiet", action="store_true", help=what)


def device_arguments(p: argparse.ArgumentParser) -> None:
    """The options that pick a live camera's device, shared by `run` and `record`."""
    p.add_argument("--serial", help="live cameras: serial number of the device to open")
    p.add_argument(
        "--playback",
        help="d435/zedmini/zed/oakd: a recording (.db3/.bag, .svo, OAK folder) instead of a "
        "live camera",
    )
    p.add_argument(
        "--device",
        default="0",
        help="glasses and the *-uvc stereo cameras: UVC device index or path, or a video file [0]",
    )
    p.add_argument(
        "--calibration",
        help="zedmini/zed without the ZED SDK, stereo-uvc: the pair's calibration, a ZED "
        "SN<serial>.conf or an OpenCV stereo YAML (assist calibrate) [a ZED's is looked up "
        "by --serial; see docs/cameras.md]",
    )


def check_out(out: str | None) -> None:
    """An --out path whose parents include a file cannot be made: say so before any work."""
    if not out:
        return
    for parent in Path(out).parents:
        if parent.exists():
            if not parent.is_dir():
                raise ConfigError(f"--out {out}: {parent} is a file, not a folder")
            return


def os_error_line(exc: OSError) -> str:
    """'PATH: what went wrong' for an OSError, naming the file where the error knows it."""
    if exc.errno is None:  # raised with a message of our own
        return str(exc)
    what = exc.strerror or type(exc).__name__
    if exc.errno == errno.ENOSPC:
        what = "disk full"
    elif exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        what = f"cannot write or read here ({exc.strerror})"
    if exc.filename is None:
        return f"{what} ({exc})" if str(exc) != what else what
    return f"{exc.filename}: {what}"
