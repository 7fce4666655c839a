"""The texture augmentations against a camera's faults: exposure, blur and sensor noise."""

from __future__ import annotations

import numpy as np

from assist.data.augment import AugmentConfig, augment

OFF = {"flip": False, "scale": False, "rotate": False, "color": False, "hue": False}


def _runs(cfg: AugmentConfig, img: np.ndarray, n: int = 24) -> list[np.ndarray]:
    labels = np.zeros(img.shape[:2], np.uint8)
    out = []
    for seed in range(n):
        rgb, lab = augment(img, labels, img.shape[1::-1], cfg, np.random.default_rng(seed))
        assert (lab == 0).all() and rgb.shape == img.shape  # the labels are untouched
        out.append(rgb.astype(np.float32))
    return out


def test_noise_adds_grain_to_a_flat_image_about_half_the_time() -> None:
    flat = np.full((48, 64, 3), 128, np.uint8)
    stds = [float(o.std()) for o in _runs(AugmentConfig(**OFF, sharpness=False, noise=True), flat)]
    noisy = [s for s in stds if s > 1.0]
    assert 4 <= len(noisy) <= 20 and all(1.5 < s < 13 for s in noisy)
    assert stds.count(0.0) == len(stds) - len(noisy)  # the others are left as they were


def test_blur_softens_edges_and_exposure_darkens_or_washes_out() -> None:
    rng = np.random.default_rng(0)
    texture = rng.integers(0, 256, (48, 64, 3)).astype(np.uint8)
    blurred = _runs(AugmentConfig(**OFF, sharpness=False, blur=True), texture)
    edges = [float(np.abs(np.diff(o, axis=1)).mean()) for o in blurred]
    sharp = float(np.abs(np.diff(texture.astype(np.float32), axis=1)).mean())
    assert min(edges) < 0.6 * sharp and max(edges) == sharp  # some blurred, some not
    grey = np.full((48, 64, 3), 100, np.uint8)
    means = {
        round(float(o.mean()))
        for o in _runs(AugmentConfig(**OFF, sharpness=False, exposure=True), grey)
    }
    assert min(means) < 90 and max(means) > 150 and 100 in means


def test_the_new_augmentations_are_off_unless_a_recipe_asks() -> None:
    cfg = AugmentConfig()
    assert not (cfg.exposure or cfg.blur or cfg.noise)
