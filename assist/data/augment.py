"""The paper's augmentations (Sec. 3D), each switchable for with/without studies.

Geometry: horizontal flip (p = 0.5); random rescale of the height by U[0.5, 1.0] with an
independent width factor, then a random crop to the training size; rotation by U[-20, 20] deg
without cropping (corners become ignore). Texture: brightness, contrast and saturation by
U[0.8, 1.2]; hue shift by U[-0.2, 0.2] of the hue circle (HSV); sharpness by U[0.9, 1.1].
Labels follow the geometry with nearest-neighbour sampling.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from devices.schema import spec


@dataclass(kw_only=True)
class AugmentConfig:
    # Horizontal flip with probability 0.5.
    flip: bool = spec(default=True)
    # Rescale (height U[0.5, 1.0], independent width factor) of a 2x-size base, then crop.
    scale: bool = spec(default=True)
    # Rotation by U[-20, 20] degrees, no cropping.
    rotate: bool = spec(default=True)
    # Brightness, contrast, saturation by U[0.8, 1.2].
    color: bool = spec(default=True)
    # Hue shift by U[-0.2, 0.2] of the hue circle.
    hue: bool = spec(default=True)
    # Sharpness by U[0.9, 1.1].
    sharpness: bool = spec(default=True)
    # Exposure, half the time: a gain of 2^U[-1, 1.5] EV with the highlights clipped (dark and
    # washed-out frames, as a camera facing the sun gives).
    exposure: bool = spec(default=False)
    # Blur, a third of the time: Gaussian of sigma U[0.5, 2] px (defocus, motion).
    blur: bool = spec(default=False)
    # Sensor noise, half the time: Gaussian of sigma U[2, 12] grey levels of 255.
    noise: bool = spec(default=False)
    # A cast shadow, a third of the time: a straight-edged band (a pole's shadow) or a half
    # plane (a wall's) darkened to U[0.35, 0.75] of its light, labels unchanged, so that a
    # shadow's edge across the ground is not taken for a curb.
    shadow: bool = spec(default=False)


def _sharpness(img: np.ndarray, factor: float) -> np.ndarray:
    """PIL-style: blend with a smoothed copy (factor < 1 softens, > 1 sharpens)."""
    kernel = np.array([[1, 1, 1], [1, 5, 1], [1, 1, 1]], np.float32) / 13.0
    smooth = cv2.filter2D(img, -1, kernel, borderType=cv2.BORDER_REPLICATE)
    return smooth + factor * (img - smooth)


def augment(
    rgb: np.ndarray,
    labels: np.ndarray,
    size: tuple[int, int],
    cfg: AugmentConfig,
    rng: np.random.Generator,
    ignore_index: int = 255,
    base: tuple[int, int] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """uint8 HxWx3 RGB + uint8 HxW ids -> a `size` (width, height) crop, augmented.

    `base` is the size images are first homogenised to (default: twice `size`, like the paper's
    640x480 base for 320x240 crops); rescaling is relative to it, so the test-time view (the
    whole image at `base`) is the largest scale seen in training.
    """
    out_rgb, out_labels, _ = augment_soft(rgb, labels, size, cfg, rng, ignore_index, base)
    return out_rgb, out_labels


def augment_soft(
    rgb: np.ndarray,
    labels: np.ndarray,
    size: tuple[int, int],
    cfg: AugmentConfig,
    rng: np.random.Generator,
    ignore_index: int = 255,
    base: tuple[int, int] | None = None,
    soft: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """`augment`, with teacher soft labels (`soft`: uint8 hxwxK probabilities x 255, any
    resolution) following the same geometry bilinearly; pixels rotated in from outside the
    image are all zero there (no teacher)."""
    w, h = size
    bw, bh = base if base is not None else (2 * w, 2 * h)
    if soft is not None:
        lab_size = labels.shape[::-1]
        soft = per_channels(lambda a: cv2.resize(a, lab_size, interpolation=cv2.INTER_LINEAR), soft)
    if cfg.flip and rng.random() < 0.5:
        rgb, labels = rgb[:, ::-1], labels[:, ::-1]
        soft = None if soft is None else soft[:, ::-1]
    if cfg.scale:  # rescale relative to the base, then a random crop (translation)
        sh, sw = rng.uniform(0.5, 1.0), rng.uniform(0.5, 1.0)
        nw, nh = max(w, round(bw * sw)), max(h, round(bh * sh))
        x0, y0 = int(rng.integers(0, nw - w + 1)), int(rng.integers(0, nh - h + 1))
        window = (slice(y0, y0 + h), slice(x0, x0 + w))
    else:  # without it, no translation either: the whole view at the crop size
        nw, nh = w, h
        window = (slice(0, h), slice(0, w))
    rgb = cv2.resize(np.ascontiguousarray(rgb), (nw, nh), interpolation=cv2.INTER_AREA)[window]
    labels = cv2.resize(np.ascontiguousarray(labels), (nw, nh), interpolation=cv2.INTER_NEAREST)[
        window
    ]
    if soft is not None:
        soft = per_channels(lambda a: cv2.resize(a, (nw, nh)), soft)[window]
    if cfg.rotate:
        angle = float(rng.uniform(-20.0, 20.0))
        m = cv2.getRotationMatrix2D(((w - 1) / 2, (h - 1) / 2), angle, 1.0)
        rgb = cv2.warpAffine(
            np.ascontiguousarray(rgb), m, (w, h), flags=cv2.INTER_LINEAR, borderValue=(0, 0, 0)
        )
        labels = cv2.warpAffine(
            np.ascontiguousarray(labels),
            m,
            (w, h),
            flags=cv2.INTER_NEAREST,
            borderValue=ignore_index,
        )
        if soft is not None:
            soft = per_channels(
                lambda a: cv2.warpAffine(a, m, (w, h), flags=cv2.INTER_LINEAR), soft
            )
    return (
        _texture(rgb, cfg, rng),
        np.ascontiguousarray(labels),
        None if soft is None else np.ascontiguousarray(soft),
    )


def per_channels(fn: Callable[[np.ndarray], np.ndarray], arr: np.ndarray) -> np.ndarray:
    """Apply an OpenCV image function to an HxWxK array of any K (several of its functions take
    at most 4 channels), 4 channels at a time; the result keeps its channel axis."""
    parts = []
    for k in range(0, arr.shape[2], 4):
        out = fn(np.ascontiguousarray(arr[..., k : k + 4]))
        parts.append(out if out.ndim == 3 else out[..., None])
    return np.concatenate(parts, axis=2)


def cast_shadow(img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """float32 HxWx3 image (0-1) with a shadow cast on it: the part of the image below a random
    straight line (a wall's shadow, half the time) or between two parallel lines 3-25 % of the
    width apart (a pole's or a tree's), through a point in the lower 60 % of the image (where
    the ground is), at any angle, and never in the top 35 % (the sky). It is darkened to
    U[0.35, 0.75] of its light, blue a little less (the sky still lights it), with its edge
    softened over U[0.5, 2] px."""
    h, w = img.shape[:2]
    c = np.array([rng.uniform(0, w), rng.uniform(0.4 * h, h)])
    theta = rng.uniform(0, np.pi)
    along = np.array([np.cos(theta), np.sin(theta)])
    across = np.array([-along[1], along[0]])
    if across[1] < 0:  # a half plane lies below its line (on the ground, not in the sky)
        across = -across
    far = 2.0 * (w + h)
    if rng.random() < 0.5:
        lo, hi = 0.0, far  # a half plane
    else:
        half = rng.uniform(0.015, 0.125) * w
        lo, hi = -half, half
    corners = [
        c + a * along + b * across for a, b in ((-far, lo), (far, lo), (far, hi), (-far, hi))
    ]
    mask = np.zeros((h, w), np.float32)
    cv2.fillConvexPoly(mask, np.round(np.array(corners)).astype(np.int32), 1.0)
    mask[: int(0.35 * h)] = 0.0  # cast on the ground, not on the sky above it
    edge = cv2.GaussianBlur(mask, (0, 0), float(rng.uniform(0.5, 2.0)))[..., None]
    light = float(rng.uniform(0.35, 0.75))
    gain = np.array([light, light, min(1.0, light * float(rng.uniform(1.0, 1.15)))], np.float32)
    out: np.ndarray = img * (1.0 - edge + edge * gain)
    return out


def _texture(rgb: np.ndarray, cfg: AugmentConfig, rng: np.random.Generator) -> np.ndarray:
    """A cast shadow (the scene), then brightness, contrast, saturation, hue and sharpness,
    then exposure, blur and sensor noise (in a camera's order), as configured."""
    img = np.ascontiguousarray(rgb).astype(np.float32) / 255.0
    if cfg.shadow and rng.random() < 1 / 3:
        img = cast_shadow(img, rng)
    if cfg.color:
        img = img * rng.uniform(0.8, 1.2)  # brightness
        mean = float((img @ np.array([0.299, 0.587, 0.114], np.float32)).mean())
        img = (img - mean) * rng.uniform(0.8, 1.2) + mean  # contrast
        grey = (img @ np.array([0.299, 0.587, 0.114], np.float32))[..., None]
        img = (img - grey) * rng.uniform(0.8, 1.2) + grey  # saturation
    if cfg.hue:
        hsv = cv2.cvtColor(np.clip(img, 0, 1), cv2.COLOR_RGB2HSV)  # H in degrees for float input
        hsv[..., 0] = np.mod(hsv[..., 0] + 360.0 * rng.uniform(-0.2, 0.2), 360.0)
        img = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)
    if cfg.sharpness:
        img = _sharpness(img, float(rng.uniform(0.9, 1.1)))
    if cfg.exposure and rng.random() < 0.5:
        img = np.clip(img, 0, 1) * np.float32(2.0 ** rng.uniform(-1.0, 1.5))
    if cfg.blur and rng.random() < 1 / 3:
        img = cv2.GaussianBlur(np.clip(img, 0, 1), (0, 0), float(rng.uniform(0.5, 2.0)))
    if cfg.noise and rng.random() < 0.5:
        sigma = float(rng.uniform(2.0, 12.0)) / 255.0
        img = img + rng.normal(0.0, sigma, img.shape).astype(np.float32)
    out: np.ndarray = (np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8)
    return out
