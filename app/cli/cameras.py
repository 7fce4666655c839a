"""Which camera a command opens, and with what: shared by `assist run` and `assist record`."""

from __future__ import annotations

import argparse
import sys

from devices.camera import CameraError


def pick_camera(args: argparse.Namespace) -> None:
    """Set `args.camera` to the backend that serves it here (a ZED without its SDK, or with a
    --calibration file, runs as its UVC stereo backend), printing the notice when it changes."""
    from devices.camera import pick_backend

    name, notice = pick_backend(args.camera, without_sdk=bool(getattr(args, "calibration", None)))
    if notice:
        print(notice, file=sys.stderr)
    args.camera = name


def side_by_side(camera: str) -> bool:
    from devices.camera import backend

    return backend(camera).module == "devices.sbs"


def camera_options(args: argparse.Namespace, camera_profile: str | None) -> dict[str, object]:
    """The backend options `assist record` and `assist run` share, from their arguments."""
    options: dict[str, object]
    if args.camera == "replay":
        if not args.walk:
            raise CameraError("--camera replay needs --walk DIR (a walk folder or .mcap)")
        options = {"walk": args.walk, "realtime": not args.fast}
        if getattr(args, "loop", False):
            options["loop"] = True
    elif args.camera == "synthetic":
        options = {
            "profile": camera_profile or "d435",
            "seed": args.seed,
            "frames": args.frames,
            "realtime": not args.fast,
        }
    elif args.camera == "glasses":
        options = {"device": args.device, "profile": camera_profile}
    elif side_by_side(args.camera):
        options = {
            "device": args.device,
            "calibration": args.calibration,
            "serial": args.serial,
            "profile": camera_profile,
            "realtime": not args.fast,
        }
    else:
        options = {"serial": args.serial, "playback": args.playback, "profile": camera_profile}
    return {k: v for k, v in options.items() if v is not None}


def default_camera_profile(camera: str) -> str:
    return {
        "zedmini": "zedmini",
        "zedmini-uvc": "zedmini",
        "stereo-uvc": "zedmini",
        "zed": "prgbd",
        "zed-uvc": "prgbd",
        "glasses": "glasses",
        "oakd": "oakd",
    }.get(camera, "d435")
