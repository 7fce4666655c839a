"""The texture augmentations against a camera's faults (exposure, blur, sensor noise) and the
cast shadows."""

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
    assert not (cfg.exposure or cfg.blur or cfg.noise or cfg.shadow)


def test_a_cast_shadow_darkens_a_straight_edged_part_a_third_of_the_time() -> None:
    grey = np.full((48, 64, 3), 160, np.uint8)
    outs = _runs(AugmentConfig(**OFF, sharpness=False, shadow=True), grey, n=60)
    shaded = [o for o in outs if (o < 150).any()]
    assert 10 <= len(shaded) <= 32  # about a third of 60
    assert all((o <= 160.5).all() for o in outs)  # never brighter
    for o in shaded:
        dark = o[..., 0] < 150
        assert 0.01 < dark.mean() < 1.0  # a part of the image, not all of it
        assert o[..., 0].min() >= 0.35 * 160 - 1 and o[..., 0].min() <= 0.75 * 160 + 1
        assert (o[..., 2] >= o[..., 0] - 0.5).all()  # blue a little less dark
        # straight-edged: each row's shaded pixels form one run (a band or a half plane)
        for row in dark:
            idx = np.nonzero(row)[0]
            assert len(idx) == 0 or idx[-1] - idx[0] + 1 == len(idx)
