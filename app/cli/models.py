"""`assist models`, `export`, `segment`, `train` and `teach`."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from app.cli.common import count_arg, quiet_argument, ranged_arg, size_arg, threads_arg
from devices.schema import ConfigError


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
    if args.curb_teacher:
        return _teach_curbs(args, cfg, datasets)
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


def _teach_curbs(args: argparse.Namespace, cfg: Any, datasets: list[Any]) -> int:
    from assist.curbs import CurbTeacher, teach_curbs

    out = Path(args.out or (cfg.curbs.cache if cfg.curbs else ""))
    if not str(out) or str(out) == ".":
        raise ConfigError(f"{args.config}: no curbs.cache in the recipe; give --out DIR")
    teacher = CurbTeacher(Path(args.curb_teacher), threads=args.threads)
    info = teach_curbs(cfg.train, datasets, teacher, out, progress=not args.quiet)
    n = sum(s["images"] for s in info["sources"] if s["taught"])
    print(f"wrote the curb teacher's curbs of {n} real photos to {out}")
    return 0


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

    from assist.export import export_onnx, load_checkpoint, parity, quantize_int8
    from assist.runtime import Segmenter

    if Path(args.checkpoint).suffix == ".onnx":
        if not (args.size or args.tta or args.int8):
            return _reexport(args)
        from assist.models.reimport import model_from_onnx

        if Path(args.out).resolve() == Path(args.checkpoint).resolve():
            raise ConfigError(
                f"{args.out}: --size, --tta and --int8 write a new model; give --out another file"
            )
        model, meta = model_from_onnx(args.checkpoint)
    else:
        ckpt = load_checkpoint(args.checkpoint)
        model, meta = ckpt.model, ckpt.meta
    if args.size:
        meta.width, meta.height = args.size
    if args.tta:
        from assist.models.tta import ViewAveraged

        model = ViewAveraged(model, args.tta)
        meta.extra["tta"] = model.describe()
    out = export_onnx(model, meta, args.out)
    x = np.random.default_rng(0).standard_normal((1, 3, meta.height, meta.width)).astype(np.float32)
    with torch.inference_mode():
        ref = model.eval()(torch.from_numpy(x)).numpy()
    seg = Segmenter(out)
    got = seg.logits(x)
    check = parity(ref, got)
    err, scale, agree, outside, ok = (
        check.max_diff,
        check.scale,
        check.agree,
        check.outside,
        check.ok,
    )
    tta = "" if not args.tta else f" at scales {args.tta} and mirrored, averaged"
    print(
        f"wrote {out}: {meta.model}{tta}, {meta.width}x{meta.height}, "
        f"{len(meta.label_set.classes)} classes ({meta.label_set.name}); onnxruntime vs torch: max |diff| {err:.2e} ({err / scale:.1e} of the "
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


def _reexport(args: argparse.Namespace) -> int:
    """An earlier export rewritten by the export's graph passes (`fast_prelus`, after an older
    export's rewrite of its PRelu is undone), checked against the original in onnxruntime; the
    file itself is replaced only once the check passes."""
    import numpy as np
    import onnx

    from assist.export import fast_prelus, parity
    from assist.models.reimport import restore_prelus
    from assist.runtime import Segmenter

    src, out = Path(args.checkpoint), Path(args.out)
    old = Segmenter(src)
    proto = onnx.load(str(src))
    restore_prelus(proto)
    counts = fast_prelus(proto)
    onnx.checker.check_model(proto)
    tmp = out.with_name(out.name + ".tmp")
    onnx.save(proto, str(tmp))
    meta = old.meta
    x = np.random.default_rng(0).standard_normal((1, 3, meta.height, meta.width)).astype(np.float32)
    check = parity(old.logits(x), Segmenter(tmp).logits(x))
    if not check.ok:
        tmp.unlink()
        print(
            f"{src}: the rewritten graph is not the same function (max |diff| {check.max_diff:.2e}); nothing written"
        )
        return 1
    os.replace(tmp, out)
    done = ", ".join(f"{n} {op}" for op, n in counts.items() if n)
    print(
        f"wrote {out}: {meta.model}, {meta.width}x{meta.height}; PRelu rewritten: {done or 'none'}; "
        f"onnxruntime vs {src}: max |diff| {check.max_diff:.2e}, classes agree on "
        f"{100 * check.agree:.2f} % of pixels (ok)"
    )
    return 0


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


def register_train(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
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
    quiet_argument(p, "no progress bars")
    p.set_defaults(fn=cmd_train)


def register_teach(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "teach",
        help="label a recipe's training images with a teacher model (soft labels, cached)",
        description="Run a teacher over every training image of a recipe and cache its soft "
        "labels for distillation (the recipe's `distill:` block), or (--curb-teacher) a curb "
        "teacher over its real photos for the recipe's `curbs:` block. Resumes an interrupted "
        "run.",
    )
    p.add_argument("--config", required=True, help="training recipe YAML whose images to label")
    who = p.add_mutually_exclusive_group(required=True)
    who.add_argument("--teacher", help="teacher: ONNX model or checkpoint (.pt)")
    who.add_argument(
        "--curb-teacher",
        help="curb teacher: OpenVINO .xml of road-segmentation-adas-0001 (../shared/weights/), "
        "run on the recipe's real photos (needs the curbteacher extra)",
    )
    p.add_argument("--out", help="cache folder [the recipe's distill.cache or curbs.cache]")
    p.add_argument(
        "--size", type=size_arg, help="teacher input WIDTHxHEIGHT for a checkpoint [its own]"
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
        type=ranged_arg(float, 0.1, 20.0, "a temperature"),
        default=1.0,
        help="softmax temperature [1]",
    )
    p.add_argument(
        "--confident",
        type=ranged_arg(float, 0.0, 1.0, "a probability"),
        default=0.8,
        help="teacher probability that fills pixels without ground truth [0.8]",
    )
    p.add_argument("--threads", type=threads_arg, help="onnxruntime threads [all cores]")
    quiet_argument(p)
    p.set_defaults(fn=cmd_teach)


def register_models(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("models", help="the segmentation models with parameters and GMACs")
    p.add_argument(
        "--classes",
        type=ranged_arg(int, 1, 255, "a class count"),
        default=28,
        help="output classes [28, the paper's Vistas set]",
    )
    p.add_argument(
        "--size", type=size_arg, default=(320, 240), help="input size for GMACs [320x240]"
    )
    p.set_defaults(fn=cmd_models)


def register_export(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "export",
        help="export a checkpoint to ONNX with the assist metadata, checked against torch; or "
        "rewrite an earlier export with the current graph passes, checked against it",
    )
    p.add_argument(
        "checkpoint",
        help="checkpoint written by assist train (.pt), or an assist ONNX export: rewritten "
        "with the current graph passes, or with --size, --tta or --int8 its weights read back "
        "and exported anew",
    )
    p.add_argument("--out", required=True, help="ONNX file to write")
    p.add_argument("--size", type=size_arg, help="input size WIDTHxHEIGHT [the checkpoint's]")
    p.add_argument(
        "--tta",
        type=float,
        nargs="+",
        metavar="SCALE",
        help="an offline teacher: run the model at these scales of its input (e.g. 0.75 1 "
        "1.25), each also mirrored, and average the class probabilities, all in one file",
    )
    p.add_argument(
        "--int8", action="store_true", help="also write OUT-int8.onnx, statically quantised"
    )
    p.add_argument(
        "--calibration", nargs="+", help="--int8: image files or folders to calibrate on"
    )
    p.add_argument(
        "--calibration-images",
        type=count_arg,
        default=32,
        help="--int8: at most this many images [32]",
    )
    p.set_defaults(fn=cmd_export)


def register_segment(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "segment", help="segment image files or folders: class maps, overlays, classes.json"
    )
    p.add_argument("inputs", nargs="+", help="image files or folders of images")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--model", help="ONNX model [config/models/default.onnx]")
    p.add_argument("--threads", type=threads_arg, help="onnxruntime threads [all cores]")
    quiet_argument(p)
    p.set_defaults(fn=cmd_segment)
