"""Depth-only traversability baselines from the ERF-PSPNet paper's comparison (Sec. 4E).

`ransac_f`: 3D-RANSAC-F. Back-project the depth, filter it (valid, within range, subsampled,
and, with IMU gravity, only planes whose normal is near "up"), fit the ground plane with RANSAC
and refine it by least squares on the inliers. Pixels within a height tolerance of the plane are
traversable; morphological clean-up keeps the regions connected to the bottom of the image.

`free_space`: a column-wise free-space parser in the spirit of FreeSpaceParse and Stixels. It
models the ground in image space (inverse depth is linear in u and v for a planar ground), fits
that model robustly to the lower image, then walks every column up from the bottom, marking
ground until the first obstacle: a run of pixels clearly nearer than the ground model.

`fill_depth`: for sparse depth (the smart glasses' R200), holes are filled by normalised
convolution at growing scales, then smoothed edge-aware with a guided filter on the grey image,
as the paper did before running the depth baselines on the glasses.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from assist.ground import Plane, RansacParams, ransac_plane
from devices.frame import Intrinsics


def _bottom_connected(mask: np.ndarray) -> np.ndarray:
    """Open/close the mask and keep the components touching the bottom rows."""
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
    m = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_OPEN, k)
    m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, k)
    _n, comp = cv2.connectedComponents(m, connectivity=8)
    bottom = np.unique(comp[-max(2, mask.shape[0] // 20) :][m[-max(2, mask.shape[0] // 20) :] > 0])
    return np.isin(comp, bottom[bottom > 0])


def ransac_f(
    depth: np.ndarray,
    K: Intrinsics,
    gravity: np.ndarray | None = None,
    params: RansacParams | None = None,
) -> tuple[np.ndarray, Plane | None]:
    """3D-RANSAC-F: bool HxW traversable mask and the fitted plane (None if no fit)."""
    p = params or RansacParams()
    pts = K.backproject(depth)
    valid = np.isfinite(depth) & (depth < p.max_range_m)
    sub = np.zeros_like(valid)
    sub[:: p.stride, :: p.stride] = True
    sample = pts[valid & sub]
    up = None if gravity is None else -np.asarray(gravity, float) / np.linalg.norm(gravity)
    plane = ransac_plane(sample.astype(np.float64), p, up)
    if plane is None:
        return np.zeros(depth.shape, bool), None
    h = plane.height(pts.astype(np.float64))
    mask = valid & (np.abs(h) < p.height_tol_m)
    return _bottom_connected(mask), plane


@dataclass
class FreeSpaceParams:
    rel_tol: float = 0.12  # ground: inverse depth within this fraction of the ground model
    obstacle_run_px: int = 4  # this many consecutive nearer-than-ground pixels end the free space
    max_gap_px: int = 12  # a run of invalid depth this long also ends it
    fit_band: float = 0.45  # the model is fitted on the lowest part of the image (fraction)
    iterations: int = 150
    seed: int = 0


def free_space(
    depth: np.ndarray, params: FreeSpaceParams | None = None, fy: float | None = None
) -> np.ndarray:
    """Free-space parsing per column; bool HxW traversable mask.

    A ground hypothesis must look like ground seen from above: inverse depth rising towards the
    bottom of the image (a wall has a flat profile) and, given the focal length `fy`, a slope
    1 / (fy * h) for a plausible camera height h of 0.3 to 3 m.
    """
    p = params or FreeSpaceParams()
    lo_slope = 1e-6 if fy is None else 1.0 / (fy * 3.0)
    hi_slope = np.inf if fy is None else 1.0 / (fy * 0.3)
    H, W = depth.shape
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(np.isfinite(depth) & (depth > 0), 1.0 / depth, np.nan)
    vv, uu = np.mgrid[0:H, 0:W].astype(np.float64)
    band = (vv >= H * (1 - p.fit_band)) & np.isfinite(inv)
    A = np.stack([uu[band], vv[band], np.ones(int(band.sum()))], axis=1)
    b = inv[band]
    if len(b) < 30:
        return np.zeros((H, W), bool)
    rng = np.random.default_rng(p.seed)
    best, best_count = None, -1
    for _ in range(p.iterations):
        idx = rng.choice(len(b), 3, replace=False)
        try:
            coef = np.linalg.solve(A[idx], b[idx])
        except np.linalg.LinAlgError:
            continue
        if not lo_slope < coef[1] < hi_slope:
            continue  # not ground-like
        pred = A @ coef
        count = int(np.count_nonzero(np.abs(b - pred) < p.rel_tol * np.abs(pred)))
        if count > best_count:
            best, best_count = coef, count
    if best is None or best_count < 0.2 * len(b):
        return np.zeros((H, W), bool)  # no ground in view (a wall, a close obstacle)
    pred = A @ best
    inl = np.abs(b - pred) < p.rel_tol * np.abs(pred)
    best, *_ = np.linalg.lstsq(A[inl], b[inl], rcond=None)
    model = best[0] * uu + best[1] * vv + best[2]  # ground inverse depth per pixel
    ground = np.isfinite(inv) & (np.abs(inv - model) < p.rel_tol * np.abs(model)) & (model > 0)
    nearer = np.isfinite(inv) & (inv > model * (1 + p.rel_tol)) | (model <= 0)
    invalid = ~np.isfinite(inv)
    out = np.zeros((H, W), bool)
    # walk up each column from the bottom (vectorised over columns)
    run_near = np.zeros(W, np.int32)
    run_gap = np.zeros(W, np.int32)
    alive = np.ones(W, bool)
    for v in range(H - 1, -1, -1):
        run_near = np.where(nearer[v], run_near + 1, 0)
        run_gap = np.where(invalid[v], run_gap + 1, 0)
        alive &= (run_near < p.obstacle_run_px) & (run_gap < p.max_gap_px)
        out[v] = alive & ground[v]
    return out


def _box(img: np.ndarray, r: int) -> np.ndarray:
    return cv2.blur(img, (2 * r + 1, 2 * r + 1), borderType=cv2.BORDER_REFLECT)


def guided_filter(
    guide: np.ndarray, src: np.ndarray, radius: int = 4, eps: float = 1e-3
) -> np.ndarray:
    """He et al.'s guided filter (grey guide, float32 HxW)."""
    mean_i, mean_p = _box(guide, radius), _box(src, radius)
    cov = _box(guide * src, radius) - mean_i * mean_p
    var = _box(guide * guide, radius) - mean_i * mean_i
    a = cov / (var + eps)
    b = mean_p - a * mean_i
    return _box(a, radius) * guide + _box(b, radius)


def fill_depth(depth: np.ndarray, color: np.ndarray, max_scale: int = 5) -> np.ndarray:
    """Fill holes of float32 HxW depth (NaN invalid), edge-aware with the colour image as guide."""
    valid = np.isfinite(depth).astype(np.float32)
    if valid.sum() == 0:
        return depth.copy()
    d = np.nan_to_num(depth, nan=0.0).astype(np.float32)
    filled = d.copy()
    have = valid.copy()
    for s in range(max_scale):
        k = 2 ** (s + 1) + 1
        num = cv2.blur(d * valid, (k, k))
        den = cv2.blur(valid, (k, k))
        take = (have == 0) & (den > 1e-3)
        filled[take] = num[take] / den[take]
        have[take] = 1.0
    grey = cv2.cvtColor(color, cv2.COLOR_RGB2GRAY).astype(np.float32) / 255.0
    smooth = guided_filter(grey, filled, radius=3, eps=1e-3)
    out = np.where(valid > 0, d, smooth).astype(np.float32)
    out[have == 0] = np.nan
    return out
