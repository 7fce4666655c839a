"""The renderer's geometry is exact: planes fitted to labelled pixels match the world."""

from pathlib import Path

import numpy as np
import pytest

from devices.labels import load_label_set
from devices.synthetic.camera import SyntheticCamera
from devices.walk import Walk
from tests.conftest import write_synthetic_walk

L = load_label_set("assist")


def fit_plane(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares plane n.x = d through Nx3 points (unit n)."""
    c = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - c, full_matrices=False)
    n = vt[2]
    return n, float(n @ c)


def world_points(frame) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Back-project depth to world coordinates with the frame's ground-truth pose."""
    pts = frame.intrinsics.backproject(frame.depth)
    pose = frame.pose
    return pts @ pose[:3, :3].T + pose[:3, 3]


@pytest.fixture(scope="module")
def ideal_walk(tmp_path_factory: pytest.TempPathFactory) -> Path:
    # through the walk format on purpose: what is measured is what replay reads back
    return write_synthetic_walk(
        tmp_path_factory.mktemp("ideal") / "w",
        frames=40,
        profile="zedmini",
        seed=11,
        size=(320, 240),
        ideal=True,
        steady=True,
    )


def test_road_plane_gives_the_camera_height(ideal_walk: Path) -> None:
    walk = Walk.open(ideal_walk)
    checked = 0
    for k in range(0, len(walk), 8):
        f = walk.frame(k)
        road = (f.labels == L.id_of("road")) & np.isfinite(f.depth)
        if road.sum() < 500:
            continue
        pts = f.intrinsics.backproject(f.depth)[road]  # camera frame
        _, d = fit_plane(pts)
        # distance of the optical centre to the road plane = camera height above the road (z = 0)
        assert abs(abs(d) - f.pose[2, 3]) < 0.02
        checked += 1
    assert checked >= 3


def test_curb_pixels_show_the_worlds_curb_height(ideal_walk: Path) -> None:
    cam = SyntheticCamera("zedmini", seed=11, frames=1)
    with cam:
        world = cam.world
        assert world is not None
        half = world.params.road_w / 2.0
        walk = Walk.open(ideal_walk)
        checked = 0
        for k in range(0, len(walk), 5):
            f = walk.frame(k)
            valid = np.isfinite(f.depth)
            road, curb = (
                (f.labels == L.id_of("road")) & valid,
                (f.labels == L.id_of("curb")) & valid,
            )
            if road.sum() < 500 or curb.sum() < 200:
                continue
            cam_pts = f.intrinsics.backproject(f.depth)
            n, d = fit_plane(cam_pts[road])
            if n @ np.array([0.0, -1.0, 0.0]) < 0:  # orient the normal up (camera y points down)
                n, d = -n, -d
            heights = cam_pts[curb] @ n - d  # above the fitted road plane
            assert np.percentile(heights, 1) > -0.01
            # the curb stone along the main road: its step above the road is the world's curb
            # height there (raised forecourts make it taller)
            wp = world_points(f)[curb]
            strip = (np.abs(wp[:, 0]) >= half) & (np.abs(wp[:, 0]) <= half + 0.15)
            expected = world.ground_z(np.sign(wp[:, 0]) * (half + 0.075), wp[:, 1])
            top = strip & (heights > 0.5 * expected)
            if top.sum() < 50:
                continue
            err = heights[top] - expected[top]
            assert abs(np.median(err)) < 0.01
            assert np.percentile(np.abs(err), 90) < 0.01
            checked += 1
        assert checked >= 2


def test_sidewalk_points_lie_on_the_true_ground(ideal_walk: Path) -> None:
    cam = SyntheticCamera("zedmini", seed=11, frames=1)
    with cam:
        world = cam.world
        assert world is not None
        f = Walk.open(ideal_walk).frame(10)
        sw = (f.labels == L.id_of("sidewalk")) & np.isfinite(f.depth)
        pts = world_points(f)[sw]
        err = pts[:, 2] - world.ground_z(pts[:, 0], pts[:, 1])
    # 1 mm depth quantisation on disk; pixels on cell edges may touch a neighbouring ramp
    assert np.median(np.abs(err)) < 0.003
    assert np.mean(np.abs(err) < 0.01) > 0.98
