from pathlib import Path

import numpy as np
import pytest

from devices.replay import ReplayCamera
from devices.rosbag import McapWalk, export_mcap, import_mcap
from devices.walk import Walk, WalkError


def test_export_replay_and_import_round_trip_exactly(tmp_path: Path, small_walk: Path) -> None:
    walk = Walk.open(small_walk)
    mcap = export_mcap(walk, tmp_path / "bag", progress=False)
    assert mcap.exists() and mcap.suffix == ".mcap"
    # a bare .mcap file replays (what Foxglove and Rerun open)
    with ReplayCamera(mcap) as cam:
        frames = list(cam)
    assert len(frames) == len(walk)
    for f in frames:
        g = walk.frame(f.index)
        assert np.array_equal(np.isfinite(f.depth), np.isfinite(g.depth))
        ok = np.isfinite(g.depth)
        assert np.array_equal(f.depth[ok], g.depth[ok])
        assert np.array_equal(f.labels, g.labels)
        assert np.array_equal(f.color, g.color)
        assert f.imu is not None and g.imu is not None and np.allclose(f.imu.gravity, g.imu.gravity)
    back = import_mcap(tmp_path / "bag", tmp_path / "walk2", progress=False)
    assert len(back) == len(walk) and back.intrinsics == walk.intrinsics
    assert back.meta.camera.profile == "d435" and back.meta.labels == "assist"
    assert "imported_from" in back.meta.provenance
    assert np.array_equal(back.frame(3).labels, walk.frame(3).labels)


def test_unreadable_and_foreign_recordings(tmp_path: Path) -> None:
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"\x89MCAP0\r\n nothing useful")
    with pytest.raises(WalkError, match=r"junk.mcap: not a readable rosbag2/MCAP recording"):
        McapWalk.open(junk)
    with pytest.raises(WalkError, match="no such recording"):
        McapWalk.open(tmp_path / "absent.mcap")


def test_export_refuses_to_overwrite(tmp_path: Path, small_walk: Path) -> None:
    (tmp_path / "bag").mkdir()
    with pytest.raises(WalkError, match="already exists"):
        export_mcap(Walk.open(small_walk), tmp_path / "bag", progress=False)
