import numpy as np
import pytest

from devices.frame import Frame, FrameError, Intrinsics, depth_to_mm, mm_to_depth


def test_intrinsics_from_fov_round_trips_the_fov() -> None:
    k = Intrinsics.from_fov(640, 360, 69.4, 42.6)
    assert k.hfov_deg == pytest.approx(69.4)
    assert k.vfov_deg == pytest.approx(42.6)
    assert (k.cx, k.cy) == (319.5, 179.5)


def test_scaled_keeps_pixel_centres_and_fov() -> None:
    k = Intrinsics.from_fov(640, 480, 60.0, 45.0).scaled(320, 240)
    assert (k.width, k.height) == (320, 240)
    assert k.cx == pytest.approx(159.5)
    assert k.hfov_deg == pytest.approx(60.0)


def test_backproject_puts_principal_point_on_axis() -> None:
    k = Intrinsics(5, 3, 10.0, 10.0, 2.0, 1.0)
    depth = np.full((3, 5), 2.0, np.float32)
    pts = k.backproject(depth)
    assert pts[1, 2].tolist() == [0.0, 0.0, 2.0]
    assert pts[1, 4, 0] == pytest.approx(0.4)
    with pytest.raises(FrameError, match="intrinsics are 5x3"):
        k.backproject(np.zeros((2, 2), np.float32))


def test_depth_mm_round_trip_within_half_a_millimetre() -> None:
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.2, 30.0, (40, 50)).astype(np.float32)
    depth[0, :5] = np.nan
    depth[1, 0] = 70.0  # beyond uint16 millimetres: invalid
    back = mm_to_depth(depth_to_mm(depth))
    assert np.isnan(back[0, :5]).all() and np.isnan(back[1, 0])
    ok = np.isfinite(depth) & (depth < 65)
    assert np.abs(back[ok] - depth[ok]).max() <= 0.0005 + 1e-6


def test_frame_checks_types_and_sizes() -> None:
    k = Intrinsics(4, 3, 5.0, 5.0, 1.5, 1.0)
    color = np.zeros((3, 4, 3), np.uint8)
    depth = np.zeros((3, 4), np.float32)
    Frame(color, depth, 0, 0, k)
    with pytest.raises(FrameError, match="uint8"):
        Frame(color.astype(np.float32), depth, 0, 0, k)
    with pytest.raises(FrameError, match="float32"):
        Frame(color, depth.astype(np.float64), 0, 0, k)
    with pytest.raises(FrameError, match="sizes disagree"):
        Frame(color, np.zeros((2, 4), np.float32), 0, 0, k)
    with pytest.raises(FrameError, match="labels are 2x2"):
        Frame(color, depth, 0, 0, k, labels=np.zeros((2, 2), np.uint8))
