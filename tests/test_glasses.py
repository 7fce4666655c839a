"""The glasses backend on a video file (OpenCV opens files and UVC devices alike)."""

from pathlib import Path

import cv2
import numpy as np
import pytest

from devices.camera import CameraError, create_camera
from devices.profiles import load_profile
from devices.replay import ReplayCamera
from devices.walk import Walk


def make_video(path: Path, walk: Path) -> int:
    w = Walk.open(walk)
    k = w.intrinsics
    out = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"MJPG"), 15, (k.width, k.height))
    for f in w.frames():
        out.write(cv2.cvtColor(f.color, cv2.COLOR_RGB2BGR))
    out.release()
    return len(w)


def test_rgb_only_mode_says_it_is_degraded(tmp_path: Path, small_walk: Path) -> None:
    n = make_video(tmp_path / "g.avi", small_walk)
    with create_camera("glasses", device=str(tmp_path / "g.avi")) as cam:
        frames = list(cam)
    assert len(frames) == n
    f = frames[0]
    assert np.isnan(f.depth).all() and "rgb-only" in str(f.meta["degraded"])
    assert f.meta["intrinsics"].startswith("nominal") and f.intrinsics == load_profile(
        "glasses"
    ).intrinsics(160, 120)
    assert f.imu is not None and f.imu.gravity[1] > 0.9  # pitched down: gravity mostly along +y
    assert f.imu.gravity[2] > 0.2  # and partly forward (the camera looks down)
    assert f.meta["mount"] == {"height_m": 1.62, "pitch_deg": 14.0}


def test_paired_depth_and_calibration(tmp_path: Path, small_walk: Path) -> None:
    make_video(tmp_path / "g.avi", small_walk)
    calib = tmp_path / "calib.yaml"
    calib.write_text("width: 320\nheight: 240\nfx: 300.0\nfy: 301.0\ncx: 159.5\ncy: 119.5\n")
    with create_camera(
        "glasses", device=str(tmp_path / "g.avi"), depth=ReplayCamera(small_walk), calibration=calib
    ) as cam:
        frames = list(cam)
    walk = Walk.open(small_walk)
    assert "degraded" not in frames[0].meta and frames[0].meta["depth"] == "paired source"
    assert np.array_equal(np.isfinite(frames[2].depth), np.isfinite(walk.frame(2).depth))
    assert frames[0].intrinsics.fx == pytest.approx(150.0) and frames[0].intrinsics.width == 160


def test_missing_device_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(CameraError, match="cannot open UVC camera or video"):
        create_camera("glasses", device=str(tmp_path / "nothing.avi")).open()
