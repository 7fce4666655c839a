"""The ground plane from depth: RANSAC over back-projected points, refined by least squares.

The runtime planner (`feedback.planner`) fits the walker's ground with it on every frame; the
depth-only baselines of the evaluation (`assist.eval.depth`) use the same fit.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np


@dataclass
class RansacParams:
    iterations: int = 200  # RANSAC hypotheses
    inlier_m: float = 0.04  # point-to-plane distance of an inlier, metres
    max_range_m: float = 8.0  # points farther than this are filtered out
    stride: int = 3  # subsampling of pixels before fitting
    max_tilt_deg: float = 25.0  # with gravity: the plane's normal within this of "up"
    height_tol_m: float = 0.06  # traversable: within this height of the plane
    seed: int = 0


@dataclass
class Plane:
    """n . X = d in camera coordinates (unit n pointing up, away from the ground), inliers."""

    normal: np.ndarray
    d: float
    inliers: int

    def height(self, points: np.ndarray) -> np.ndarray:
        """Signed height above the plane of Nx3 (or HxWx3) camera-frame points."""
        return points @ self.normal - self.d


def _fit_lsq(points: np.ndarray) -> tuple[np.ndarray, float]:
    points = points.astype(np.float64)
    c = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - c, full_matrices=False)
    n = vt[2]
    return n, float(n @ c)


@functools.lru_cache(maxsize=16)
def _draws(seed: int, iterations: int) -> np.ndarray:
    """Uniform [0, 1) draws for the point triples: the same for a seed (a fit is repeatable),
    made once (a generator costs more to create than the rest of a small fit)."""
    draws = np.random.default_rng(seed).random((iterations, 3))
    draws.flags.writeable = False
    return draws


def ransac_plane(
    points: np.ndarray, params: RansacParams, up: np.ndarray | None = None
) -> Plane | None:
    """RANSAC ground plane of Nx3 camera-frame points; `up` (unit, camera frame) constrains tilt."""
    if len(points) < 50:
        return None
    # all hypotheses at once: normals of random point triples, scored by one matrix product
    tri = points[(_draws(params.seed, params.iterations) * len(points)).astype(np.int64)]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(normals, axis=1)
    ok = norm > 1e-9
    normals = normals[ok] / norm[ok, None]
    base = tri[ok, 0]
    if up is not None:
        cos = normals @ up
        keep = np.abs(cos) >= np.cos(np.radians(params.max_tilt_deg))
        normals = normals[keep] * np.sign(cos[keep])[:, None]
        base = base[keep]
    if len(normals) == 0:
        return None
    normals = normals.astype(points.dtype, copy=False)  # float32 points: a float32 product
    d = np.einsum("ij,ij->i", normals, base)
    dist = points @ normals.T  # N x hypotheses, turned into distances in place (no temporaries
    np.subtract(dist, d, out=dist)  # of that size: they cost more than the arithmetic)
    np.abs(dist, out=dist)
    counts = (dist < params.inlier_m).sum(axis=0, dtype=np.int32)  # twice count_nonzero's speed
    j = int(np.argmax(counts))
    best_n, best_d = normals[j], float(d[j])
    inl = np.compress(np.abs(points @ best_n - best_d) < params.inlier_m, points, axis=0)
    n, d = _fit_lsq(inl)
    ref = up if up is not None else best_n
    if n @ ref < 0:
        n, d = -n, -d
    if up is None and d > 0:  # the camera is above the ground: its height -d must be positive
        n, d = -n, -d
    return Plane(n, d, len(inl))
