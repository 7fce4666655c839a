"""`assist bench --report`: the README's table of targets against the latest measured figures,
made from the benchmarks' JSON files in `docs/results/` (each written by the command its row
names, with `--json`), so a rerun of a benchmark and of this command updates the README and no
figure there is typed by hand. `--update README.md` rewrites the block between the markers.
"""

from __future__ import annotations

import json
import statistics
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results"
BEGIN, END = "<!-- results:begin -->", "<!-- results:end -->"


@dataclass(frozen=True)
class Row:
    what: str
    target: str
    # JSON file in docs/results and how to read the figure (None: not in the file).
    source: str
    read: Callable[[Any], float | None]
    # The figure passes when `ok(value)`.
    ok: Callable[[float], bool]
    unit: str = "%"


def _eval(key: str, metric: str, model: str = "default") -> Callable[[Any], float | None]:
    """A metric of `model` (the default, or the best offline `teacher`) in an `assist eval
    --json` file, whose entries are named after the model file's stem (key: the data spec)."""

    def read(d: dict[str, Any]) -> float | None:
        entry = next((v for k, v in d.items() if k.startswith(f"{model} on {key}:")), None)
        if entry is None:
            return None
        value = entry["iou"].get(metric) if metric in entry.get("iou", {}) else entry.get(metric)
        return None if value is None else 100.0 * float(value)

    return read


def _heldout(metric: str) -> Callable[[Any], float | None]:
    """Mean over the held-out synthetic walks (one per camera profile) of the default model."""

    def read(d: dict[str, Any]) -> float | None:
        vals = []
        for key, entry in d.items():
            if not key.startswith("default on walks:"):
                continue
            v = entry["iou"].get(metric) if metric in entry.get("iou", {}) else entry.get(metric)
            if v is not None:
                vals.append(float(v))
        return 100.0 * statistics.mean(vals) if vals else None

    return read


def _key(name: str, scale: float = 1.0) -> Callable[[Any], float | None]:
    def read(d: dict[str, Any]) -> float | None:
        v = d.get(name)
        return None if v is None else scale * float(v)

    return read


def _stereo(key: str, bin_m: str | None = None) -> Callable[[Any], float | None]:
    """A figure of the default matching width, paths, pull correction and rows matched as one
    in an `assist bench --suite stereo` file (files from before those were benched have one row
    per width, or no pull_rows or row_step)."""

    def read(d: dict[str, Any]) -> float | None:
        paths, pull = d.get("default_paths"), d.get("default_pull_rows")
        step = d.get("default_row_step")
        row = next(
            (
                r
                for r in d.get("rows", [])
                if r["width"] == d.get("default_width")
                and (paths is None or r.get("sgbm_paths") == paths)
                and (pull is None or r.get("pull_rows") == pull)
                and (step is None or r.get("row_step", 1) == step)
            ),
            None,
        )
        if row is None:
            return None
        v = row[key][bin_m] if bin_m is not None else row[key]
        return None if v is None else float(v)

    return read


def _default_architecture() -> tuple[str, int, int] | None:
    """The model name and input size in the shipped default's ONNX metadata."""
    from app.segment import DEFAULT_MODEL
    from assist.runtime import ModelError, Segmenter

    try:
        meta = Segmenter(DEFAULT_MODEL, threads=1).meta
    except ModelError:
        return None
    return meta.model, meta.width, meta.height


def _speed_ratio(d: dict[str, Any]) -> float | None:
    """ms of the shipped default file (timed as it is, `--models config/models/default.onnx`)
    over erfpsp-seq's at 320x240, onnxruntime fp32, in the same `assist bench` run; for a run
    without the file, its architecture's at the default's input size (to which a 320x240 frame
    is resized)."""
    ms = {
        (e["model"], e["width"], e["height"]): e["ms_median"]
        for e in d.get("entries", [])
        if e["backend"] == "ort-fp32"
    }
    seq = ms.get(("erfpsp-seq", 320, 240))
    own = [v for (m, _, _), v in ms.items() if m.endswith("models/default.onnx")]
    if own and seq is not None:
        return float(own[0] / seq)
    default = _default_architecture()
    if default is None or default not in ms or seq is None:
        return None
    return float(ms[default] / seq)


def _live_ratio(d: dict[str, Any]) -> float | None:
    """The live loop's glass-to-cue p95 over the model's own time, fed by the stereo backend
    (each cue over the model's time around its own pass; files written before that was
    measured: the pooled p95 over the median model time)."""
    if d.get("glass_to_cue_over_model_p95") is not None:
        return float(d["glass_to_cue_over_model_p95"])
    cue, model = d.get("glass_to_cue_p95_ms"), d.get("model_only_latency_ms")
    return None if cue is None or not model else float(cue) / float(model)


ROWS = (
    Row(
        "CamVid val road IoU",
        ">= 96.5 %",
        "eval_camvid.json",
        _eval("camvid", "road"),
        lambda v: v >= 96.5,
    ),
    Row(
        "CamVid val sidewalk IoU",
        ">= 87 %",
        "eval_camvid.json",
        _eval("camvid", "sidewalk"),
        lambda v: v >= 87.0,
    ),
    Row(
        "CamVid val tPA (road + sidewalk)",
        ">= 99 %",
        "eval_camvid.json",
        _eval("camvid", "tPA"),
        lambda v: v >= 99.0,
    ),
    Row(
        "CamVid val traversable IoU",
        ">= 97.5 %",
        "eval_camvid.json",
        _eval("camvid", "traversable_IoU"),
        lambda v: v >= 97.5,
    ),
    Row(
        "CamVid val 11-class mIoU",
        ">= 72 %",
        "eval_camvid.json",
        _eval("camvid", "mIoU"),
        lambda v: v >= 72.0,
    ),
    Row(
        "best teacher (offline, any size) CamVid val 11-class mIoU",
        ">= 75 %",
        "eval_camvid.json",
        _eval("camvid", "mIoU", "teacher"),
        lambda v: v >= 75.0,
    ),
    Row(
        "best teacher (offline, any size) CamVid val sidewalk IoU",
        ">= 89 %",
        "eval_camvid.json",
        _eval("camvid", "sidewalk", "teacher"),
        lambda v: v >= 89.0,
    ),
    Row(
        "held-out synthetic walks (seed 901, 5 cameras) curb IoU",
        ">= 50 %",
        "eval_heldout.json",
        _heldout("curb"),
        lambda v: v >= 50.0,
    ),
    Row(
        "held-out synthetic walks tPA",
        ">= 95 %",
        "eval_heldout.json",
        _heldout("tPA"),
        lambda v: v >= 95.0,
    ),
    Row(
        "curbs/drop-offs warned >= 2 m ahead, model masks",
        ">= 90 %",
        "bench_feedback_model.json",
        _key("warned_fraction", 100.0),
        lambda v: v >= 90.0,
    ),
    Row(
        "false warnings per minute, model masks",
        "<= 1",
        "bench_feedback_model.json",
        _key("false_warnings_per_min"),
        lambda v: v <= 1.0,
        "",
    ),
    Row(
        "direction error (median), model masks",
        "<= 10 deg",
        "bench_feedback_model.json",
        _key("direction_error_median_deg"),
        lambda v: v <= 10.0,
        " deg",
    ),
    Row(
        "curbs/drop-offs warned >= 2 m ahead, ground-truth masks",
        ">= 90 %",
        "bench_feedback.json",
        _key("warned_fraction", 100.0),
        lambda v: v >= 90.0,
    ),
    Row(
        "default model time (its input) / erfpsp-seq time (320x240), onnxruntime fp32",
        "<= 1.00",
        "bench_models.json",
        _speed_ratio,
        lambda v: v <= 1.0,
        "",
    ),
    *(
        Row(
            f"ZED without a GPU: stereo depth error {b}, median, of range",
            "<= 3 %",
            "stereo.json",
            _stereo("median_abs_error_pct", b),
            lambda v: v <= 3.0,
        )
        for b in ("1-2 m", "2-3 m", "3-4 m", "4-5 m")
    ),
    Row(
        "ZED without a GPU: ground within 5 m with stereo depth",
        ">= 80 %",
        "stereo.json",
        _stereo("ground_valid_within_5m_pct"),
        lambda v: v >= 80.0,
    ),
    Row(
        "ZED without a GPU: rectification + matching per frame (median)",
        "<= 15 ms",
        "stereo.json",
        _stereo("ms_median"),
        lambda v: v <= 15.0,
        " ms",
    ),
    Row(
        "ZED without a GPU: live loop glass-to-cue p95 / model time, stereo depth",
        "<= 2.00",
        "live_stereo.json",
        _live_ratio,
        lambda v: v <= 2.0,
        "",
    ),
    Row(
        "ZED without a GPU: curbs/drop-offs warned >= 2 m ahead, stereo depth",
        ">= 90 %",
        "feedback_stereo.json",
        _key("warned_fraction", 100.0),
        lambda v: v >= 90.0,
    ),
    Row(
        "ZED without a GPU: false warnings per minute, stereo depth",
        "<= 1",
        "feedback_stereo.json",
        _key("false_warnings_per_min"),
        lambda v: v <= 1.0,
        "",
    ),
    Row(
        "Watchdog: a camera stall announced (slowest of the rounds)",
        "<= 500 ms",
        "watchdog.json",
        _key("camera_delay_ms_max"),
        lambda v: v <= 500.0,
        " ms",
    ),
    Row(
        "Watchdog: a hung model announced (slowest of the rounds)",
        "<= 1500 ms",
        "watchdog.json",
        _key("model_delay_ms_max"),
        lambda v: v <= 1500.0,
        " ms",
    ),
    Row(
        "Watchdog: false lost alarms in the clean real-time run",
        "0",
        "watchdog.json",
        _key("false_alarms"),
        lambda v: v == 0,
        "",
    ),
    Row(
        "Studio: the page's first render of the sample walk",
        "< 10 s",
        "studio.json",
        _key("first_render_s"),
        lambda v: v < 10.0,
        " s",
    ),
)

COMMANDS = {
    "eval_camvid.json": "assist eval --model config/models/*.onnx --data camvid:../shared/data/camvid:val --json docs/results/eval_camvid.json; the teacher rows: assist export config/models/espnetv2-s2-teacher2.onnx --out teacher.onnx --tta 0.75 1 1.25, then assist eval --model teacher.onnx with the same --data",
    "eval_heldout.json": "assist eval --model config/models/*.onnx --data walks:DIR... (seed 901, every camera) --json docs/results/eval_heldout.json",
    "bench_feedback_model.json": "assist bench --suite feedback --masks model --seeds 8 13 14 15 25 --frames 450 --json docs/results/bench_feedback_model.json",
    "bench_feedback.json": "assist bench --suite feedback --seeds 8 13 --frames 300 --json docs/results/bench_feedback.json",
    "bench_models.json": "assist bench --models erfpsp-seq espnetv2-s2 config/models/default.onnx config/models/espnetv2-s2-352.onnx --sizes 320x240 352x264 --backends ort-fp32 --threads 2 --json docs/results/bench_models.json",
    "stereo.json": "assist bench --suite stereo --json docs/results/stereo.json",
    "feedback_stereo.json": "assist bench --suite feedback --depth stereo --seeds 8 13 14 15 25 --frames 300 --json docs/results/feedback_stereo.json",
    "live_stereo.json": "assist bench --suite live --depth stereo --reps 5 --json docs/results/live_stereo.json",
    "watchdog.json": "assist bench --suite watchdog --seconds 120 --reps 3 --json docs/results/watchdog.json",
    "studio.json": "assist bench --suite studio --reps 3 --json docs/results/studio.json",
}


def report(results: Path = RESULTS) -> str:
    """The markdown table (and where each figure comes from)."""
    lines = [
        "| target | goal | measured | |",
        "|---|---|---|---|",
    ]
    cache: dict[str, Any] = {}
    for row in ROWS:
        path = results / row.source
        if row.source not in cache:
            cache[row.source] = json.loads(path.read_text()) if path.is_file() else None
        data = cache[row.source]
        value = row.read(data) if data is not None else None
        if value is None:
            lines.append(f"| {row.what} | {row.target} | not measured | |")
            continue
        text = f"{value:.1f}{row.unit}" if row.unit else f"{value:.2f}"
        lines.append(
            f"| {row.what} | {row.target} | {text} | {'met' if row.ok(value) else 'missed'} |"
        )
    lines.append("")
    lines.append("From `docs/results/` (`assist bench --report`), each file written by:")
    for name, cmd in COMMANDS.items():
        data = cache.get(name)
        if isinstance(data, dict) and "seeds" in data:  # the feedback runs say what they ran
            seeds = " ".join(str(s) for s in data["seeds"])
            cmd = cmd.replace("8 13 14 15 25", seeds).replace("450", str(data["frames_per_walk"]))
        lines.append(f"- `{name}`: `{cmd}`")
    return "\n".join(lines)


def update(readme: Path, results: Path = RESULTS) -> bool:
    """Rewrite the README's block between the markers; True when it changed."""
    text = readme.read_text()
    if BEGIN not in text or END not in text:
        raise ValueError(f"{readme}: no {BEGIN} ... {END} block to update")
    head, rest = text.split(BEGIN, 1)
    _old, tail = rest.split(END, 1)
    new = f"{head}{BEGIN}\n{report(results)}\n{END}{tail}"
    if new != text:
        readme.write_text(new)
    return new != text
