"""Segmentation metrics (ERF-PSPNet paper, Sec. 4A) from a confusion matrix.

IoU = TP / (TP + FP + FN); PA (per class) = correctly classified / labelled pixels of the class;
tPA merges the traversable classes; MV and CV of an accuracy across cameras (Eq. 3-4). A class
absent from both prediction and label has an undefined IoU (NaN), not 0 or 1.
"""

from __future__ import annotations

import numpy as np


def confusion(
    pred: np.ndarray, label: np.ndarray, num_classes: int, ignore_index: int = 255
) -> np.ndarray:
    """int64 CxC matrix: rows = label, columns = prediction; ignore pixels are skipped."""
    p = pred.ravel().astype(np.int64)
    t = label.ravel().astype(np.int64)
    keep = (t != ignore_index) & (t < num_classes)
    p, t = p[keep], t[keep]
    p = np.where(p < num_classes, p, num_classes)  # predictions outside the set count as wrong
    m = np.bincount(t * (num_classes + 1) + p, minlength=num_classes * (num_classes + 1))
    return m.reshape(num_classes, num_classes + 1)[:, :num_classes].copy()


def iou(conf: np.ndarray) -> np.ndarray:
    """Per-class IoU (NaN where the class is in neither prediction nor label)."""
    tp = np.diag(conf).astype(float)
    denom = conf.sum(axis=0) + conf.sum(axis=1) - tp
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(denom > 0, tp / denom, np.nan)


def pixel_accuracy(conf: np.ndarray) -> np.ndarray:
    """Per-class PA = correct / labelled (NaN for classes without labelled pixels)."""
    tp = np.diag(conf).astype(float)
    labelled = conf.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(labelled > 0, tp / labelled, np.nan)


def mean_defined(values: np.ndarray, ids: list[int] | None = None) -> float:
    v = values if ids is None else values[ids]
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else float("nan")


def merged_iou(conf: np.ndarray, group: list[int]) -> float:
    """IoU of a merged class (e.g. traversable): a pixel is in it when its class is in `group`."""
    tp = conf[np.ix_(group, group)].sum()
    union = conf[group].sum() + conf[:, group].sum() - tp
    return float(tp / union) if union else float("nan")


def merged_accuracy(conf: np.ndarray, group: list[int]) -> float:
    """PA of a merged class (e.g. traversable = road + sidewalk + crosswalk): pixels labelled in
    the group that are predicted in the group, over pixels labelled in the group."""
    labelled = conf[group].sum()
    if labelled == 0:
        return float("nan")
    return float(conf[np.ix_(group, group)].sum() / labelled)


def mv_cv(values: list[float]) -> tuple[float, float]:
    """Mean value and coefficient of variation (population std / mean) across cameras."""
    v = np.asarray([x for x in values if np.isfinite(x)], float)
    if v.size == 0:
        return float("nan"), float("nan")
    mv = float(v.mean())
    return mv, float(np.sqrt(np.mean((v - mv) ** 2)) / mv) if mv else float("nan")
