"""The ZED backends against a faithful fake of the pyzed.sl calls they make (tests/fakes)."""

import sys
from pathlib import Path

import numpy as np
import pytest

from devices.camera import CameraError, create_camera

FAKES = Path(__file__).parent / "fakes"


@pytest.fixture
def fake_sdk(monkeypatch: pytest.MonkeyPatch):  # type: ignore[no-untyped-def]
    monkeypatch.syspath_prepend(str(FAKES))
    for m in ("pyzed", "pyzed.sl"):
        monkeypatch.delitem(sys.modules, m, raising=False)
    import pyzed.sl as sl  # the fake

    yield sl
    for m in ("pyzed", "pyzed.sl"):
        sys.modules.pop(m, None)


def make_svo(sl, path: Path, n: int = 4) -> None:  # type: ignore[no-untyped-def]
    h, w = 376, 672
    bgra = np.zeros((n, h, w, 4), np.uint8)
    bgra[..., 0], bgra[..., 2] = 200, 50  # blue-ish in BGR order
    depth = np.tile((np.arange(w, dtype=np.uint16) * 10 + 500)[None, None], (n, h, 1))
    depth[:, 0, 0] = 0
    sl.write_svo(str(path), bgra, depth, np.arange(n) * 66_666_667, 335.0, 334.0, 335.5, 187.5)


def test_svo_playback_through_zedmini_and_zed(fake_sdk, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    svo = tmp_path / "walk.npz"
    make_svo(fake_sdk, svo)
    for name, profile in (("zedmini", "zedmini"), ("zed", "prgbd")):
        with create_camera(name, playback=svo) as cam:
            frames = list(cam)
            assert cam.profile.name == profile  # type: ignore[attr-defined]
        assert len(frames) == 4
        f = frames[2]
        assert (f.intrinsics.width, f.intrinsics.height, f.intrinsics.fx, f.intrinsics.cy) == (
            672,
            376,
            335.0,
            187.5,
        )
        assert f.color[0, 0].tolist() == [50, 0, 200]  # BGRA -> RGB
        assert np.isnan(f.depth[0, 0]) and f.depth[5, 3] == pytest.approx(0.530)
        assert f.t_ns == 2 * 66_666_667
        # frames are copies: later grabs do not change earlier frames
        assert frames[0].depth[5, 3] == pytest.approx(0.530)


def test_zed_errors(fake_sdk, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(CameraError, match="no such SVO recording"):
        create_camera("zedmini", playback=tmp_path / "none.svo").open()
    with pytest.raises(CameraError, match="could not open the ZED camera"):
        create_camera("zedmini").open()
    with pytest.raises(CameraError, match="expected VGA or HD720"):
        create_camera("zedmini", resolution="4K")


def test_missing_sdk_names_the_install_step(monkeypatch: pytest.MonkeyPatch) -> None:
    import devices.camera as camera

    monkeypatch.setattr(camera.Sdk, "available", lambda self: False)
    with pytest.raises(CameraError, match=r"get_python_api\.py; never `pip install pyzed`"):
        create_camera("zedmini")
