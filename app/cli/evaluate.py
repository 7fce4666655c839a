"""`assist eval` and `assist bench`."""

from __future__ import annotations

import argparse
import json
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from app.cli.common import count_arg, duration_arg, quiet_argument, size_arg, threads_arg
from devices.schema import ConfigError

if TYPE_CHECKING:
    from assist.eval.evaluate import Method, Sample
    from devices.labels import LabelSet


def cmd_bench(args: argparse.Namespace) -> int:
    from app.bench import run_bench

    return run_bench(args)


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


def _data_samples(spec: str, labels: LabelSet, curbs: Any = None) -> Iterator[Sample]:
    """KIND:ROOT[:SPLIT] -> evaluation samples in `labels` (walks keep depth and intrinsics);
    with `curbs` (a curb teacher) real photos' labels get its curbs (assist/curbs.py)."""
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
            if curbs is not None:
                lab = curbs(rgb, lab)
            yield Sample(rgb, lab)


def _eval_paper(args: argparse.Namespace, models: list[str]) -> int:
    from app.segment import DEFAULT_MODEL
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


def _eval_robustness(m: Method, data: list[str], labels: LabelSet) -> list[dict[str, Any]]:
    from assist.eval.robustness import run_suite

    samples = [s for spec in data for s in _data_samples(spec, labels)]
    rows = run_suite(m, samples, labels)
    print(f"{m.name}: robustness")
    for r in rows:
        print(
            f"  {r['perturbation']:<13} {r['strength']:<14} tPA {r['tPA']}  mPA {r.get('mPA')}  "
            f"drop {r.get('tPA_drop', '')}"
        )
    return rows


def _eval_data(m: Method, spec: str, labels: LabelSet, curbs: Any = None) -> dict[str, Any]:
    from assist.eval.evaluate import evaluate

    s = evaluate(m, _data_samples(spec, labels, curbs), labels).summary()
    line = f"{m.name} on {spec}: {s['frames']} images, tPA {s['tPA']}"
    if "mIoU" in s:
        line += f", traversable IoU {s['traversable_IoU']}, mIoU {s['mIoU']}, mPA {s['mPA']}"
        line += ", IoU " + ", ".join(f"{k} {v}" for k, v in s["iou"].items() if v is not None)
    print(line)
    return dict(s)


def _across_sources(methods: list[Method], report: dict[str, Any]) -> None:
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


def cmd_eval(args: argparse.Namespace) -> int:
    from assist.eval.evaluate import DepthMethod
    from devices.labels import load_label_set

    models = list(args.model or [])
    if args.suite == "paper":
        return _eval_paper(args, models)
    if not args.data:
        raise ConfigError("give --data KIND:ROOT[:SPLIT] (or --suite paper)")
    methods = _model_methods(models, args.threads) + [
        DepthMethod(m, fill=args.fill) for m in (args.method or [])
    ]
    if not methods:
        raise ConfigError("give --model FILE and/or --method ransac|freespace")
    labels = load_label_set("assist")
    curbs = None
    if args.curb_teacher:
        from assist.curbs import curb_labeller

        curbs = curb_labeller(Path(args.curb_teacher), labels)
    tag = " (curb teacher's curbs)" if curbs is not None else ""
    report: dict[str, Any] = {}
    for m in methods:
        if args.suite == "robustness":
            report[m.name] = _eval_robustness(m, args.data, labels)
            continue
        for spec in args.data:
            report[f"{m.name} on {spec}{tag}"] = _eval_data(m, spec, labels, curbs)
    if args.suite == "data" and len(args.data) > 1:
        _across_sources(methods, report)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1))
        print(f"wrote {args.json}")
    return 0


def register_eval(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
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
        "--frames", type=count_arg, default=150, help="paper: frames rendered per camera [150]"
    )
    p.add_argument(
        "--out", default="assist-out/study", help="paper: report folder [assist-out/study]"
    )
    p.add_argument(
        "--curb-teacher",
        help="data: real photos' labels get the curb teacher's curbs (an OpenVINO .xml; the "
        "curbteacher extra), as training relabels them, so curb IoU is measured against it",
    )
    p.add_argument("--json", help="data/robustness: write the metrics as JSON")
    p.add_argument("--threads", type=threads_arg, help="onnxruntime threads [all cores]")
    quiet_argument(p, "no progress bars")
    p.set_defaults(fn=cmd_eval)


def register_bench(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("bench", help="benchmarks, reported as numbers")
    p.add_argument(
        "--suite",
        choices=("models", "synth", "feedback", "live", "stereo", "watchdog", "studio"),
        default="models",
        help="what to measure [models]",
    )
    p.add_argument(
        "--models",
        nargs="+",
        help="models suite: which models, or .onnx files timed as they are at their own size [all]",
    )
    p.add_argument(
        "--sizes", nargs="+", type=size_arg, help="models suite: sizes [320x240 448x256 640x480]"
    )
    p.add_argument(
        "--backends",
        nargs="+",
        choices=("torch", "ort-fp32", "ort-int8"),
        help="models suite: backends [all]",
    )
    p.add_argument(
        "--threads",
        type=threads_arg,
        help="models and feedback suites: threads for torch and onnxruntime [all cores]",
    )
    p.add_argument(
        "--frames",
        type=count_arg,
        help="synth: frames timed per case [40]; feedback: frames per walk [300]; "
        "live: frames of the memory run [10000], with --depth stereo of the rendered walk [300]",
    )
    _suite_arguments(p)
    p.add_argument("--json", help="also write the results as JSON to this file")
    p.add_argument(
        "--report",
        action="store_true",
        help="print the table of targets against the figures in docs/results/*.json",
    )
    p.add_argument("--update", metavar="README", help="--report: rewrite that file's results block")
    p.set_defaults(fn=cmd_bench)


def _suite_arguments(p: argparse.ArgumentParser) -> None:
    """The options of the walk-based suites (live, watchdog, feedback, studio)."""
    p.add_argument(
        "--walk",
        help="live, watchdog and studio suites: the walk to replay [the bundled sample walk]",
    )
    p.add_argument(
        "--seconds",
        type=duration_arg,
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
        "profiles) from the side-by-side stereo backend on a rendered stereo pair; live "
        "suite: stereo plays a rendered ZED Mini walk through that backend in real time [sensor]",
    )
    p.add_argument(
        "--reps",
        type=count_arg,
        default=3,
        help="live suite: alternating model/pipeline runs; watchdog: rounds of faults; "
        "studio: rounds of the page's start and a render [3]",
    )
    p.add_argument(
        "--seeds",
        nargs="+",
        type=int,
        help="feedback suite: walk seeds [11 12 13]; stereo: the walk's seed [21]; "
        "live --depth stereo: the walk's seed [8]",
    )
    p.add_argument(
        "--profile", default="default", help="feedback suite: feedback profile [default]"
    )
