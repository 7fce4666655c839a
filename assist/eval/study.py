"""The paper's cross-camera robustness study on a synthetic route (`assist eval --suite paper`).

One seeded route is rendered through the four cameras of the paper's Table 1 (the same streets
and path; each camera's optics, mounting, depth sensor and imaging traits). Every method is
evaluated on every camera: Table 5 (mPA over road, sidewalk, curb; tPA; CV across cameras),
Fig. 6 (tPA per 1 m range bin and camera) and, for the models, the robustness suite on one
camera. Everything is written to a markdown report with its PNG figures and a JSON file.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from assist.eval.evaluate import RANGE_BINS_M, DepthMethod, Method, Sample, evaluate
from assist.eval.metrics import mv_cv
from assist.eval.robustness import run_suite
from devices.labels import load_label_set

PAPER_CAMERAS = ("glasses", "prgbd", "d435", "zedmini")


def route_samples(
    profile: str, seed: int, frames: int, every: int, size: tuple[int, int], progress: bool
) -> list[Sample]:
    from devices.synthetic.camera import SyntheticCamera

    cam = SyntheticCamera(profile, seed=seed, frames=frames, width=size[0], height=size[1])
    out = []
    with cam:
        for f in tqdm(
            cam,
            total=frames,
            desc=f"render {profile}",
            unit="frame",
            disable=not progress,
            leave=False,
        ):
            if f.index % every == 0:
                assert f.labels is not None
                out.append(
                    Sample(
                        f.color, f.labels, f.depth, f.intrinsics, f.imu.gravity if f.imu else None
                    )
                )
    return out


def _fmt(v: Any, pct: bool = True) -> str:
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "n/a"
    return f"{100 * v:.1f}%" if pct else f"{v:.3f}"


def run_study(
    models: list[Method],
    out: Path,
    frames: int = 150,
    every: int = 3,
    size: tuple[int, int] = (320, 240),
    seed: int = 2024,
    robustness_camera: str = "zedmini",
    progress: bool = True,
) -> Path:
    t0 = time.time()
    out.mkdir(parents=True, exist_ok=True)
    labels = load_label_set("assist")
    results: dict[str, dict[str, dict[str, Any]]] = {}
    samples: dict[str, list[Sample]] = {}
    for cam in PAPER_CAMERAS:
        samples[cam] = route_samples(cam, seed, frames, every, size, progress)
        methods: list[Method] = [
            *models,
            DepthMethod("ransac", fill=cam == "glasses"),
            DepthMethod("freespace", fill=cam == "glasses"),
        ]
        for m in methods:
            key = m.name.replace(" +fill", "")
            results.setdefault(key, {})[cam] = evaluate(m, samples[cam], labels).summary()
    robustness = {
        m.name: run_suite(m, samples[robustness_camera][::2], labels) for m in models if m.segments
    }
    table = _table5(results)
    fig6 = out / "fig6_range_accuracy.png"
    _plot_fig6(results, fig6)
    report = out / "report.md"
    report.write_text(
        _report(
            table,
            results,
            robustness,
            fig6.name,
            frames,
            every,
            size,
            seed,
            robustness_camera,
            time.time() - t0,
        )
    )
    (out / "results.json").write_text(
        json.dumps({"table5": table, "results": results, "robustness": robustness}, indent=1)
    )
    return report


def _table5(results: dict[str, dict[str, dict[str, Any]]]) -> list[dict[str, Any]]:
    rows = []
    for method, per_cam in results.items():
        for metric in ("mPA", "tPA"):
            vals = [per_cam[c].get(metric) for c in PAPER_CAMERAS]
            if all(v is None for v in vals):
                continue
            _, cv = mv_cv([v for v in vals if v is not None])
            rows.append(
                {
                    "approach": method,
                    "metric": metric,
                    **dict(zip(PAPER_CAMERAS, vals, strict=True)),
                    "CV": cv,
                }
            )
    return rows


def _plot_fig6(results: dict[str, dict[str, dict[str, Any]]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = list(results)
    fig, axes = plt.subplots(
        1, len(methods), figsize=(4.2 * len(methods), 3.4), squeeze=False, sharey=True
    )
    centres = [(a + b) / 2 for a, b in RANGE_BINS_M]
    for ax, m in zip(axes[0], methods, strict=True):
        for cam in PAPER_CAMERAS:
            vals = [np.nan if v is None else 100 * v for v in results[m][cam]["tPA_by_range"]]
            ax.plot(centres, vals, marker="o", ms=3, label=cam)
        ax.set_title(m, fontsize=10)
        ax.set_xlabel("range (m)")
        ax.set_xticks(range(1, 11))
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("traversable pixel accuracy (%)")
    axes[0][-1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _report(
    table: list[dict[str, Any]],
    results: dict[str, Any],
    robustness: dict[str, list[dict[str, object]]],
    fig: str,
    frames: int,
    every: int,
    size: tuple[int, int],
    seed: int,
    rob_cam: str,
    seconds: float,
) -> str:
    lines = [
        "# Cross-camera robustness study (synthetic route)",
        "",
        f"One route (seed {seed}, {frames} frames, one in {every} evaluated, {size[0]}x{size[1]}) rendered through "
        "the four cameras of the ERF-PSPNet paper's Table 1. Depth baselines use each camera's own depth; "
        "for the smart glasses their sparse depth is hole-filled first, as in the paper.",
        "",
        "## Table 5 layout: accuracy per camera",
        "",
        "| approach | metric | " + " | ".join(PAPER_CAMERAS) + " | CV |",
        "|---|---|" + "---|" * (len(PAPER_CAMERAS) + 1),
    ]
    for r in table:
        lines.append(
            f"| {r['approach']} | {r['metric']} | "
            + " | ".join(_fmt(r[c]) for c in PAPER_CAMERAS)
            + f" | {_fmt(r['CV'])} |"
        )
    cnn = [
        r["CV"]
        for r in table
        if r["metric"] == "tPA" and r["approach"] not in ("3D-RANSAC-F", "FreeSpaceParse")
    ]
    depth = [
        r["CV"]
        for r in table
        if r["metric"] == "tPA" and r["approach"] in ("3D-RANSAC-F", "FreeSpaceParse")
    ]
    if cnn and depth:
        verdict = "lower" if max(cnn) < min(depth) else "not lower"
        lines += [
            "",
            f"Finding: the CNN's tPA CV ({', '.join(_fmt(v) for v in cnn)}) is {verdict} than the depth "
            f"baselines' ({', '.join(_fmt(v) for v in depth)}); the paper reports lower CVs for CNNs.",
        ]
    lines += [
        "",
        "## Fig. 6 layout: traversable accuracy per range",
        "",
        f"![tPA per range and camera]({fig})",
        "",
    ]
    for method, per_cam in results.items():
        if "iou" not in per_cam[PAPER_CAMERAS[0]]:
            continue
        lines += [
            f"## {method}: IoU per class and camera",
            "",
            "| class | " + " | ".join(PAPER_CAMERAS) + " |",
            "|---|" + "---|" * len(PAPER_CAMERAS),
        ]
        for name in per_cam[PAPER_CAMERAS[0]]["iou"]:
            vals = [per_cam[c]["iou"][name] for c in PAPER_CAMERAS]
            if all(v is None for v in vals):
                continue
            lines.append(f"| {name} | " + " | ".join(_fmt(v) for v in vals) + " |")
        lines.append("")
    for method, rows in robustness.items():
        lines += [
            f"## Robustness of {method} ({rob_cam})",
            "",
            "| perturbation | strength | tPA | drop | mPA | drop |",
            "|---|---|---|---|---|---|",
        ]
        for r in rows:
            lines.append(
                f"| {r['perturbation']} | {r['strength']} | {_fmt(r['tPA'])} | {_fmt(r.get('tPA_drop'))} | "
                f"{_fmt(r['mPA'])} | {_fmt(r.get('mPA_drop'))} |"
            )
        lines.append("")
    lines += [f"Study time: {seconds / 60:.1f} min."]
    return "\n".join(lines) + "\n"
