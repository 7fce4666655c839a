import itertools
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from devices.camera import REGISTRY, CameraError, create_camera
from devices.replay import ReplayCamera
from devices.walk import Walk


def test_replay_returns_what_was_written(small_walk: Path) -> None:
    walk = Walk.open(small_walk)
    with create_camera("replay", walk=small_walk) as cam:
        frames = list(cam)
    assert len(frames) == len(walk)
    for f in frames:
        g = walk.frame(f.index)
        ok = np.isfinite(g.depth)
        assert np.array_equal(np.isfinite(f.depth), ok)
        assert np.abs(f.depth[ok] - g.depth[ok]).max() <= 0.001
        assert np.array_equal(f.labels, g.labels)
        assert f.t_ns == g.t_ns - walk.t_ns[0]


def test_labels_can_be_left_unread(small_walk: Path, tmp_path: Path) -> None:
    from devices.rosbag import export_mcap

    mcap = export_mcap(Walk.open(small_walk), tmp_path / "w.mcap", progress=False)
    for source in (small_walk, mcap):
        with ReplayCamera(source) as cam:
            assert cam.read().labels is not None
        with ReplayCamera(source, labels=False) as cam:
            f = cam.read()
        assert f.labels is None and f.depth.shape == (120, 160)


def test_loop_keeps_indices_and_time_increasing(small_walk: Path) -> None:
    with ReplayCamera(small_walk, loop=True) as cam:
        frames = [cam.read() for _ in range(15)]
    assert [f.index for f in frames] == list(range(15))
    t = [f.t_ns for f in frames]
    assert all(b > a for a, b in itertools.pairwise(t))
    assert frames[6].meta["walk_index"] == 0


def test_realtime_paces_by_timestamps(small_walk: Path) -> None:
    with ReplayCamera(small_walk, realtime=True) as cam:
        start = time.monotonic()
        frames = list(cam)
        elapsed = time.monotonic() - start
    # six frames at 15 fps span 5/15 s; pacing can only make it slower, never faster
    assert elapsed >= (frames[-1].t_ns - frames[0].t_ns) * 1e-9 - 0.01


def test_bad_frames_are_skipped_not_fatal(tmp_path: Path, small_walk: Path) -> None:
    walk_dir = tmp_path / "w"
    shutil.copytree(small_walk, walk_dir)
    (walk_dir / "color" / "000001.jpg").write_bytes(b"not a jpeg")
    with ReplayCamera(walk_dir) as cam:
        frames = list(cam)
    assert len(frames) == 5
    assert "color/000001.jpg" in cam.problems[0]


def test_registry_names_and_errors(tmp_path: Path) -> None:
    assert {"replay", "synthetic"} <= set(REGISTRY)
    with pytest.raises(
        CameraError, match=r"unknown camera 'kinect'; known cameras: .*replay, .*synthetic"
    ):
        create_camera("kinect")
    with pytest.raises(CameraError, match="no such walk folder"):
        ReplayCamera(tmp_path / "missing").open()
    with pytest.raises(CameraError, match="not open"):
        ReplayCamera(tmp_path).read()
