"""Robustness suite: how much tPA and mPA drop under image perturbations, by strength.

Illumination (gamma, exposure, overexposure), blur (motion, defocus), sensor noise, colour cast,
JPEG compression, rotation, field-of-view crop and aspect-ratio change. Geometric perturbations
move the labels and depth with the image (nearest neighbour; rotated-in corners are ignore).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import cv2
import numpy as np

from assist.eval.evaluate import Method, Sample, evaluate
from devices.labels import LabelSet

Perturb = Callable[[Sample, float], Sample]


def _img(s: Sample, rgb: np.ndarray) -> Sample:
    return replace(s, rgb=np.clip(rgb, 0, 255).astype(np.uint8))


def gamma(s: Sample, g: float) -> Sample:
    return _img(s, 255.0 * (s.rgb / 255.0) ** g)


def exposure(s: Sample, ev: float) -> Sample:
    return _img(s, s.rgb.astype(np.float32) * 2.0**ev)


def overexposure(s: Sample, amount: float) -> Sample:
    """Blown highlights: a bright veil plus +EV with clipping."""
    x = s.rgb.astype(np.float32) * (1 + amount) + 255.0 * 0.35 * amount
    return _img(s, x)


def motion_blur(s: Sample, length_px: float) -> Sample:
    n = max(1, round(length_px)) | 1
    k = np.zeros((n, n), np.float32)
    k[n // 2, :] = 1.0 / n
    return _img(s, cv2.filter2D(s.rgb, -1, k))


def defocus(s: Sample, radius_px: float) -> Sample:
    r = max(1, round(radius_px))
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)).astype(np.float32)
    return _img(s, cv2.filter2D(s.rgb, -1, k / k.sum()))


def noise(s: Sample, sigma: float) -> Sample:
    rng = np.random.default_rng(0)
    return _img(s, s.rgb.astype(np.float32) + rng.normal(0, sigma, s.rgb.shape))


def color_cast(s: Sample, strength: float) -> Sample:
    gains = np.array([1 - 0.5 * strength, 1.0, 1 + strength], np.float32)  # towards blue
    return _img(s, s.rgb.astype(np.float32) * gains)


def jpeg(s: Sample, quality: float) -> Sample:
    ok, buf = cv2.imencode(
        ".jpg", cv2.cvtColor(s.rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, int(quality)]
    )
    decoded = cv2.imdecode(buf, cv2.IMREAD_COLOR)
    assert ok and decoded is not None
    return _img(s, cv2.cvtColor(decoded, cv2.COLOR_BGR2RGB))


def _warp(s: Sample, m: np.ndarray, ignore: int) -> Sample:
    h, w = s.labels.shape
    rgb = cv2.warpAffine(s.rgb, m, (w, h), flags=cv2.INTER_LINEAR, borderValue=(0, 0, 0))
    lab = cv2.warpAffine(s.labels, m, (w, h), flags=cv2.INTER_NEAREST, borderValue=ignore)
    depth = None
    if s.depth is not None:
        depth = cv2.warpAffine(s.depth, m, (w, h), flags=cv2.INTER_NEAREST, borderValue=np.nan)
    return replace(
        s,
        rgb=rgb,
        labels=lab,
        depth=depth,
        intrinsics=None if depth is None else s.intrinsics,
        gravity=None,
    )


def rotation(s: Sample, deg: float) -> Sample:
    h, w = s.labels.shape
    return _warp(s, cv2.getRotationMatrix2D(((w - 1) / 2, (h - 1) / 2), deg, 1.0), 255)


def fov_crop(s: Sample, keep: float) -> Sample:
    """Narrower field of view: the central `keep` fraction, resized back to the full size."""
    h, w = s.labels.shape
    m = cv2.getRotationMatrix2D(((w - 1) / 2, (h - 1) / 2), 0.0, 1.0 / keep)
    return _warp(s, m, 255)


def aspect(s: Sample, factor: float) -> Sample:
    """Aspect change: horizontal squeeze by `factor` (e.g. 16:9 content seen as 4:3)."""
    _h, w = s.labels.shape
    m = np.array([[factor, 0, (1 - factor) * (w - 1) / 2], [0, 1, 0]], np.float64)
    return _warp(s, m, 255)


#: name -> (function, strengths from mild to strong, unit)
SUITE: dict[str, tuple[Perturb, tuple[float, ...], str]] = {
    "gamma": (gamma, (0.6, 1.6, 2.2), "gamma"),
    "exposure": (exposure, (-1.0, -2.0, 1.0), "EV"),
    "overexposure": (overexposure, (0.5, 1.0, 1.5), "amount"),
    "motion blur": (motion_blur, (5, 9, 15), "px"),
    "defocus": (defocus, (2, 3, 5), "px"),
    "noise": (noise, (8, 16, 32), "sigma"),
    "color cast": (color_cast, (0.15, 0.3, 0.5), "strength"),
    "jpeg": (jpeg, (40, 20, 8), "quality"),
    "rotation": (rotation, (5, 10, 20), "deg"),
    "fov crop": (fov_crop, (0.9, 0.8, 0.65), "kept"),
    "aspect": (aspect, (0.9, 0.8, 0.7), "factor"),
}


def run_suite(method: Method, samples: list[Sample], labels: LabelSet) -> list[dict[str, object]]:
    """tPA and mPA on clean samples, then per perturbation and strength, with the drops."""
    base = evaluate(method, samples, labels).summary()
    rows: list[dict[str, object]] = [
        {"perturbation": "none", "strength": "", "tPA": base["tPA"], "mPA": base.get("mPA")}
    ]
    for name, (fn, strengths, unit) in SUITE.items():
        for st in strengths:
            pert = [fn(s, st) for s in samples]
            m = evaluate(method, pert, labels).summary()
            row: dict[str, object] = {
                "perturbation": name,
                "strength": f"{st:g} {unit}",
                "tPA": m["tPA"],
                "mPA": m.get("mPA"),
            }
            for key in ("tPA", "mPA"):
                if isinstance(row[key], float) and isinstance(base.get(key), float):
                    row[f"{key}_drop"] = round(float(base[key]) - float(row[key]), 4)  # type: ignore[arg-type]
            rows.append(row)
    return rows
