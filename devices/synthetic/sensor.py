"""Camera and depth-sensor models: what a real RGB-D camera does to a perfect rendering.

Colour: auto exposure with overexposure episodes, veiling glare (stray light), colour cast,
saturation, vignetting, motion blur from the camera's rotation during the exposure, rolling
shutter, lens softness, a soft highlight shoulder, sRGB gamma, shot and read noise.

Depth (stereo): disparity d = f * B / z with correlated Gaussian noise and subpixel
quantisation, so the depth error grows as z^2 / (f * B); occlusion bands where the right camera
cannot see what the left one does; range limits; blob-shaped holes; thinning towards the far
range; failures on texture-less or blown-out areas. All randomness comes from the walk's seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from devices.frame import Intrinsics
from devices.profiles import CameraProfile
from devices.synthetic.textures import fractal


@dataclass
class Episode:
    start_s: float
    end_s: float
    ev: float


def exposure_schedule(
    profile: CameraProfile, rng: np.random.Generator, duration_s: float
) -> list[Episode]:
    """Overexposure episodes (e.g. walking out of shade into low sun), one chance per 10 s."""
    episodes = []
    for k in range(math.ceil(duration_s / 10.0)):
        if rng.random() < profile.imaging.overexposure_chance:
            start = 10.0 * k + float(rng.uniform(0, 7))
            episodes.append(
                Episode(start, start + float(rng.uniform(1.0, 3.0)), float(rng.uniform(1.2, 2.2)))
            )
    return episodes


class ImagingModel:
    """Turns linear radiance into the camera's 8-bit RGB, frame after frame (AE has state)."""

    def __init__(
        self, profile: CameraProfile, K: Intrinsics, rng: np.random.Generator, duration_s: float
    ) -> None:
        self.p = profile.imaging
        self.K = K
        self.scale = K.width / profile.width  # render size relative to the stream size
        self.rng = rng
        self.episodes = exposure_schedule(profile, rng, duration_s)
        self.ae_gain: float | None = None
        yy, xx = np.mgrid[0 : K.height, 0 : K.width].astype(np.float32)
        r2 = ((xx - K.cx) / (K.width / 2)) ** 2 + ((yy - K.cy) / (K.height / 2)) ** 2
        self.vignette = (1 - self.p.vignetting * 0.5 * r2)[..., None].astype(np.float32)
        self.rows = yy
        self.cols = xx

    def ev_at(self, t_s: float) -> float:
        ev = self.p.exposure_ev
        for e in self.episodes:
            if e.start_s <= t_s <= e.end_s:
                ev += e.ev
        return ev

    def image_motion_px(self, pose: np.ndarray, prev: np.ndarray | None, dt_s: float) -> np.ndarray:
        """Image velocity of the centre ray, pixels per second (from the rotation)."""
        if prev is None or dt_s <= 0:
            return np.zeros(2)
        R1, R0 = pose[:3, :3], prev[:3, :3]
        ray_then = R1.T @ R0[:, 2]  # where the old optical axis points in the current camera
        if ray_then[2] <= 1e-6:
            return np.zeros(2)
        du = self.K.fx * ray_then[0] / ray_then[2]
        dv = self.K.fy * ray_then[1] / ray_then[2]
        return -np.array([du, dv]) / dt_s

    def rolling_shutter_maps(self, motion_px_s: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Per-row shift (rows read later see the scene moved further)."""
        readout = self.p.readout_ms * 1e-3
        if readout <= 0 or not np.any(motion_px_s):
            return None
        frac = (self.rows / self.K.height - 0.5) * readout
        return (self.cols - motion_px_s[0] * frac).astype(np.float32), (
            self.rows - motion_px_s[1] * frac
        ).astype(np.float32)

    def apply(
        self,
        radiance: np.ndarray,
        t_s: float,
        motion_px_s: np.ndarray,
        sun_px: tuple[float, float] | None,
    ) -> np.ndarray:
        p = self.p
        img = radiance
        # auto exposure towards mid grey (log-average luminance), adapting over a few frames
        lum = img @ np.array([0.2126, 0.7152, 0.0722], np.float32)
        key = float(np.exp(np.mean(np.log(np.clip(lum, 1e-4, None)))))
        target = 0.16 / max(key, 1e-4)
        self.ae_gain = (
            target if self.ae_gain is None else self.ae_gain * (target / self.ae_gain) ** 0.35
        )
        img = img * np.float32(self.ae_gain * 2.0 ** self.ev_at(t_s))
        # stray light: veiling glare from bright areas, flare around the sun
        if p.stray_light > 0:
            small = cv2.resize(np.clip(img - 0.8, 0, None), (32, 24), interpolation=cv2.INTER_AREA)
            glare = cv2.resize(cv2.GaussianBlur(small, (0, 0), 6), (self.K.width, self.K.height))
            img = img + np.float32(p.stray_light * 1.5) * glare
            if sun_px is not None:
                d2 = ((self.cols - sun_px[0]) ** 2 + (self.rows - sun_px[1]) ** 2) / (
                    self.K.width**2
                )
                img = img + np.float32(p.stray_light * 2.0) * np.exp(-d2 / 0.02)[..., None]
        img = img * np.array(p.color_gain, np.float32)
        if p.saturation != 1.0:
            grey = (img @ np.array([0.299, 0.587, 0.114], np.float32))[..., None]
            img = grey + np.float32(p.saturation) * (img - grey)
        img = img * self.vignette
        # motion blur over the exposure time
        blur = motion_px_s * p.exposure_ms * 1e-3
        length = float(np.hypot(*blur))
        if length > 0.7:
            n = int(min(math.ceil(length), 41)) | 1
            kernel = np.zeros((n, n), np.float32)
            c = n // 2
            ux, uy = blur / length
            for s in np.linspace(-length / 2, length / 2, 2 * n):
                kernel[round(c + uy * s), round(c + ux * s)] += 1
            img = cv2.filter2D(img, -1, kernel / kernel.sum())
        sigma = p.blur_px * self.scale
        if sigma > 0.25:
            img = cv2.GaussianBlur(img, (0, 0), sigma)
        img = np.clip(img, 0, None)
        img = (img * (2.51 * img + 0.03)) / (img * (2.43 * img + 0.59) + 0.14)  # filmic (ACES fit)
        img = np.clip(img, 0, 1) ** np.float32(1 / 2.2)
        noise = self.rng.standard_normal(img.shape, dtype=np.float32)
        img = img + noise * np.float32(p.noise) * (0.5 + np.sqrt(img))
        return (np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8)


class DepthModel:
    """Turns exact z-depth into what the profile's stereo sensor reports."""

    def __init__(self, profile: CameraProfile, K: Intrinsics, rng: np.random.Generator) -> None:
        self.p = profile.depth
        self.K = K
        self.rng = rng
        self.scale = K.width / profile.width
        self.f_native = profile.intrinsics().fx
        n = 256
        self.hole_field = cv2.resize(fractal(rng, n, 2.6), (K.width, K.height))
        self.thin_field = cv2.resize(fractal(rng, n, 1.2), (K.width, K.height))
        self.cols = np.arange(K.width, dtype=np.float32)[None, :]

    def apply(self, z: np.ndarray, color: np.ndarray, frame_index: int) -> np.ndarray:
        p = self.p
        fb = self.f_native * p.baseline_m
        finite = np.isfinite(z)
        with np.errstate(divide="ignore"):
            disp = np.where(finite, fb / z, 0.0).astype(np.float32)  # native pixels
        white = self.rng.standard_normal(z.shape, dtype=np.float32)
        smooth = cv2.GaussianBlur(white, (0, 0), 1.5)
        smooth = smooth / (smooth.std() + 1e-8)
        noise = 0.8 * smooth + 0.6 * white  # unit std, correlated over a few pixels like SGM
        d = disp + p.disparity_noise_px * noise
        if p.disparity_step_px > 0:
            d = np.round(d / p.disparity_step_px) * p.disparity_step_px
        with np.errstate(divide="ignore"):
            out = np.where(d > 1e-3, fb / d, np.nan).astype(np.float32)
        out[~finite] = np.nan
        # left-right occlusion: a pixel whose right-camera position is passed by a nearer pixel
        x_r = self.cols - disp * self.scale
        x_r[~finite] = self.cols.repeat(z.shape[0], 0)[~finite]
        right_min = np.minimum.accumulate(x_r[:, ::-1], axis=1)[:, ::-1]
        occluded = np.zeros_like(finite)
        occluded[:, :-1] = x_r[:, :-1] > right_min[:, 1:] + 0.5
        out[occluded] = np.nan
        out[(out < p.min_m) | (out > p.max_m)] = np.nan
        # holes: a slowly drifting blob field thresholded at the hole fraction
        shift = (frame_index * 3) % self.K.width
        field = np.roll(self.hole_field, shift, axis=1)
        if p.hole_fraction > 0:
            out[field > np.quantile(field, 1 - p.hole_fraction)] = np.nan
        far = (z - p.sparse_from_m) / max(p.max_m - p.sparse_from_m, 1e-3)
        thin = np.clip(far, 0, 1) * 0.9
        out[np.roll(self.thin_field, -shift, axis=0) * 0.25 + 0.5 < thin] = np.nan
        if p.texture_threshold > 0:
            grey = color.astype(np.float32) @ np.array(
                [0.299 / 255, 0.587 / 255, 0.114 / 255], np.float32
            )
            mean = cv2.blur(grey, (9, 9))
            std = np.sqrt(np.clip(cv2.blur(grey * grey, (9, 9)) - mean * mean, 0, None))
            out[(std < p.texture_threshold) | (grey > 0.985)] = np.nan
        return out
