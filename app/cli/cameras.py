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
    """The options `assist record` and `assist run` give the backend: of the values their
    arguments hold, those the backend declares it takes (`Backend.takes`)."""
    from devices.camera import backend

    entry = backend(args.camera)
    if "walk" in entry.takes and not args.walk:
        raise CameraError(f"--camera {args.camera} needs --walk DIR (a walk folder or .mcap)")
    offered: dict[str, object] = {
        "walk": args.walk,
        "realtime": not args.fast,
        "loop": True if getattr(args, "loop", False) else None,
        # a synthetic camera has no device to ask: it renders its declared profile
        "profile": camera_profile or (entry.profile if args.camera == "synthetic" else None),
        "seed": args.seed,
        "frames": args.frames,
        "device": args.device,
        "calibration": getattr(args, "calibration", None),
        "serial": getattr(args, "serial", None),
        "playback": getattr(args, "playback", None),
    }
    return {k: v for k, v in offered.items() if k in entry.takes and v is not None}


def default_camera_profile(camera: str) -> str:
    """The camera profile of a backend's device when none is named (`Backend.profile`)."""
    from devices.camera import backend

    return backend(camera).profile
