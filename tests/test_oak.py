"""OAK-D host-side parts with no device: calibration to intrinsics and message replay."""

import time
from pathlib import Path

import numpy as np
import pytest

dai = pytest.importorskip(
    "depthai",
    reason="depthai cannot be imported (pip install 'assist[oak]')",
    exc_type=ImportError,
)

from devices.camera import CameraError, create_camera  # noqa: E402
from devices.oak import intrinsics_from_calibration  # noqa: E402

W, H = 64, 48


def record(path: Path, frames: list[np.ndarray], kind: object) -> None:
    """Write ImgFrames with depthai's own RecordMessage node in a host-only pipeline."""
    p = dai.Pipeline(False)
    rec = p.create(dai.node.RecordMessage)
    rec.setRecordFile(str(path))
    q = rec.input.createInputQueue()
    p.start()
    for i, data in enumerate(frames):
        f = dai.ImgFrame()
        f.setType(kind)
        f.setWidth(W)
        f.setHeight(H)
        f.setData(data.view(np.uint8).ravel())
        f.setSequenceNum(i)
        q.send(f)
        time.sleep(0.02)
    time.sleep(0.3)
    p.stop()


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("oak")
    calib = dai.CalibrationHandler()
    calib.setCameraIntrinsics(
        dai.CameraBoardSocket.CAM_A, [[80.0, 0, 32.0], [0, 81.0, 24.0], [0, 0, 1]], W, H
    )
    calib.eepromToJsonFile(str(folder / "calib.json"))
    depth = [
        (1000 + np.arange(W * H, dtype=np.uint16).reshape(H, W) + i).astype(np.uint16)
        for i in range(4)
    ]
    depth[0][0, 0] = 0
    color = [np.full((H, W, 3), 30 * i, np.uint8) for i in range(4)]
    record(folder / "depth.mcap", depth, dai.ImgFrame.Type.RAW16)
    record(folder / "color.mcap", color, dai.ImgFrame.Type.RGB888i)
    return folder


def test_calibration_handler_gives_scaled_intrinsics(recording: Path) -> None:
    calib = dai.CalibrationHandler(str(recording / "calib.json"))
    k = intrinsics_from_calibration(dai, calib, W // 2, H // 2)
    assert (k.fx, k.fy, k.cx, k.cy) == pytest.approx((40.0, 40.5, 16.0, 12.0))


def test_message_replay_through_the_oakd_backend(recording: Path) -> None:
    with create_camera("oakd", playback=recording) as cam:
        frames = list(cam)
    # replay, like RealSense playback, may skip a frame: check each one against its sequence number
    assert len(frames) >= 3
    for f in frames:
        seq = f.meta["sequence"]
        assert f.color[0, 0].tolist() == [30 * seq] * 3
        assert f.depth[0, 1] == pytest.approx((1000 + 1 + seq) * 0.001)
        assert np.isnan(f.depth[0, 0]) == (seq == 0)
        assert (f.intrinsics.fx, f.intrinsics.cx) == pytest.approx((80.0, 32.0))


def test_incomplete_playback_folder(tmp_path: Path) -> None:
    with pytest.raises(CameraError, match=r"missing \['color.mcap', 'depth.mcap', 'calib.json'\]"):
        create_camera("oakd", playback=tmp_path).open()
