"""`assist synth` (synthetic walks and stereo pairs) and `assist calibrate`."""

from __future__ import annotations

import argparse
from pathlib import Path

from app.cli.common import board_arg, count_arg, quiet_argument, ranged_arg, rate_arg, size_arg
from devices.schema import ConfigError


def cmd_synth(args: argparse.Namespace) -> int:
    from devices.synthetic.record import render_walk
    from devices.walk import Walk, format_summary

    if args.stereo:
        return _synth_stereo(args)
    out = render_walk(
        Path(args.out),
        args.camera,
        args.seed,
        args.frames,
        size=args.size,
        fps=args.fps,
        ideal=args.ideal,
        steady=args.steady,
        png=args.png,
        overwrite=args.overwrite,
        progress=not args.quiet,
    )
    print(format_summary(Walk.open(out).summary()), end="")
    return 0


def _synth_stereo(args: argparse.Namespace) -> int:
    from devices.stereo import ZED_RESOLUTIONS
    from devices.synthetic.stereo import render_stereo_walk

    out = Path(args.out)
    if out.exists() and not args.overwrite:
        raise ConfigError(f"{out} exists; give --overwrite to replace it, or another --out")
    for flag in ("ideal", "png"):
        if getattr(args, flag):
            raise ConfigError(f"--{flag} does not apply to --stereo (depth is for the matcher)")
    calib = render_stereo_walk(
        out,
        args.camera,
        args.seed,
        args.frames,
        eye_size=args.size or ZED_RESOLUTIONS["VGA"],
        fps=args.fps,
        video=args.video,
        overwrite=args.overwrite,
        progress=not args.quiet,
    )
    files = sorted(p.name for p in out.iterdir())
    print(
        f"{out}: {', '.join(files)}; eyes {calib.size[0]}x{calib.size[1]}, baseline "
        f"{1000 * calib.baseline_m:.0f} mm; try: assist run --camera zedmini --device "
        f"{out / args.video} --calibration {out / ('SN1000.conf' if 'SN1000.conf' in files else 'stereo.yaml')}"
    )
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    from devices.stereo import CalibrationError, calibrate_pairs, load_pairs, write_opencv_yaml

    out = Path(args.out)
    if out.exists() and not args.overwrite:
        raise ConfigError(f"{out} exists; give --overwrite to replace it, or another --out")
    try:
        pairs = load_pairs([Path(s) for s in args.images], every=args.every)
        res = calibrate_pairs(pairs, args.board, args.square_mm / 1000.0)
    except CalibrationError as exc:
        raise ConfigError(str(exc)) from None
    c = res.calibration
    write_opencv_yaml(out, c, res.rms_px)
    print(
        f"{res.pairs_used} of {len(pairs)} views used ({len(res.pairs_rejected)} without the board "
        f"in both eyes); RMS reprojection error {res.rms_px:.3f} px; eyes {c.size[0]}x{c.size[1]}, "
        f"fx {c.K1[0, 0]:.1f} / {c.K2[0, 0]:.1f} px, baseline {1000 * c.baseline_m:.1f} mm"
    )
    if res.rms_px > 1.0:
        print("warning: RMS error above 1 px; retake views (sharper, whole board, more angles)")
    print(f"wrote {out}; use it with: assist run --camera stereo-uvc --calibration {out}")
    return 0


def register_synth(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "synth", help="render a synthetic street walk with ground truth into a walk folder"
    )
    p.add_argument("--camera", default="d435", help="camera profile (config/cameras) [d435]")
    p.add_argument("--frames", type=count_arg, default=300, help="number of frames [300]")
    p.add_argument("--seed", type=int, default=0, help="world, route and sensor seed [0]")
    p.add_argument("--out", required=True, help="walk folder to create")
    p.add_argument(
        "--size", type=size_arg, help="render size WIDTHxHEIGHT [the profile's stream size]"
    )
    p.add_argument("--fps", type=rate_arg, help="frame rate [the profile's]")
    p.add_argument(
        "--ideal", action="store_true", help="exact depth: no noise, holes or range limits"
    )
    p.add_argument("--steady", action="store_true", help="no walking sway or head motion")
    p.add_argument("--png", action="store_true", help="store colour as PNG instead of JPEG")
    p.add_argument(
        "--stereo",
        action="store_true",
        help="a stereo pair instead: OUT/sbs.avi (left|right), its calibration (SN1000.conf, "
        "stereo.yaml) and OUT/walk (the left eye with true depth); --size is one eye's "
        "[672x376, ZED VGA]",
    )
    p.add_argument(
        "--video",
        default="sbs.avi",
        help="--stereo: video file name; .avi is lossless (FFV1), .mp4 is mp4v [sbs.avi]",
    )
    p.add_argument("--overwrite", action="store_true", help="replace an existing walk folder")
    quiet_argument(p)
    p.set_defaults(fn=cmd_synth)


def register_calibrate(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "calibrate",
        help="stereo calibration of a side-by-side camera from checkerboard views",
        description="Find a checkerboard in both halves of side-by-side views and write the "
        "pair's OpenCV stereo calibration (YAML) for --camera stereo-uvc --calibration FILE.",
    )
    p.add_argument("images", nargs="+", help="side-by-side images, folders of them, or videos")
    p.add_argument(
        "--board", type=board_arg, required=True, help="inner corners COLSxROWS, e.g. 9x6"
    )
    p.add_argument(
        "--square-mm",
        type=ranged_arg(float, 1.0, 500.0, "mm"),
        required=True,
        help="side of one square, millimetres",
    )
    p.add_argument("--every", type=count_arg, default=10, help="videos: every N-th frame [10]")
    p.add_argument("--out", default="stereo.yaml", help="calibration file to write [stereo.yaml]")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    p.set_defaults(fn=cmd_calibrate)
