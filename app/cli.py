"""`assist`: one command line for the whole product (subcommands below; `assist -h`)."""

from __future__ import annotations

import argparse
import errno
import json
import logging
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from config import SAMPLE_WALK
from devices.camera import CameraError
from devices.schema import ConfigError
from devices.walk import WalkError

if TYPE_CHECKING:
    from assist.eval.evaluate import Method, Sample
    from devices.labels import LabelSet

#: Errors that are the user's to fix: printed as one line, exit code 2, no traceback.
USER_ERRORS: tuple[type[Exception], ...] = (
    CameraError,
    ConfigError,
    WalkError,
)


def _ranged(kind: type, low: float, high: float, what: str) -> Callable[[str], float]:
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


_count = _ranged(int, 1, 10**7, "a whole number")
_threads = _ranged(int, 1, 256, "a number of threads")
_rate = _ranged(float, 0.1, 1000.0, "a frame rate in Hz")
_duration = _ranged(float, 0.01, 10**6, "a duration in seconds")
MAX_SIDE = 8192  # pixels: larger sizes are a typo, not a camera


def _board(text: str) -> tuple[int, int]:
    try:
        cols, rows = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected inner corners COLSxROWS such as 9x6, got '{text}'"
        ) from None
    if not (2 <= cols <= 64 and 2 <= rows <= 64):
        raise argparse.ArgumentTypeError(f"board {text}: expected 2 to 64 corners each way")
    return cols, rows


def _size(text: str) -> tuple[int, int]:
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


def pick_camera(args: argparse.Namespace) -> None:
    """Set `args.camera` to the backend that serves it here (a ZED without its SDK, or with a
    --calibration file, runs as its UVC stereo backend), printing the notice when it changes."""
    from devices.camera import pick_backend

    name, notice = pick_backend(args.camera, without_sdk=bool(getattr(args, "calibration", None)))
    if notice:
        print(notice, file=sys.stderr)
    args.camera = name


def _side_by_side(camera: str) -> bool:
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
    elif _side_by_side(args.camera):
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


def cmd_run(args: argparse.Namespace) -> int:
    from app.live import LiveLoop, RunOptions, format_summary
    from app.segment import default_model
    from assist.runtime import Segmenter
    from devices.camera import create_camera
    from devices.replay import open_recording
    from devices.walk import CameraInfo
    from feedback.profile import load_feedback_profile

    if args.camera == "replay" and not args.walk:
        args.walk = str(SAMPLE_WALK)
    pick_camera(args)
    options = camera_options(args, args.camera_profile)
    if args.camera == "replay":
        options["labels"] = False  # ground truth, if the walk has it, is not for the loop
    walk_out = Path(args.out) / "walk"
    if args.record and walk_out.is_dir() and any(walk_out.iterdir()) and not args.overwrite:
        raise ConfigError(
            f"{walk_out} already holds a recorded walk; give --overwrite to replace it, "
            "or another --out"
        )
    if args.camera == "replay":
        from app.profile_try import refuse_inside

        refuse_inside(Path(args.out), Path(args.walk))
    model = Path(args.model) if args.model else default_model()
    profile = load_feedback_profile(args.profile)
    info, fps, total = None, 15.0, args.frames
    if args.camera == "replay":
        rec = open_recording(args.walk)
        info, fps = rec.meta.camera, rec.meta.fps
        total = total or (None if args.loop else len(rec))
    else:
        from devices.camera import resolve_profile

        cp = resolve_profile(args.camera_profile or _default_camera_profile(args.camera))
        info, fps = CameraInfo(profile=cp.name, model=cp.model), cp.fps
    from_file = _side_by_side(args.camera) and not str(args.device).isdigit()
    fast = args.fast and (args.camera in ("replay", "synthetic") or from_file)
    if args.fast and not fast:
        print(
            f"notice: --fast only paces replay, synthetic and video files; {args.camera} is live",
            file=sys.stderr,
        )
    from feedback.haptics import open_haptics

    haptics = None
    m = profile.modalities
    live_camera = args.camera not in ("replay", "synthetic")
    if live_camera and m.haptics and not (m.sound or m.speech) and not args.haptics:
        raise ConfigError(
            f"profile '{profile.name}' only vibrates and no --haptics device is given, so nothing "
            "would reach the walker; give --haptics serial:PORT or belt, or a profile with sound"
        )
    if args.haptics:
        try:  # a device asked for and missing is an error now, like a camera, not mid-walk
            haptics = open_haptics(args.haptics)
        except RuntimeError as exc:
            raise ConfigError(str(exc)) from None
    opts = RunOptions(
        out=Path(args.out),
        profile=profile,
        fast=fast,
        haptics=haptics,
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
    )
    if opts.repeat_input is not None:
        print("press Enter to hear the last cue again", file=sys.stderr)
    # spin=False: idle onnxruntime threads sleep and leave the cores to the other stages
    loop = LiveLoop(
        lambda: create_camera(args.camera, **options), lambda: Segmenter(model, spin=False), opts
    )
    res = loop.run()
    for n in res.notices:
        print(f"notice: {n}", file=sys.stderr)
    outputs = ["cues.jsonl", "audio.wav"] + (["overlay.mp4"] if opts.video else [])
    outputs += ["latency.json", "events.jsonl"] + (["walk/"] if opts.record else [])
    outputs += ["haptics.jsonl"] if profile.modalities.haptics else []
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


def _default_camera_profile(camera: str) -> str:
    return {
        "zedmini": "zedmini",
        "zedmini-uvc": "zedmini",
        "stereo-uvc": "zedmini",
        "zed": "prgbd",
        "zed-uvc": "prgbd",
        "glasses": "glasses",
        "oakd": "oakd",
    }.get(camera, "d435")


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


def cmd_bench(args: argparse.Namespace) -> int:
    from app.bench import run_bench

    return run_bench(args)


def cmd_train(args: argparse.Namespace) -> int:
    from assist.train import load_config, train

    cfg = load_config(args.config)
    last = train(cfg, Path(args.out), resume=args.resume, progress=not args.quiet)
    if last and int(os.environ.get("RANK", "0")) == 0:
        print(
            f"done: {last.get('global_epoch')} epochs, last loss {last.get('loss', float('nan')):.4f}; "
            f"checkpoints, log.jsonl and curves.png in {args.out}"
        )
    return 0


def cmd_teach(args: argparse.Namespace) -> int:
    import tempfile

    from assist.data.datasets import open_source
    from assist.teach import teach
    from assist.train import load_config, prepare_synthetic
    from devices.labels import load_label_set

    cfg = load_config(args.config)
    labels = load_label_set(cfg.label_set)
    if cfg.synthetic is not None:
        prepare_synthetic(cfg.synthetic, progress=not args.quiet)
    datasets = [open_source(s, labels) for s in cfg.train]
    out = Path(args.out or (cfg.distill.cache if cfg.distill else ""))
    if not str(out) or str(out) == ".":
        raise ConfigError(f"{args.config}: no distill.cache in the recipe; give --out DIR")
    with tempfile.TemporaryDirectory() as tmp:
        teacher = Path(args.teacher)
        if teacher.suffix == ".pt":
            from assist.export import export_onnx, load_checkpoint

            ck = load_checkpoint(teacher)
            if args.size:
                ck.meta.width, ck.meta.height = args.size
            teacher = export_onnx(ck.model, ck.meta, Path(tmp) / "teacher.onnx")
        info = teach(
            cfg.train,
            datasets,
            labels,
            teacher,
            out,
            stride=args.stride,
            temperature=args.temperature,
            confident=args.confident,
            threads=args.threads,
            progress=not args.quiet,
        )
    n = sum(s["images"] for s in info["sources"])
    print(
        f"wrote soft labels of {n} images ({info['teacher_model']} at "
        f"{info['teacher_input'][0]}x{info['teacher_input'][1]}, 1/{args.stride} resolution) to {out}"
    )
    return 0


def _model_methods(paths: list[str], threads: int | None) -> list[Method]:
    """Evaluation methods for ONNX files or checkpoints (exported to a temporary ONNX)."""
    import tempfile

    from assist.eval.evaluate import ModelMethod

    methods: list[Method] = []
    for p in paths:
        if p.endswith(".pt"):
            from assist.export import export_onnx, load_checkpoint

            ck = load_checkpoint(p)
            with tempfile.TemporaryDirectory() as tmp:  # onnxruntime holds the model in memory
                onnx_path = Path(tmp) / f"{Path(p).stem}.onnx"
                export_onnx(ck.model, ck.meta, onnx_path)
                methods.append(ModelMethod(onnx_path, name=Path(p).stem, threads=threads))
        else:
            methods.append(ModelMethod(p, threads=threads))
    return methods


def _data_samples(spec: str, labels: LabelSet) -> Iterator[Sample]:
    """KIND:ROOT[:SPLIT] -> evaluation samples in `labels` (walks keep depth and intrinsics)."""
    from assist.data.datasets import SourceConfig, WalkDataset, open_source
    from assist.eval.evaluate import Sample

    parts = spec.split(":")
    if len(parts) not in (2, 3):
        raise ConfigError(
            f"--data '{spec}': expected KIND:ROOT[:SPLIT], e.g. camvid:../shared/data/camvid:val"
        )
    kind, root = parts[0], parts[1]
    split = parts[2] if len(parts) == 3 else "val"
    ds = open_source(SourceConfig(kind=kind, root=root, split=split), labels)
    if isinstance(ds, WalkDataset):
        for w_idx, k in ds.items:
            f = ds.walks[w_idx].frame(k)
            assert f.labels is not None
            yield Sample(
                f.color,
                ds.luts[w_idx][f.labels],
                f.depth,
                f.intrinsics,
                f.imu.gravity if f.imu else None,
            )
    else:
        for k in range(len(ds)):
            rgb, lab = ds.load(k)
            yield Sample(rgb, lab)


def cmd_eval(args: argparse.Namespace) -> int:
    from app.segment import DEFAULT_MODEL
    from assist.eval.evaluate import DepthMethod, evaluate
    from devices.labels import load_label_set

    models = list(args.model or [])
    if args.suite == "paper":
        from assist.eval.study import run_study

        if not models:
            if not DEFAULT_MODEL.exists():
                raise ConfigError(f"no --model given and no default model at {DEFAULT_MODEL}")
            models = [str(DEFAULT_MODEL)]
        path = run_study(
            _model_methods(models, args.threads),
            Path(args.out),
            frames=args.frames,
            progress=not args.quiet,
        )
        print(f"wrote {path} (with fig6_range_accuracy.png and results.json)")
        return 0
    if not args.data:
        raise ConfigError("give --data KIND:ROOT[:SPLIT] (or --suite paper)")
    methods = _model_methods(models, args.threads) + [
        DepthMethod(m, fill=args.fill) for m in (args.method or [])
    ]
    if not methods:
        raise ConfigError("give --model FILE and/or --method ransac|freespace")
    labels = load_label_set("assist")
    report: dict[str, object] = {}
    for m in methods:
        if args.suite == "robustness":
            from assist.eval.robustness import run_suite

            samples = [s for spec in args.data for s in _data_samples(spec, labels)]
            rows = run_suite(m, samples, labels)
            report[m.name] = rows
            print(f"{m.name}: robustness")
            for r in rows:
                print(
                    f"  {r['perturbation']:<13} {r['strength']:<14} tPA {r['tPA']}  mPA {r.get('mPA')}  "
                    f"drop {r.get('tPA_drop', '')}"
                )
            continue
        for spec in args.data:
            s = evaluate(m, _data_samples(spec, labels), labels).summary()
            report[f"{m.name} on {spec}"] = s
            line = f"{m.name} on {spec}: {s['frames']} images, tPA {s['tPA']}"
            if "mIoU" in s:
                line += (
                    f", traversable IoU {s['traversable_IoU']}, mIoU {s['mIoU']}, mPA {s['mPA']}"
                )
                line += ", IoU " + ", ".join(
                    f"{k} {v}" for k, v in s["iou"].items() if v is not None
                )
            print(line)
    if args.suite == "data" and len(args.data) > 1:
        from assist.eval.metrics import mv_cv

        for m in methods:
            vals = [
                float(v["tPA"])
                for k, v in report.items()
                if k.startswith(f"{m.name} on ") and isinstance(v, dict) and v["tPA"] is not None
            ]
            mv, cv = mv_cv(vals)
            report[f"{m.name} tPA across sources"] = {"MV": mv, "CV": cv}
            print(f"{m.name}: tPA across {len(vals)} sources MV {mv:.4f}, CV {cv:.4f}")
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1))
        print(f"wrote {args.json}")
    return 0


def cmd_profile_try(args: argparse.Namespace) -> int:
    from app.profile_try import try_profile
    from feedback.profile import load_feedback_profile

    prof = load_feedback_profile(args.profile)
    res = try_profile(
        Path(args.walk),
        prof,
        Path(args.out),
        model=Path(args.model) if args.model else None,
        frames=args.frames,
        progress=not args.quiet,
    )
    for notice in res.notices:
        print(f"notice: {notice}", file=sys.stderr)
    s = res.stats
    print(
        f"{prof.name}: {s['cues']} cues in {s['duration_s']:.1f} s ({s['cues_per_minute']:.1f}/min), "
        f"longest silence {s['longest_silence_s']:.1f} s, {len(s['warnings'])} warnings; "
        f"wrote cues.jsonl, audio.wav, overlay.mp4, stats.json to {args.out}"
    )
    if args.play:
        from app.profile_try import play_wav

        why = play_wav(Path(args.out) / "audio.wav")
        if why:
            print(f"notice: {why}", file=sys.stderr)
    return 0


def cmd_profile_diff(args: argparse.Namespace) -> int:
    from app.profile_try import diff_rows, try_profile
    from feedback.profile import load_feedback_profile

    out = Path(args.out)
    rows = []
    for name in (args.a, args.b):
        prof = load_feedback_profile(name)
        res = try_profile(
            Path(args.walk), prof, out / prof.name, frames=args.frames, progress=not args.quiet
        )
        rows.append((prof.name, res.stats))
    print(f"{'':<22}" + "".join(f"{n:>16}" for n, _ in rows))
    for label, values in diff_rows([st for _, st in rows]):
        print(f"{label:<22}" + "".join(f"{v:>16.4g}" for v in values))
    print(f"outputs of each profile in {out}/<profile>/")
    return 0


def cmd_profile_new(args: argparse.Namespace) -> int:
    from app.profile_try import new_profile

    path = new_profile(args.name, args.from_preset, Path(args.out or f"{args.name}.yaml"))
    print(f"wrote {path}; edit it, then: assist profile try WALK --profile {path}")
    return 0


def cmd_studio(args: argparse.Namespace) -> int:
    from app.studio.serve import serve

    return serve(
        Path(args.walks),
        Path(args.profiles),
        Path(args.out),
        host=args.host,
        port=args.port,
        model=Path(args.model) if args.model else None,
    )


def cmd_models(args: argparse.Namespace) -> int:
    from assist.models import REGISTRY, create_model
    from assist.models.stats import count_macs, count_params

    w, h = args.size
    print(
        f"{'model':<15} {'params (M)':>10} {'GMACs @ ' + f'{w}x{h}':>15}  ({args.classes} classes)"
    )
    for name, spec in REGISTRY.items():
        model = create_model(name, args.classes)
        print(
            f"{name:<15} {count_params(model) / 1e6:>10.3f} {count_macs(model, w, h) / 1e9:>15.2f}  {spec.summary}"
        )
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    import numpy as np
    import torch

    from assist.export import export_onnx, load_checkpoint, quantize_int8
    from assist.runtime import Segmenter

    ckpt = load_checkpoint(args.checkpoint)
    meta = ckpt.meta
    if args.size:
        meta.width, meta.height = args.size
    out = export_onnx(ckpt.model, meta, args.out)
    x = np.random.default_rng(0).standard_normal((1, 3, meta.height, meta.width)).astype(np.float32)
    with torch.inference_mode():
        ref = ckpt.model(torch.from_numpy(x)).numpy()
    seg = Segmenter(out)
    got = seg.logits(x)
    err = float(np.abs(got - ref).max())
    # Pass: every pixel's class agrees and no logit is off by more than 0.01 % of the logits'
    # range (float32 sums over a deep network differ near zero crossings, where an element-wise
    # relative tolerance means nothing; an export bug is off by whole percent).
    scale = max(1.0, float(np.abs(ref).max()))
    agree = float((got.argmax(1) == ref.argmax(1)).mean())
    outside = float((np.abs(got - ref) > 1e-5 + 1e-3 * np.abs(ref)).mean())
    ok = agree == 1.0 and err <= 1e-4 * scale
    print(
        f"wrote {out}: {meta.model}, {meta.width}x{meta.height}, {len(meta.label_set.classes)} classes "
        f"({meta.label_set.name}); onnxruntime vs torch: max |diff| {err:.2e} ({err / scale:.1e} of the "
        f"logit range), classes agree on {100 * agree:.2f} % of pixels, {100 * outside:.3f} % of logits "
        f"outside rtol 1e-3 / atol 1e-5 ({'ok' if ok else 'OUT OF TOLERANCE'})"
    )
    if args.int8:
        import cv2

        from app.segment import find_images

        if not args.calibration:
            raise ConfigError(
                "--int8 needs --calibration DIR (images like the ones the model will see)"
            )
        images = find_images(args.calibration)[: args.calibration_images]
        batches = []
        for p in images:
            bgr = cv2.imread(str(p), cv2.IMREAD_COLOR)
            if bgr is not None:
                batches.append(seg.preprocess(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)))
        q = Path(args.out).with_name(Path(args.out).stem + "-int8.onnx")
        quantize_int8(out, q, batches)
        print(
            f"wrote {q}: static int8 (QDQ, per-channel weights), calibrated on {len(batches)} images"
        )
    return 0 if ok else 1


def cmd_segment(args: argparse.Namespace) -> int:
    from app.segment import default_model, find_images, segment_images
    from assist.runtime import Segmenter

    images = find_images(args.inputs)
    segmenter = Segmenter(args.model or default_model(), threads=args.threads)
    problems = segment_images(images, Path(args.out), segmenter, progress=not args.quiet)
    if problems and len(problems) == len(images):
        more = f" (and {len(problems) - 1} more unreadable inputs)" if len(problems) > 1 else ""
        print(f"assist: error: {problems[0]}{more}", file=sys.stderr)
        return 2
    for p in problems:
        print(f"skipped: {p}", file=sys.stderr)
    print(
        f"wrote {len(images) - len(problems)} class maps and overlays to {args.out} "
        f"(model {segmenter.meta.model}, {segmenter.meta.width}x{segmenter.meta.height})"
    )
    return 0


def _device_arguments(p: argparse.ArgumentParser) -> None:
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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="assist",
        description="Wearable RGB-D navigation aid: cameras, walks, segmentation and feedback.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log more")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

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
    p.add_argument("--frames", type=_count, help="stop after this many frames")
    p.add_argument("--loop", action="store_true", help="replay: start again at the end")
    p.add_argument("--no-video", action="store_true", help="skip overlay.mp4")
    p.add_argument(
        "--haptics",
        metavar="DEVICE",
        help="live vibration for profiles with haptics: serial:PORT[@BAUD] (one line per pulse, "
        "M<motor>:<0-255>:<ms>) or belt[:MOTORS] (feelSpace naviBelt via pybelt); a device "
        "lost mid-walk is announced and reopened",
    )
    p.add_argument("--camera-profile", help="camera profile for live and synthetic cameras")
    p.add_argument("--seed", type=int, default=0, help="synthetic: seed [0]")
    _device_arguments(p)
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(fn=cmd_run)

    p = sub.add_parser("cameras", help="list camera backends, attached devices, SDKs and profiles")
    p.set_defaults(fn=cmd_cameras)

    p = sub.add_parser(
        "synth", help="render a synthetic street walk with ground truth into a walk folder"
    )
    p.add_argument("--camera", default="d435", help="camera profile (config/cameras) [d435]")
    p.add_argument("--frames", type=_count, default=300, help="number of frames [300]")
    p.add_argument("--seed", type=int, default=0, help="world, route and sensor seed [0]")
    p.add_argument("--out", required=True, help="walk folder to create")
    p.add_argument(
        "--size", type=_size, help="render size WIDTHxHEIGHT [the profile's stream size]"
    )
    p.add_argument("--fps", type=_rate, help="frame rate [the profile's]")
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
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(fn=cmd_synth)

    p = sub.add_parser(
        "calibrate",
        help="stereo calibration of a side-by-side camera from checkerboard views",
        description="Find a checkerboard in both halves of side-by-side views and write the "
        "pair's OpenCV stereo calibration (YAML) for --camera stereo-uvc --calibration FILE.",
    )
    p.add_argument("images", nargs="+", help="side-by-side images, folders of them, or videos")
    p.add_argument("--board", type=_board, required=True, help="inner corners COLSxROWS, e.g. 9x6")
    p.add_argument(
        "--square-mm",
        type=_ranged(float, 1.0, 500.0, "mm"),
        required=True,
        help="side of one square, millimetres",
    )
    p.add_argument("--every", type=_count, default=10, help="videos: every N-th frame [10]")
    p.add_argument("--out", default="stereo.yaml", help="calibration file to write [stereo.yaml]")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    p.set_defaults(fn=cmd_calibrate)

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
    p.add_argument("--rows", type=_count, default=6, help="frames on a contact sheet [6]")
    p.set_defaults(fn=cmd_walk_view)
    p = wsub.add_parser(
        "export", help="write a walk as rosbag2 with MCAP storage (Foxglove, Rerun)"
    )
    p.add_argument("walk", help="walk folder")
    p.add_argument("--out", required=True, help="rosbag2 folder to create")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(fn=cmd_walk_export)
    p = wsub.add_parser(
        "import",
        help="convert a recording (.mcap, rosbag2 folder, RealSense .db3/.bag) into a walk folder",
    )
    p.add_argument("file", help="recording to convert")
    p.add_argument("--out", required=True, help="walk folder to create")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(fn=cmd_walk_import)

    p = sub.add_parser(
        "record", help="record a camera into a walk folder (background writer, crash-safe)"
    )
    p.add_argument("--camera", required=True, help="camera backend (assist cameras)")
    p.add_argument("--out", required=True, help="walk folder to create")
    p.add_argument("--walk", help="replay: the walk folder or .mcap to play")
    p.add_argument("--camera-profile", help="camera profile (synthetic, d435, the stereo backends)")
    p.add_argument("--seed", type=int, default=0, help="synthetic: seed [0]")
    _device_arguments(p)
    p.add_argument("--frames", type=_count, help="stop after this many frames")
    p.add_argument("--seconds", type=_duration, help="stop after this many seconds")
    p.add_argument(
        "--fast",
        action="store_true",
        help="replay/synthetic: as fast as possible, not in real time",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(fn=cmd_record)

    p = sub.add_parser(
        "train", help="train a model with a recipe (config/train/*.yaml); torchrun-ready"
    )
    p.add_argument(
        "--config",
        required=True,
        help="training recipe YAML, e.g. config/train/espnetv2-s1-live.yaml",
    )
    p.add_argument(
        "--out", required=True, help="run folder: last.pt, best.pt, log.jsonl, curves.png"
    )
    p.add_argument("--resume", action="store_true", help="continue from OUT/last.pt")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    p.set_defaults(fn=cmd_train)

    p = sub.add_parser(
        "teach",
        help="label a recipe's training images with a teacher model (soft labels, cached)",
        description="Run a teacher over every training image of a recipe and cache its soft "
        "labels for distillation (the recipe's `distill:` block). Resumes an interrupted run.",
    )
    p.add_argument("--config", required=True, help="training recipe YAML whose images to label")
    p.add_argument("--teacher", required=True, help="teacher: ONNX model or checkpoint (.pt)")
    p.add_argument("--out", help="cache folder [the recipe's distill.cache]")
    p.add_argument(
        "--size", type=_size, help="teacher input WIDTHxHEIGHT for a checkpoint [its own]"
    )
    p.add_argument(
        "--stride",
        type=int,
        default=4,
        choices=(1, 2, 4, 8),
        help="store at 1/STRIDE resolution [4]",
    )
    p.add_argument(
        "--temperature",
        type=_ranged(float, 0.1, 20.0, "a temperature"),
        default=1.0,
        help="softmax temperature [1]",
    )
    p.add_argument(
        "--confident",
        type=_ranged(float, 0.0, 1.0, "a probability"),
        default=0.8,
        help="teacher probability that fills pixels without ground truth [0.8]",
    )
    p.add_argument("--threads", type=_threads, help="onnxruntime threads [all cores]")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(fn=cmd_teach)

    p = sub.add_parser(
        "eval",
        help="evaluate models and depth baselines; --suite paper runs the cross-camera study",
    )
    p.add_argument(
        "--suite",
        choices=("data", "paper", "robustness"),
        default="data",
        help="data: metrics on --data; paper: the four-camera study; robustness: perturbations [data]",
    )
    p.add_argument(
        "--model", nargs="+", help="ONNX models or checkpoints (.pt) [paper: the default model]"
    )
    p.add_argument(
        "--method", nargs="+", choices=("ransac", "freespace"), help="depth-only baselines"
    )
    p.add_argument(
        "--fill", action="store_true", help="fill sparse depth before the depth baselines"
    )
    p.add_argument(
        "--data",
        nargs="+",
        help="KIND:ROOT[:SPLIT], e.g. camvid:../shared/data/camvid:val or walks:DIR",
    )
    p.add_argument(
        "--frames", type=_count, default=150, help="paper: frames rendered per camera [150]"
    )
    p.add_argument(
        "--out", default="assist-out/study", help="paper: report folder [assist-out/study]"
    )
    p.add_argument("--json", help="data/robustness: write the metrics as JSON")
    p.add_argument("--threads", type=_threads, help="onnxruntime threads [all cores]")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    p.set_defaults(fn=cmd_eval)

    prof = sub.add_parser(
        "profile", help="fit a feedback profile: try it on a walk, compare two, start a new one"
    )
    psub = prof.add_subparsers(dest="profile_command", required=True, metavar="ACTION")
    p = psub.add_parser(
        "try", help="replay a walk with a profile: cues.jsonl, audio.wav, overlay.mp4, stats.json"
    )
    p.add_argument("walk", help="walk folder (or .mcap)")
    p.add_argument("--profile", default="default", help="preset name or YAML path [default]")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument(
        "--model", help="ONNX model for the masks [the walk's labels, else the default model]"
    )
    p.add_argument("--frames", type=_count, help="only the first N frames")
    p.add_argument(
        "--play", action="store_true", help="then play audio.wav on the sound card (if any)"
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(fn=cmd_profile_try)
    p = psub.add_parser("diff", help="compare two profiles on one walk")
    p.add_argument("a", help="first profile (preset or YAML)")
    p.add_argument("b", help="second profile (preset or YAML)")
    p.add_argument("walk", help="walk folder (or .mcap)")
    p.add_argument(
        "--out", default="assist-out/profile-diff", help="output folder [assist-out/profile-diff]"
    )
    p.add_argument("--frames", type=_count, help="only the first N frames")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(fn=cmd_profile_diff)
    p = psub.add_parser("new", help="start a personal profile from a preset")
    p.add_argument("name", help="profile name")
    p.add_argument("--from", dest="from_preset", default="default", help="preset to copy [default]")
    p.add_argument("--out", help="YAML file to write [NAME.yaml]")
    p.set_defaults(fn=cmd_profile_new)

    p = sub.add_parser(
        "studio",
        help="a local web page to fit a profile: watch, listen, edit, compare A/B, save",
        description="Serve the studio on this machine only (127.0.0.1) and print its address. "
        "Walks are listed from --walks (and the bundled sample), profiles from --profiles, where "
        "saved profiles go; renders are written under --out. Needs: pip install -e '.[studio]'.",
    )
    p.add_argument("--walks", default="walks", help="folder of walk folders [walks]")
    p.add_argument(
        "--profiles", default="profiles", help="folder of the trainer's profiles [profiles]"
    )
    p.add_argument(
        "--out", default="assist-out/studio", help="where renders go [assist-out/studio]"
    )
    p.add_argument("--port", type=int, default=8765, help="port [8765; 0 picks a free one]")
    p.add_argument(
        "--host", default="127.0.0.1", help="address to listen on [127.0.0.1; another one warns]"
    )
    p.add_argument(
        "--model", help="ONNX model for the masks [each walk's labels, else the default model]"
    )
    p.set_defaults(fn=cmd_studio)

    p = sub.add_parser("models", help="the segmentation models with parameters and GMACs")
    p.add_argument(
        "--classes",
        type=_ranged(int, 1, 255, "a class count"),
        default=28,
        help="output classes [28, the paper's Vistas set]",
    )
    p.add_argument("--size", type=_size, default=(320, 240), help="input size for GMACs [320x240]")
    p.set_defaults(fn=cmd_models)

    p = sub.add_parser(
        "export", help="export a checkpoint to ONNX with the assist metadata, checked against torch"
    )
    p.add_argument("checkpoint", help="checkpoint written by assist train (.pt)")
    p.add_argument("--out", required=True, help="ONNX file to write")
    p.add_argument("--size", type=_size, help="input size WIDTHxHEIGHT [the checkpoint's]")
    p.add_argument(
        "--int8", action="store_true", help="also write OUT-int8.onnx, statically quantised"
    )
    p.add_argument(
        "--calibration", nargs="+", help="--int8: image files or folders to calibrate on"
    )
    p.add_argument(
        "--calibration-images",
        type=_count,
        default=32,
        help="--int8: at most this many images [32]",
    )
    p.set_defaults(fn=cmd_export)

    p = sub.add_parser(
        "segment", help="segment image files or folders: class maps, overlays, classes.json"
    )
    p.add_argument("inputs", nargs="+", help="image files or folders of images")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--model", help="ONNX model [config/models/default.onnx]")
    p.add_argument("--threads", type=_threads, help="onnxruntime threads [all cores]")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(fn=cmd_segment)

    p = sub.add_parser("bench", help="benchmarks, reported as numbers")
    p.add_argument(
        "--suite",
        choices=("models", "synth", "feedback", "live", "stereo", "watchdog", "studio"),
        default="models",
        help="what to measure [models]",
    )
    p.add_argument("--models", nargs="+", help="models suite: which models [all]")
    p.add_argument(
        "--sizes", nargs="+", type=_size, help="models suite: sizes [320x240 448x256 640x480]"
    )
    p.add_argument(
        "--backends",
        nargs="+",
        choices=("torch", "ort-fp32", "ort-int8"),
        help="models suite: backends [all]",
    )
    p.add_argument(
        "--threads",
        type=_threads,
        help="models and feedback suites: threads for torch and onnxruntime [all cores]",
    )
    p.add_argument(
        "--frames",
        type=_count,
        help="synth: frames timed per case [40]; feedback: frames per walk [300]; "
        "live: frames of the memory run [10000]",
    )
    p.add_argument(
        "--walk", help="live and watchdog suites: the walk to replay [the bundled sample walk]"
    )
    p.add_argument(
        "--seconds",
        type=_duration,
        default=120.0,
        help="watchdog suite: seconds of the clean phase, where any lost cue is false [120]",
    )
    p.add_argument(
        "--model",
        help="live, watchdog and feedback suites: ONNX model [config/models/default.onnx]",
    )
    p.add_argument(
        "--masks",
        choices=("truth", "model"),
        default="truth",
        help="feedback suite: masks from the walks' ground truth or from --model's output [truth]",
    )
    p.add_argument(
        "--depth",
        choices=("sensor", "stereo"),
        default="sensor",
        help="feedback suite: depth from each camera's depth model, or (stereo, the ZED "
        "profiles) from the side-by-side stereo backend on a rendered stereo pair [sensor]",
    )
    p.add_argument(
        "--reps",
        type=_count,
        default=3,
        help="live suite: alternating model/pipeline runs; watchdog: rounds of faults [3]",
    )
    p.add_argument("--seeds", nargs="+", type=int, help="feedback suite: walk seeds [11 12 13]")
    p.add_argument(
        "--profile", default="default", help="feedback suite: feedback profile [default]"
    )
    p.add_argument("--json", help="also write the results as JSON to this file")
    p.add_argument(
        "--report",
        action="store_true",
        help="print the table of targets against the figures in docs/results/*.json",
    )
    p.add_argument("--update", metavar="README", help="--report: rewrite that file's results block")
    p.set_defaults(fn=cmd_bench)
    return parser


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


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    fn: Callable[[argparse.Namespace], int] = args.fn
    errors = USER_ERRORS
    if args.command in ("run", "export", "segment", "bench", "train", "eval", "teach", "profile"):
        from assist.data.datasets import DatasetError
        from assist.runtime import ModelError

        errors = (*USER_ERRORS, ModelError, DatasetError)
    if args.command == "studio":
        from app.studio.serve import StudioError

        errors = (*errors, StudioError)
    if args.command in ("train", "teach"):
        from assist.models.pretrained import PretrainedError
        from assist.teach import TeacherError

        errors = (*errors, PretrainedError, TeacherError)
    try:
        check_out(getattr(args, "out", None))
        return fn(args)
    except errors as exc:
        print(f"assist: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a path the user gave cannot be read or written
        logging.getLogger("assist").info("details", exc_info=True)
        print(f"assist: error: {os_error_line(exc)}", file=sys.stderr)
        return 2
    except UnicodeDecodeError as exc:
        logging.getLogger("assist").info("details", exc_info=True)
        print(f"assist: error: an input is not UTF-8 text ({exc.reason})", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("assist: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
