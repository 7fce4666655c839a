"""Evaluate a method on labelled samples: the paper's metrics, per class and per depth range.

A method is a segmentation model (an ONNX file, or a checkpoint exported on the fly) or a
depth-only baseline (`ransac` / `freespace`, optionally with hole filling). Depth-only methods
produce only a traversable mask, so their comparison uses tPA, as in the paper's Table 5.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from assist.eval.depth import fill_depth, free_space, ransac_f
from assist.eval.metrics import (
    confusion,
    iou,
    mean_defined,
    merged_accuracy,
    merged_iou,
    pixel_accuracy,
)
from assist.runtime import Segmenter
from devices.frame import Intrinsics
from devices.labels import LabelSet

RANGE_BINS_M = [(float(a), float(a + 1)) for a in range(1, 10)]  # 1-2 m ... 9-10 m (Fig. 6)
MPA_CLASSES = ("road", "sidewalk", "curb")


@dataclass
class Sample:
    """One labelled image; depth/intrinsics/gravity are there for walks, absent for photos."""

    rgb: np.ndarray
    labels: np.ndarray  # ids of the evaluation label set (ignore = its ignore index)
    depth: np.ndarray | None = None
    intrinsics: Intrinsics | None = None
    gravity: np.ndarray | None = None


@dataclass
class Prediction:
    classes: np.ndarray | None  # class ids (segmentation models)
    traversable: np.ndarray  # bool HxW


class Method:
    """Something that predicts traversability (and maybe classes) for a sample."""

    name: str = ""
    segments: bool = False

    def predict(self, s: Sample) -> Prediction:
        raise NotImplementedError


class ModelMethod(Method):
    segments = True

    def __init__(
        self, path: Path | str, name: str | None = None, threads: int | None = None
    ) -> None:
        self.segmenter = Segmenter(path, threads=threads)
        self.name = name or Path(path).stem
        self.labels = self.segmenter.labels

    def predict(self, s: Sample) -> Prediction:
        seg = self.segmenter.segment_image(s.rgb)
        return Prediction(seg.classes, seg.traversable)


class DepthMethod(Method):
    """`ransac` (3D-RANSAC-F) or `freespace`; `fill` fills sparse depth first."""

    def __init__(self, kind: str, fill: bool = False) -> None:
        if kind not in ("ransac", "freespace"):
            raise ValueError(f"unknown depth method '{kind}'; expected ransac or freespace")
        self.kind, self.fill = kind, fill
        self.name = {"ransac": "3D-RANSAC-F", "freespace": "FreeSpaceParse"}[kind] + (
            " +fill" if fill else ""
        )

    def predict(self, s: Sample) -> Prediction:
        if s.depth is None or s.intrinsics is None:
            raise ValueError(
                f"{self.name} needs depth and intrinsics; this sample has none (a photo?)"
            )
        depth = fill_depth(s.depth, s.rgb) if self.fill else s.depth
        if self.kind == "ransac":
            mask, _ = ransac_f(depth, s.intrinsics, s.gravity)
        else:
            mask = free_space(depth, fy=s.intrinsics.fy)
        return Prediction(None, mask)


@dataclass
class Result:
    """Accumulated counts; `summary()` turns them into the paper's metrics."""

    labels: LabelSet
    conf: np.ndarray
    trav_hit: int = 0  # labelled-traversable pixels predicted traversable
    trav_total: int = 0
    range_hit: np.ndarray = field(default_factory=lambda: np.zeros(len(RANGE_BINS_M)))
    range_total: np.ndarray = field(default_factory=lambda: np.zeros(len(RANGE_BINS_M)))
    frames: int = 0
    segments: bool = True

    def summary(self) -> dict[str, Any]:
        L = self.labels
        per_iou, per_pa = iou(self.conf), pixel_accuracy(self.conf)
        ids = [L.id_of(n) for n in MPA_CLASSES if n in L.names]
        labelled = [c for c in range(len(L.classes)) if self.conf[c].sum() > 0]

        def clean(v: float) -> float | None:
            return None if math.isnan(v) else round(float(v), 4)

        out: dict[str, Any] = {
            "frames": self.frames,
            "tPA": clean(self.trav_hit / self.trav_total if self.trav_total else math.nan),
            "tPA_by_range": [
                clean(h / t if t else math.nan)
                for h, t in zip(self.range_hit, self.range_total, strict=True)
            ],
            "range_bins_m": RANGE_BINS_M,
        }
        if self.segments:
            out.update(
                {
                    # over the classes the ground truth has (CamVid: its 11), as in training;
                    # predicting a class the data set never labels costs the true class's IoU
                    "mIoU": clean(mean_defined(per_iou, labelled)),
                    "mPA": clean(mean_defined(per_pa, ids)),
                    "iou": {L.names[c]: clean(v) for c, v in enumerate(per_iou)},
                    "pa": {L.names[c]: clean(v) for c, v in enumerate(per_pa)},
                    "tPA_merged": clean(merged_accuracy(self.conf, L.role_ids("traversable"))),
                    "traversable_IoU": clean(merged_iou(self.conf, L.role_ids("traversable"))),
                }
            )
        return out


def evaluate(method: Method, samples: Iterable[Sample], labels: LabelSet) -> Result:
    """Run `method` over samples labelled in `labels`, counting everything the metrics need."""
    n = len(labels.classes)
    res = Result(labels=labels, conf=np.zeros((n, n), np.int64), segments=method.segments)
    trav_ids = labels.role_ids("traversable")
    for s in samples:
        pred = method.predict(s)
        lab = s.labels
        known = lab != labels.ignore_index
        if pred.classes is not None:
            res.conf += confusion(pred.classes, lab, n, labels.ignore_index)
        t_lab = np.isin(lab, trav_ids) & known
        hit = t_lab & pred.traversable
        res.trav_hit += int(hit.sum())
        res.trav_total += int(t_lab.sum())
        if s.depth is not None:
            d = s.depth
            for k, (lo, hi) in enumerate(RANGE_BINS_M):
                sel = t_lab & (d >= lo) & (d < hi)
                res.range_total[k] += int(sel.sum())
                res.range_hit[k] += int((sel & pred.traversable).sum())
        res.frames += 1
    return res
