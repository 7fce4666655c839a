"""`assist run` (the live loop) and `assist record`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from app.cli.cameras import camera_options, default_camera_profile, pick_camera, side_by_side
from app.cli.common import (
    count_arg,
    device_arguments,
    duration_arg,
    quiet_argument,
)
from config import SAMPLE_WALK
from devices.schema import ConfigError


def _refuse_to_lose(args: argparse.Namespace) -> None:
    """No run writes over a recorded walk unless asked, or into the walk it replays."""
    walk_out = Path(args.out) / "walk"
    if args.record and walk_out.is_dir() and any(walk_out.iterdir()) and not args.overwrite:
        raise ConfigError(
            f"{walk_out} already holds a recorded walk; give --overwrite to replace it, "
            "or another --out"
        )
    if args.camera == "replay":
        from app.profile_try import refuse_inside

        refuse_inside(Path(args.out), Path(args.walk))


def _stream(args: argparse.Namespace) -> tuple[Any, float, int | None]:
    """The camera's info, its frame rate and how many frames the run will take (None: open)."""
    from devices.walk import CameraInfo

    if args.camera == "replay":
        from devices.replay import open_recording

        rec = open_recording(args.walk)
        return rec.meta.camera, rec.meta.fps, args.frames or (None if args.loop else len(rec))
    from devices.camera import resolve_profile

    cp = resolve_profile(args.camera_profile or default_camera_profile(args.camera))
    return CameraInfo(profile=cp.name, model=cp.model), cp.fps, args.frames


def _fast(args: argparse.Namespace) -> bool:
    """--fast paces only sources that are not live; said once where it cannot."""
    from_file = side_by_side(args.camera) and not str(args.device).isdigit()
    fast = bool(args.fast) and (args.camera in ("replay", "synthetic") or from_file)
    if args.fast and not fast:
        print(
            f"notice: --fast only paces replay, synthetic and video files; {args.camera} is live",
            file=sys.stderr,
        )
    return fast


def _haptics(args: argparse.Namespace, profile: Any) -> Any:
    """The --haptics device, opened now (missing is an error before the walk, as a camera);
    a live walk whose profile would reach nobody does not start."""
    from feedback.haptics import open_haptics

    m = profile.modalities
    live_camera = args.camera not in ("replay", "synthetic")
    if live_camera and m.haptics and not (m.sound or m.speech) and not args.haptics:
        raise ConfigError(
            f"profile '{profile.name}' only vibrates and no --haptics device is given, so nothing "
            "would reach the walker; give --haptics serial:PORT or belt, or a profile with sound"
        )
    if not args.haptics:
        return None
    try:
        return open_haptics(args.haptics)
    except RuntimeError as exc:
        raise ConfigError(str(exc)) from None


def _report(args: argparse.Namespace, res: Any, opts: Any) -> int:
    from app.live import format_summary

    for n in res.notices:
        print(f"notice: {n}", file=sys.stderr)
    outputs = ["cues.jsonl", "audio.wav"] + (["overlay.mp4"] if opts.video else [])
    outputs += ["latency.json", "events.jsonl"] + (["walk/"] if opts.record else [])
    outputs += ["haptics.jsonl"] if opts.profile.modalities.haptics else []
    print(format_summary(res))
    print(f"wrote {', '.join(outputs)} to {opts.out}")
    skipped = res.summary["faults"].get("corrupt_frames", 0)
    if res.summary["frames_captured"] == 0 and skipped:
        print(
            f"assist: error: no frame of {args.walk or args.camera} could be read ({skipped} "
            f"skipped; the first reasons are in {opts.out / 'events.jsonl'})",
            file=sys.stderr,
        )
        return 1
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from app.live import LiveLoop, RunOptions
    from app.segment import default_model
    from assist.runtime import Segmenter
    from devices.camera import create_camera
    from feedback.haptics import open_haptics
    from feedback.profile import load_feedback_profile

    if args.camera == "replay" and not args.walk:
        args.walk = str(SAMPLE_WALK)
    pick_camera(args)
    options = camera_options(args, args.camera_profile)
    if args.camera == "replay":
        options["labels"] = False  # ground truth, if the walk has it, is not for the loop
    _refuse_to_lose(args)
    model = Path(args.model) if args.model else default_model()
    profile = load_feedback_profile(args.profile)
    info, fps, total = _stream(args)
    fast = _fast(args)
    opts = RunOptions(
        out=Path(args.out),
        profile=profile,
        fast=fast,
        haptics=_haptics(args, profile),
        haptics_reopen=(lambda: open_haptics(args.haptics)) if args.haptics else None,
        frames=args.frames,
        video=not args.no_video,
        record=args.record,
        overwrite=args.overwrite,
        show=args.show,
        camera_info=info,
        fps=fps,
        total_frames=total,
        progress=not args.quiet,
        repeat_input=sys.stdin if not fast and sys.stdin.isatty() else None,
        pin_threads=not args.no_pin_threads,
    )
    if opts.repeat_input is not None:
        print("press Enter to hear the last cue again", file=sys.stderr)
    # spin="run": onnxruntime's threads spin only within a run, then sleep and leave the
    # cores to the other stages (the stereo matching of the next frame, the planner); with
    # a camera that matches stereo on the CPU the loop adds a session that never spins, for
    # the calls the matching may run beside (app/live/model.py)
    loop = LiveLoop(
        lambda: create_camera(args.camera, **options), lambda: Segmenter(model, spin="run"), opts
    )
    return _report(args, loop.run(), opts)


def cmd_record(args: argparse.Namespace) -> int:
    import datetime

    from app.record import record
    from devices.camera import create_camera
    from devices.replay import ReplayCamera
    from devices.walk import CameraInfo

    pick_camera(args)
    options = camera_options(args, args.camera_profile)
    cam = create_camera(args.camera, **options)
    with cam:
        labels = None
        if isinstance(cam, ReplayCamera):
            assert cam.source is not None
            meta = cam.source.meta
            name, model, fps, labels = meta.camera.profile, meta.camera.model, meta.fps, meta.labels
        else:
            profile = getattr(cam, "profile")  # noqa: B009 - every live and synthetic backend has one
            name, model, fps = profile.name, profile.model, profile.fps
            labels = "assist" if args.camera == "synthetic" else None
        info = CameraInfo(
            profile=name, model=model, serial=getattr(cam, "device_serial", None) or args.serial
        )
        prov = {
            "tool": "assist record",
            "camera": args.camera,
            "created_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(
                timespec="seconds"
            ),
        }
        stats = record(
            cam,
            Path(args.out),
            info,
            fps,
            frames=args.frames,
            seconds=args.seconds,
            labels=labels,
            provenance=prov,
            progress=not args.quiet,
            drop_when_full=not args.fast,
        )
    print(
        f"recorded {stats.frames} frames in {stats.seconds:.1f} s to {args.out}; dropped {stats.dropped}"
    )
    return 0


def register_run(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "run",
        help="the live loop: camera -> segmentation -> cues (sound, speech, vibration) in real time",
        description="Turn a camera (or a replayed walk) into cues in real time. With no arguments "
        "it replays the bundled sample walk with the default model and profile. Writes cues.jsonl, "
        "audio.wav, overlay.mp4, latency.json and events.jsonl to --out.",
    )
    p.add_argument("--camera", default="replay", help="camera backend (assist cameras) [replay]")
    p.add_argument("--walk", help="replay: a walk folder or .mcap [the bundled sample walk]")
    p.add_argument("--model", help="ONNX model [config/models/default.onnx]")
    p.add_argument(
        "--profile", default="default", help="feedback profile: preset or YAML [default]"
    )
    p.add_argument("--out", default="assist-out", help="output folder [assist-out]")
    p.add_argument("--record", action="store_true", help="keep the walk in OUT/walk too")
    p.add_argument(
        "--overwrite", action="store_true", help="--record: replace an existing OUT/walk"
    )
    pace = p.add_mutually_exclusive_group()
    pace.add_argument(
        "--realtime", action="store_true", help="replay/synthetic: at the walk's own pace (default)"
    )
    pace.add_argument(
        "--fast", action="store_true", help="replay/synthetic: as fast as the pipeline goes"
    )
    p.add_argument("--show", action="store_true", help="a window for a sighted helper")
    p.add_argument("--frames", type=count_arg, help="stop after this many frames")
    p.add_argument("--loop", action="store_true", help="replay: start again at the end")
    p.add_argument("--no-video", action="store_true", help="skip overlay.mp4")
    p.add_argument(
        "--no-pin-threads",
        action="store_true",
        help="leave every thread to the OS (by default, in real time with a stereo camera "
        "matched on the CPU, the capture thread keeps one core and OpenCV's workers the others, "
        "so the depth of each frame is not delayed)",
    )
    p.add_argument(
        "--haptics",
        metavar="DEVICE",
        help="live vibration for profiles with haptics: serial:PORT[@BAUD] (one line per pulse, "
        "M<motor>:<0-255>:<ms>) or belt[:MOTORS] (feelSpace naviBelt via pybelt); a device "
        "lost mid-walk is announced and reopened",
    )
    p.add_argument("--camera-profile", help="camera profile for live and synthetic cameras")
    p.add_argument("--seed", type=int, default=0, help="synthetic: seed [0]")
    device_arguments(p)
    quiet_argument(p)
    p.set_defaults(fn=cmd_run)


def register_record(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "record", help="record a camera into a walk folder (background writer, crash-safe)"
    )
    p.add_argument("--camera", required=True, help="camera backend (assist cameras)")
    p.add_argument("--out", required=True, help="walk folder to create")
    p.add_argument("--walk", help="replay: the walk folder or .mcap to play")
    p.add_argument("--camera-profile", help="camera profile (synthetic, d435, the stereo backends)")
    p.add_argument("--seed", type=int, default=0, help="synthetic: seed [0]")
    device_arguments(p)
    p.add_argument("--frames", type=count_arg, help="stop after this many frames")
    p.add_argument("--seconds", type=duration_arg, help="stop after this many seconds")
    p.add_argument(
        "--fast",
        action="store_true",
        help="replay/synthetic: as fast as possible, not in real time",
    )
    quiet_argument(p)
    p.set_defaults(fn=cmd_record)
