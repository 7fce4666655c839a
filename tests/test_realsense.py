"""The d435 backend against real librealsense recordings made with rs.software_device + rs.recorder."""

import contextlib
import sqlite3
import time
from pathlib import Path

import numpy as np
import pytest

from devices.native import LIBUSB, ensure

# pyrealsense2 links libusb-1.0: the system's, else the libusb-package wheel's (devices.native).
# Without either its import raises an ImportError that is not a ModuleNotFoundError.
LIBUSB_SOURCE = ensure(LIBUSB)
rs = pytest.importorskip(
    "pyrealsense2",
    reason=f"pyrealsense2 cannot be imported (pip install 'assist[realsense]'; libusb-1.0: {LIBUSB_SOURCE}, {LIBUSB.hint()})",
    exc_type=ImportError,
)

from app.cli import main  # noqa: E402
from devices.camera import create_camera  # noqa: E402
from devices.walk import Walk  # noqa: E402

W, H = 64, 48


def make_recording(path: Path, frames: int = 6) -> list[np.ndarray]:
    """A rosbag2 .db3 written by librealsense's own recorder from a software device."""
    dev = rs.software_device()
    depth_s, color_s = dev.add_sensor("Depth"), dev.add_sensor("Color")
    intr = rs.intrinsics()
    intr.width, intr.height, intr.fx, intr.fy, intr.ppx, intr.ppy = W, H, 50.0, 51.0, 31.5, 23.5
    intr.model, intr.coeffs = rs.distortion.none, [0.0] * 5

    def stream(kind, uid, bpp, fmt):  # type: ignore[no-untyped-def]
        vs = rs.video_stream()
        vs.type, vs.index, vs.uid, vs.width, vs.height, vs.fps, vs.bpp, vs.fmt, vs.intrinsics = (
            kind,
            0,
            uid,
            W,
            H,
            30,
            bpp,
            fmt,
            intr,
        )
        return vs

    dprof = depth_s.add_video_stream(stream(rs.stream.depth, 0, 2, rs.format.z16))
    cprof = color_s.add_video_stream(stream(rs.stream.color, 1, 3, rs.format.rgb8))
    depth_s.add_read_only_option(rs.option.depth_units, 0.001)
    rec = rs.recorder(str(path), dev)
    q = rs.frame_queue(16)
    depth_s.open(dprof)
    color_s.open(cprof)
    depth_s.start(q)
    color_s.start(q)
    written = []
    for i in range(frames):
        d = (1000 + 10 * np.arange(W * H, dtype=np.uint16).reshape(H, W) % 3000 + i).astype(
            np.uint16
        )
        d[0, 0] = 0  # an invalid pixel
        written.append(d)
        for sensor, prof, data, bpp in (
            (depth_s, dprof, d, 2),
            (color_s, cprof, np.full((H, W, 3), 20 * i, np.uint8), 3),
        ):
            f = rs.software_video_frame()
            f.pixels, f.stride, f.bpp = data.tobytes(), W * bpp, bpp
            f.timestamp, f.domain, f.frame_number = i * 33.3, rs.timestamp_domain.hardware_clock, i
            f.profile = prof.as_video_stream_profile()
            sensor.on_video_frame(f)
        time.sleep(0.03)
    for s in (depth_s, color_s):
        s.stop()
        s.close()
    del rec
    return written


def stored_frames(path: Path) -> int:
    """Frames the file holds, counted in its sqlite tables: what a lossless reader must deliver
    (the recorder itself may drop one on a loaded machine)."""
    with contextlib.closing(sqlite3.connect(path)) as db:
        counts = db.execute(
            "SELECT t.name, COUNT(*) FROM messages m JOIN topics t ON m.topic_id = t.id "
            "WHERE t.name LIKE '%/image/data/%' GROUP BY t.name"
        ).fetchall()
    assert len(counts) == 2, counts  # the depth and the colour stream
    return min(n for _, n in counts)


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[np.ndarray]]:
    path = tmp_path_factory.mktemp("rs") / "walk.db3"
    written = make_recording(path)
    assert stored_frames(path) >= len(written) - 1, "the recorder lost more than one frame"
    return path, written


def offset_mm(depth: np.ndarray, written: list[np.ndarray]) -> int:
    """Which written frame this is: recorded frame k carries a +k mm offset."""
    return round(float(np.nanmedian(depth - written[0].astype(np.float32) * 0.001)) * 1000)


def test_playback_through_the_d435_backend(recording) -> None:  # type: ignore[no-untyped-def]
    path, written = recording
    with create_camera("d435", playback=path) as cam:
        frames = list(cam)
        assert cam.depth_scale == pytest.approx(0.001)  # type: ignore[attr-defined]
    numbers = [f.meta["frame_number"] for f in frames]
    assert numbers == sorted(set(numbers)) and len(numbers) == stored_frames(path)
    f = frames[-1]
    assert (f.intrinsics.width, f.intrinsics.height) == (W, H)
    assert (f.intrinsics.fx, f.intrinsics.fy, f.intrinsics.cx, f.intrinsics.cy) == pytest.approx(
        (50.0, 51.0, 31.5, 23.5)
    )
    k = f.meta["frame_number"]
    expected = written[k].astype(np.float32) * 0.001
    assert np.isnan(f.depth[0, 0])
    assert np.allclose(f.depth[1:], expected[1:], atol=1e-6)
    assert f.color[0, 0].tolist() == [20 * k] * 3


def test_a_slow_reader_gets_every_frame_once(recording) -> None:  # type: ignore[no-untyped-def]
    """The pipeline plays the file in real time until open() switches it off; the rewind there
    replays what a slow reader would have lost, and the replayed duplicates are skipped."""
    path, _ = recording
    for _ in range(4):  # the loss was a race: about two plays in five lost 2-3 frames
        numbers = []
        with create_camera("d435", playback=path) as cam:
            for f in cam:
                numbers.append(f.meta["frame_number"])
                time.sleep(0.05)  # slower than the recording's 30 fps
            assert numbers == sorted(set(numbers)) and len(numbers) == stored_frames(path)


def test_a_late_switch_out_of_real_time_keeps_the_order(recording, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """A librealsense whose pipeline starts a device other than the resolved one plays the file
    in real time until open() switches it off and rewinds; a frame dispatched before the rewind
    may then arrive after it, and read() skips it, so timestamps only increase."""
    path, _ = recording
    resolve, seek = rs.config.resolve, rs.playback.seek

    def elsewhere(cfg, pipe):  # type: ignore[no-untyped-def]
        # the file loaded into another pipeline's context: the started device stays real time
        other = rs.config()
        other.enable_device_from_file(str(path), repeat_playback=False)
        return resolve(other, rs.pipeline())

    seeks = []

    def counted(pb, t):  # type: ignore[no-untyped-def]
        seeks.append(t)
        return seek(pb, t)

    monkeypatch.setattr(rs.config, "resolve", elsewhere)
    monkeypatch.setattr(rs.playback, "seek", counted)
    for _ in range(3):
        with create_camera("d435", playback=path) as cam:
            stamps, numbers = [], []
            for f in cam:
                stamps.append(f.t_ns)
                numbers.append(f.meta["frame_number"])
                time.sleep(0.05)
        assert stamps == sorted(set(stamps)) and numbers == sorted(set(numbers))
        assert len(numbers) >= stored_frames(path) - 2  # at most the frames in flight are lost
    assert len(seeks) == 3  # the rewind ran each time


def test_walk_import_converts_a_db3(recording, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    path, written = recording
    assert main(["walk", "import", str(path), "--out", str(tmp_path / "w"), "-q"]) == 0
    walk = Walk.open(tmp_path / "w")
    assert len(walk) == stored_frames(path) and walk.meta.camera.profile == "d435"
    ks = [offset_mm(walk.frame(i).depth, written) for i in range(len(walk))]
    assert ks == sorted(set(ks)) and ks[0] >= 0 and ks[-1] < len(written)
    for i in (0, len(walk) - 1):
        expected = written[ks[i]][1:].astype(np.float32) * 0.001
        assert np.nanmax(np.abs(walk.frame(i).depth[1:] - expected)) <= 0.0005 + 1e-6


def test_missing_recording_is_a_clear_error(tmp_path: Path) -> None:
    from devices.camera import CameraError

    with pytest.raises(CameraError, match="no such recording"):
        create_camera("d435", playback=tmp_path / "none.db3").open()
