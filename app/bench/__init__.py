"""`assist bench`: measured numbers, never timed unit tests. One module per suite, each with
its method in its docstring, and `stats` for the percentiles they all report:

- `models` (default, `models.py`): every segmentation model x resolution x backend;
- `synth` (`synth.py`): frames/s of the synthetic camera, per core;
- `feedback` (`feedback.py`): the planner and scheduler against synthetic ground truth;
- `live` (`live.py`): the live loop against the model alone;
- `stereo` (`stereo.py`): the side-by-side stereo backend's depth against the truth;
- `watchdog` (`watchdog.py`): false alarms and how fast faults are announced;
- `studio` (`studio.py`): how long the studio page's first render takes;
- `--report` (`report.py`): the README's table of targets from `docs/results/*.json`.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import Any

from config import SAMPLE_WALK


def _write_json(path: str | None, results: object) -> int:
    """With --json, the results as JSON too; the suite's exit status."""
    if path:
        Path(path).write_text(json.dumps(results, indent=1))
        print(f"wrote {path}")
    return 0


def run_bench(args: argparse.Namespace) -> int:
    if args.report:
        from app.bench.report import report, update

        if args.update:
            changed = update(Path(args.update))
            print(f"{'updated' if changed else 'unchanged'}: the results table in {args.update}")
        else:
            print(report())
        return 0
    if args.suite == "models":
        return run_models_suite(args)
    if args.suite == "feedback":
        return run_feedback_suite(args)
    if args.suite == "live":
        return run_live_suite(args)
    if args.suite == "stereo":
        return run_stereo_suite(args)
    if args.suite == "watchdog":
        return run_watchdog_suite(args)
    if args.suite == "studio":
        return run_studio_suite(args)
    return run_synth_suite(args)


def run_synth_suite(args: argparse.Namespace) -> int:
    from app.bench.synth import bench_synth, pin_one_core

    where = pin_one_core()
    frames = args.frames or 40
    print(f"assist bench --suite {args.suite}: {where}, {frames} frames per case")
    results = bench_synth(frames)
    print(f"{'profile':<9} {'size':>9} {'ms median':>10} {'ms p90':>8} {'frames/s':>9}")
    for r in results:
        print(
            f"{r['profile']:<9} {r['width']}x{r['height']:<5} {r['ms_median']:>10.1f} "
            f"{r['ms_p90']:>8.1f} {r['fps']:>9.1f}"
        )
    return _write_json(args.json, results)


def run_models_suite(args: argparse.Namespace) -> int:
    from app.bench.models import BACKENDS, SIZES, entries_json, format_table, run_models

    threads = args.threads or os.cpu_count() or 1
    print(f"assist bench --suite models: {threads} threads, models randomly initialised")
    t0 = time.perf_counter()
    peak, entries = run_models(
        args.models, tuple(args.sizes or SIZES), tuple(args.backends or BACKENDS), threads
    )
    print(format_table(peak, entries))
    print(f"(benchmark took {time.perf_counter() - t0:.0f} s)")
    return _write_json(
        args.json, {"peak": peak, "threads": threads, "entries": entries_json(entries)}
    )


#: Camera profiles that a side-by-side stereo backend serves (devices/sbs.py): the ZED family.
STEREO_PROFILES = ("zedmini", "prgbd")


def run_feedback_suite(args: argparse.Namespace) -> int:
    from app.bench.feedback import run
    from devices.profiles import profile_names

    seeds = args.seeds or [11, 12, 13]
    frames = args.frames or 300
    segmenter = None
    if args.masks == "model":
        from app.segment import default_model
        from assist.runtime import Segmenter

        segmenter = Segmenter(args.model or default_model(), threads=args.threads)
    stereo = args.depth == "stereo"
    profiles = list(STEREO_PROFILES) if stereo else profile_names()
    size = (320, 240)
    if stereo:  # the size the stereo backend delivers (the ZED profiles are all 16:9)
        from devices.profiles import load_profile

        cp = load_profile(profiles[0])
        size = (cp.stereo.width, round(cp.stereo.width * cp.height / cp.width / 2) * 2)
    res = run(seeds, profiles, frames, size, args.profile, segmenter=segmenter, stereo=stereo)
    masks = (
        "ground-truth masks"
        if segmenter is None
        else f"masks of {segmenter.path} ({segmenter.meta.model}, "
        f"{res['model_ms_per_frame_median']:.1f} ms per frame median)"
    )
    which = "the ZED profiles" if stereo else "every camera profile"
    print(
        f"assist bench --suite feedback: {res['walks']} synthetic walks ({len(seeds)} seeds x {which}, "
        f"{frames} frames each, {size[0]}x{size[1]}), profile '{args.profile}', {masks}, depth: {res['depth']}"
    )
    rows = [("", res)]
    if stereo:  # the same walks with the camera's depth model, for comparison
        base = run(seeds, profiles, frames, size, args.profile, segmenter=segmenter)
        rows = [("stereo backend: ", res), ("depth model:    ", base)]
        res = {**res, "with_depth_model": base}
    for label, r in rows:
        _print_feedback(label, r)
    return _write_json(args.json, res)


def _print_feedback(label: str, res: dict[str, Any]) -> None:
    frac = res["warned_fraction"]
    print(
        f"{label}curbs and drop-offs warned >= 2.0 m before: {res['warned_2m_before']}/{res['approaches']}"
        f" ({100 * frac:.1f} %)"
        if frac is not None
        else f"{label}no curb or drop-off approached"
    )
    print(
        f"{label}false curb/drop-off warnings: {res['false_warnings_per_min']:.2f} per minute "
        f"(against the route's hazards alone: {res['false_warnings_route_only_per_min']:.2f})"
    )
    if res["direction_error_median_deg"] is not None:
        print(
            f"{label}walkable direction vs the route 3 m ahead: median error "
            f"{res['direction_error_median_deg']:.1f} deg"
        )
    print(
        f"{label}planner + scheduler: {res['ms_per_frame_median']:.2f} ms per frame median, "
        f"p95 {res['ms_per_frame_p95']:.2f} ms"
    )


def run_stereo_suite(args: argparse.Namespace) -> int:
    from app.bench.stereo import report, run

    frames = args.frames or 60
    seed = (args.seeds or [21])[0]
    print(
        f"assist bench --suite stereo: zedmini-uvc on a synthetic stereo walk (seed {seed}, "
        f"{frames} frames, ZED VGA eyes), {os.cpu_count()} cores; median |depth error| / range",
        flush=True,
    )
    res = run(seed, frames, [320, 448, 640])
    print(report(res))
    return _write_json(args.json, res)


def run_watchdog_suite(args: argparse.Namespace) -> int:
    from app.bench.watchdog import report, run
    from app.segment import default_model

    walk = Path(args.walk) if args.walk else SAMPLE_WALK
    model = Path(args.model) if args.model else default_model()
    print(
        f"assist bench --suite watchdog: {walk.name}, {model.name}, {os.cpu_count()} cores; "
        f"{args.seconds:g} s clean, then {args.reps} rounds of a camera stall and a hung model",
        flush=True,
    )
    res = run(model, walk, args.seconds, args.reps, args.profile)
    print(report(res))
    return _write_json(args.json, res)


def run_studio_suite(args: argparse.Namespace) -> int:
    from app.bench.studio import report, run

    walk = Path(args.walk) if args.walk else SAMPLE_WALK
    print(
        f"assist bench --suite studio: {walk.name}, {os.cpu_count()} cores; {args.reps} rounds "
        "of the page's start and a render with the default preset",
        flush=True,
    )
    res = run(args.reps, walk)
    print(report(res))
    return _write_json(args.json, res)


def run_live_suite(args: argparse.Namespace) -> int:
    from app.bench.live import report, report_stereo, run, run_stereo
    from app.segment import default_model

    walk = Path(args.walk) if args.walk else SAMPLE_WALK
    model = Path(args.model) if args.model else default_model()
    if args.depth == "stereo":
        seed, frames = (args.seeds or [8])[0], args.frames or 300
        what = (
            f" --depth stereo: zedmini-uvc on a rendered stereo walk (seed {seed}, {frames} frames)"
        )
        then = "real-time runs"
    else:
        frames = args.frames or 10000
        what, then = f": {walk.name}", f"pipeline runs, then {frames} frames for memory"
    print(
        f"assist bench --suite live{what}, {model.name}, {os.cpu_count()} cores; "
        f"{args.reps} alternating model-only / {then}",
        flush=True,
    )
    t0 = time.perf_counter()
    if args.depth == "stereo":
        res = run_stereo(model, seed, frames, args.reps, args.profile)
        print(report_stereo(res))
    else:
        res = run(model, walk, frames, args.reps, args.profile)
        print(report(res))
    print(f"(benchmark took {time.perf_counter() - t0:.0f} s)")
    return _write_json(args.json, res)
