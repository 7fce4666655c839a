"""Procedural, tileable material textures with mip levels (from a seed).

Each texture is float32 NxNx4: linear RGB albedo and a tint weight (how much the polygon's tint
colours that texel: 1 for paint and plaster, 0 for window glass). Noise is synthesised in the
Fourier domain (1/f^beta spectrum), which makes every texture tile seamlessly.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass
class Texture:
    levels: list[np.ndarray]  # mip pyramid, level 0 is NxNx4
    tile_m: float  # metres covered by one tile

    @property
    def texel_m(self) -> float:
        return self.tile_m / self.levels[0].shape[0]


def fractal(rng: np.random.Generator, n: int, beta: float = 2.0, lo: float = 1.0) -> np.ndarray:
    """Tileable noise, float32 NxN, zero mean, unit std; larger beta = smoother."""
    fy = np.fft.fftfreq(n)[:, None]
    fx = np.fft.rfftfreq(n)[None, :]
    f = np.sqrt(fx * fx + fy * fy) * n
    amp = 1.0 / np.maximum(f, lo) ** (beta / 2.0)
    amp[0, 0] = 0.0
    spec = amp * np.exp(2j * np.pi * rng.random(amp.shape))
    out = np.fft.irfft2(spec, s=(n, n)).astype(np.float32)
    return (out - out.mean()) / (out.std() + 1e-8)


def _rgb(
    base: tuple[float, float, float], shade: np.ndarray, tint_w: float | np.ndarray = 1.0
) -> np.ndarray:
    n = shade.shape[0]
    out = np.empty((n, n, 4), np.float32)
    for c in range(3):
        out[..., c] = base[c] * shade
    out[..., 3] = tint_w
    return np.clip(out, 0.0, 1.0)


def _grid(n: int, cells: int, joint: float) -> np.ndarray:
    """1 inside square cells, 0 on joints (fraction `joint` of a cell)."""
    t = (np.arange(n) * cells / n) % 1.0
    line = (t > joint / 2) & (t < 1 - joint / 2)
    return (line[:, None] & line[None, :]).astype(np.float32)


def make_textures(rng: np.random.Generator, n: int = 256) -> dict[str, Texture]:
    """All materials the world uses. Colours vary with the seed (older asphalt, other pavers)."""
    T: dict[str, Texture] = {}

    def noise(beta: float = 2.0) -> np.ndarray:
        return fractal(rng, n, beta)

    asphalt_tone = float(rng.uniform(0.09, 0.2))
    fine = noise(0.6)
    asphalt = asphalt_tone * (1 + 0.18 * fine + 0.15 * noise(2.6) + 0.08 * (noise(1.2) > 2.2))
    T["road"] = Texture([_rgb((1.0, 1.0, 1.02), asphalt, 0.0)], 4.0)
    T["road_main"] = T["road"]
    T["zebra"] = T["road"]
    # Pavers: square or rectangular slabs, each its own brightness.
    cells = int(rng.choice([4, 6, 8]))
    slab = _grid(n, cells, 0.05)
    ids = np.arange(n) * cells // n
    per_slab = rng.uniform(0.85, 1.15, (cells, cells)).astype(np.float32)[
        ids[:, None], ids[None, :]
    ]
    pave_tone = float(rng.uniform(0.35, 0.6))
    paver = pave_tone * (0.55 + 0.45 * slab) * per_slab * (1 + 0.1 * noise(1.0) + 0.08 * noise(2.5))
    pave_col = [(1.0, 0.97, 0.92), (0.95, 0.95, 0.97), (1.0, 0.85, 0.78), (0.9, 0.9, 0.88)][
        int(rng.integers(4))
    ]
    T["paving"] = Texture([_rgb(pave_col, paver, 0.0)], cells * float(rng.uniform(0.3, 0.5)))
    stone = float(rng.uniform(0.5, 0.68)) * (1 + 0.12 * noise(0.8) + 0.06 * noise(2.2))
    joints = ((np.arange(n) * 2 / n) % 1.0 > 0.01)[None, :].astype(np.float32)
    T["curbstone"] = Texture([_rgb((0.98, 0.98, 1.0), stone * (0.6 + 0.4 * joints), 0.0)], 2.0)
    g = 0.22 * (1 + 0.25 * noise(0.8) + 0.25 * noise(2.4))
    grass_col = [(0.35, 0.6, 0.2), (0.45, 0.58, 0.25), (0.55, 0.55, 0.3)][int(rng.integers(3))]
    T["grass"] = Texture([_rgb(grass_col, g, 0.0)], 3.0)
    T["concrete"] = Texture(
        [_rgb((0.9, 0.9, 0.88), 0.5 * (1 + 0.1 * noise(1.0) + 0.1 * noise(2.8)), 0.0)], 4.0
    )
    # Facades: plaster with a grid of windows, two floors and two bays per tile.
    plaster = 0.75 * (1 + 0.06 * noise(1.2) + 0.05 * noise(2.8))
    yy, xx = np.mgrid[0:n, 0:n].astype(np.float32) / n
    bay, floor = (xx * 2) % 1.0, (yy * 2) % 1.0  # v runs up the wall: row 0 is the bottom
    win = (bay > 0.28) & (bay < 0.72) & (floor > 0.3) & (floor < 0.82)
    frame = (bay > 0.25) & (bay < 0.75) & (floor > 0.27) & (floor < 0.85) & ~win
    glass = 0.08 + 0.1 * np.clip(yy * 2 % 1.0, 0, 1) + 0.03 * noise(1.5)
    fac = _rgb((1, 1, 1), plaster, 1.0)
    fac[win] = np.stack(
        [glass[win] * 0.8, glass[win] * 0.9, glass[win] * 1.05, np.zeros(win.sum())], axis=1
    )
    fac[frame] = (0.85, 0.85, 0.85, 0.0)
    T["facade"] = Texture([fac], 6.0)
    T["roof"] = Texture([_rgb((0.4, 0.38, 0.36), 0.8 * (1 + 0.1 * noise(1.5)), 0.0)], 4.0)
    leaves = 0.16 * (1 + 0.45 * noise(0.5) + 0.3 * noise(2.0))
    T["leaves"] = Texture([_rgb((0.35, 0.55, 0.18), leaves, 0.0)], 1.5)
    T["bark"] = Texture([_rgb((0.35, 0.25, 0.18), 0.8 * (1 + 0.25 * noise(0.7)), 0.0)], 1.0)
    flat = lambda tone, amount=0.05: _rgb((1, 1, 1), tone * (1 + amount * noise(1.5)), 1.0)  # noqa: E731
    T["metal"] = Texture([_rgb((0.55, 0.56, 0.58), 1 + 0.05 * noise(1.5), 0.0)], 1.0)
    T["metal_dark"] = Texture([_rgb((0.15, 0.15, 0.16), 1 + 0.05 * noise(1.5), 0.0)], 1.0)
    T["sign"] = Texture([flat(0.9)], 1.0)
    T["plastic"] = Texture([flat(0.8)], 1.0)
    T["wood"] = Texture([_rgb((0.5, 0.33, 0.2), 1 + 0.2 * noise(0.4), 0.0)], 1.0)
    stripes = ((xx + yy) * 4 % 1.0) < 0.5
    bar = np.where(
        stripes[..., None],
        np.array([0.85, 0.1, 0.08, 0], np.float32),
        np.array([0.92, 0.92, 0.92, 0], np.float32),
    )
    T["barrier"] = Texture([bar.astype(np.float32)], 1.0)
    T["carpaint"] = Texture([flat(0.85, 0.02)], 2.0)
    T["glass"] = Texture([_rgb((0.12, 0.14, 0.17), 1 + 0.3 * yy, 0.0)], 1.5)
    T["tyre"] = Texture([_rgb((0.05, 0.05, 0.05), 1 + 0.1 * noise(1.0), 0.0)], 1.0)
    T["cloth"] = Texture([flat(0.8, 0.15)], 0.6)
    T["skin"] = Texture([flat(0.85, 0.03)], 0.5)
    for tex in T.values():
        if len(tex.levels) == 1:
            level = tex.levels[0]
            while level.shape[0] > 4:
                level = cv2.pyrDown(level)
                tex.levels.append(level)
    return T


def sample(tex: Texture, u_m: np.ndarray, v_m: np.ndarray, footprint_m: np.ndarray) -> np.ndarray:
    """Bilinear, mip-mapped lookup: metres (u, v) and pixel footprint in metres -> Nx4."""
    out = np.empty((u_m.size, 4), np.float32)
    level = np.clip(np.log2(np.maximum(footprint_m / tex.texel_m, 1e-6)), 0, len(tex.levels) - 1)
    level = np.rint(level).astype(np.int32)
    order = np.argsort(level, kind="stable")
    bounds = np.concatenate([[0], np.cumsum(np.bincount(level, minlength=len(tex.levels)))])
    for lv in np.nonzero(np.diff(bounds))[0]:
        sel = order[bounds[lv] : bounds[lv + 1]]
        img = tex.levels[lv]
        n = img.shape[0]
        scale = n / tex.tile_m
        k = sel.size
        cols = 1024
        rows = -(-k // cols)
        mx = np.zeros(rows * cols, np.float32)
        my = np.zeros(rows * cols, np.float32)
        mx[:k] = np.mod(u_m[sel] * scale, n)
        my[:k] = np.mod(v_m[sel] * scale, n)
        got = cv2.remap(
            img,
            mx.reshape(rows, cols),
            my.reshape(rows, cols),
            cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_WRAP,
        )
        out[sel] = got.reshape(-1, 4)[:k]
    return out
