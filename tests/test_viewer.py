"""The overlay frame (app/viewer.py): masks tinted, the rest of the image untouched, depth inset."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from app.viewer import depth_image, overlay_image


def test_the_overlay_tints_each_mask_and_leaves_the_rest_alone() -> None:
    h, w = 120, 160
    rng = np.random.default_rng(5)
    color = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    depth = np.full((h, w), 3.0, np.float32)
    depth[:, : w // 2] = np.nan
    trav, curb, obst = (np.zeros((h, w), bool) for _ in range(3))
    trav[80:], curb[70:80], obst[40:60, 20:60] = True, True, True
    frame = SimpleNamespace(color=color, depth=depth)
    img = overlay_image(frame, trav, curb, obst, None, "", "")
    assert img.dtype == np.uint8 and img.shape == color.shape
    assert np.array_equal(color, frame.color)  # the frame itself is not drawn on
    for mask, col in ((trav, (0, 200, 0)), (curb, (255, 160, 0)), (obst, (230, 30, 30))):
        want = 0.55 * color[mask].astype(np.float32) + 0.45 * np.array(col, np.float32)
        assert np.abs(img[mask].astype(np.float32) - want).max() <= 1.0
    rest = ~(trav | curb | obst)
    rest[: h // 4, w - w // 4 :] = False  # the depth inset's corner
    assert np.array_equal(img[rest], color[rest])
    inset = img[: h // 4, w - w // 4 :]
    # the inset is the depth at a quarter of the size: NaN (left half) black, 3 m coloured
    assert np.array_equal(inset, depth_image(depth[::4, ::4]))
    assert (inset[:, : w // 8] == 0).all() and (inset[:, w // 8 :] > 0).any()
