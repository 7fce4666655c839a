"""`assist cameras` and `assist walk info|view|export|import`."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from app.cli.common import (
    count_arg,
    quiet_argument,
)
from devices.walk import WalkError


def cmd_cameras(args: argparse.Namespace) -> int:
    from devices.camera import REGISTRY, SDKS
    from devices.profiles import profile_names

    print("camera backends (assist ... --camera NAME):")
    for name, entry in sorted(REGISTRY.items()):
        print(f"  {name:<10} {entry.summary}")
        try:
            devices = entry.load().list_devices()
        except Exception as exc:  # an SDK's own error while enumerating: say it, list the rest
            print(f"             (cannot list devices: {exc})")
            continue
        for d in devices:
            print(f"             attached: {d.model} serial {d.serial} {d.detail}")
    print("camera SDKs:")
    for module, sdk in SDKS.items():
        state = "installed" if sdk.available() else f"missing - {sdk.install}"
        print(f"  {module:<13} {state}")
    print(f"camera profiles (config/cameras): {', '.join(profile_names())}")
    return 0


def cmd_walk_info(args: argparse.Namespace) -> int:
    from devices.replay import open_recording
    from devices.walk import Walk, format_summary

    rec = open_recording(args.walk)
    if not isinstance(rec, Walk):
        print(
            f"{args.walk}: rosbag2/MCAP recording, {len(rec)} frames, "
            f"{rec.intrinsics.width}x{rec.intrinsics.height}; `assist walk import` converts it"
        )
        return 0
    summary = rec.summary()
    if args.json:
        print(json.dumps(summary, indent=1))
    else:
        print(format_summary(summary), end="")
    return 1 if summary["problems"] and args.strict else 0


def cmd_walk_view(args: argparse.Namespace) -> int:
    from app.profile_try import refuse_inside
    from app.viewer import write_view
    from devices.labels import load_label_set
    from devices.replay import open_recording
    from devices.walk import FrameProblem, Walk

    refuse_inside(Path(args.out), Path(args.walk))
    rec = open_recording(args.walk)
    labels = load_label_set(rec.meta.labels) if rec.meta.labels else None
    problems: list[FrameProblem] = []
    frames = (
        rec.frames(problems) if isinstance(rec, Walk) else (rec.frame(k) for k in range(len(rec)))
    )
    n = write_view(frames, Path(args.out), labels, rec.meta.fps, len(rec), args.rows)
    for p in problems:
        print(f"skipped: {p.message}", file=sys.stderr)
    print(f"wrote {args.out} ({n} frames)")
    return 0


def cmd_walk_export(args: argparse.Namespace) -> int:
    from devices.rosbag import export_mcap
    from devices.walk import Walk

    mcap = export_mcap(Walk.open(args.walk), args.out, progress=not args.quiet)
    print(f"wrote {mcap} (rosbag2 folder {args.out}; open the .mcap in Foxglove or Rerun)")
    return 0


def cmd_walk_import(args: argparse.Namespace) -> int:
    from devices.rosbag import import_mcap
    from devices.walk import CameraInfo, Walk, format_summary

    src = Path(args.file)
    if not src.exists():
        raise WalkError(f"{src}: no such file")
    backends = {".db3": "d435", ".bag": "d435", ".svo": "zedmini", ".svo2": "zedmini"}
    if src.suffix in backends:
        from app.record import record
        from devices.camera import create_camera

        cam = create_camera(backends[src.suffix], playback=src)
        with cam:
            profile = getattr(cam, "profile")  # noqa: B009 - the live backends all carry one
            info = CameraInfo(
                profile=profile.name,
                model=str(getattr(cam, "model", profile.model)),
                serial=getattr(cam, "device_serial", None),
            )
            stats = record(
                cam,
                Path(args.out),
                info,
                fps=profile.fps,
                provenance={"tool": "assist walk import", "imported_from": str(src)},
                progress=not args.quiet,
                drop_when_full=False,
            )
        print(f"imported {stats.frames} frames from {src}")
        walk = Walk.open(args.out)
    elif src.suffix == ".mcap" or (src.is_dir() and (src / "metadata.yaml").exists()):
        walk = import_mcap(src, args.out, progress=not args.quiet)
    else:
        raise WalkError(
            f"{src}: cannot import this kind of file; supported: .mcap, a rosbag2 folder, RealSense .db3 or .bag"
        )
    print(format_summary(walk.summary()), end="")
    return 0


def register_cameras(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("cameras", help="list camera backends, attached devices, SDKs and profiles")
    p.set_defaults(fn=cmd_cameras)


def register_walk(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    walk = sub.add_parser("walk", help="inspect, view, export and import recorded walks")
    wsub = walk.add_subparsers(dest="walk_command", required=True, metavar="ACTION")
    p = wsub.add_parser("info", help="frames, intrinsics, depth range and problems of a walk")
    p.add_argument("walk", help="walk folder (or .mcap)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--strict", action="store_true", help="exit 1 if any frame is unreadable")
    p.set_defaults(fn=cmd_walk_info)
    p = wsub.add_parser("view", help="video or contact sheet of colour | depth | labels")
    p.add_argument("walk", help="walk folder (or .mcap)")
    p.add_argument(
        "--out", required=True, help="output .mp4/.avi (every frame) or .png/.jpg (a sheet)"
    )
    p.add_argument("--rows", type=count_arg, default=6, help="frames on a contact sheet [6]")
    p.set_defaults(fn=cmd_walk_view)
    p = wsub.add_parser(
        "export", help="write a walk as rosbag2 with MCAP storage (Foxglove, Rerun)"
    )
    p.add_argument("walk", help="walk folder")
    p.add_argument("--out", required=True, help="rosbag2 folder to create")
    quiet_argument(p)
    p.set_defaults(fn=cmd_walk_export)
    p = wsub.add_parser(
        "import",
        help="convert a recording (.mcap, rosbag2 folder, RealSense .db3/.bag) into a walk folder",
    )
    p.add_argument("file", help="recording to convert")
    p.add_argument("--out", required=True, help="walk folder to create")
    quiet_argument(p)
    p.set_defaults(fn=cmd_walk_import)
