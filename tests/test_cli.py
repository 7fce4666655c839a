import subprocess
import sys
from pathlib import Path

import cv2

from app.cli import main


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "app.cli", *args], capture_output=True, text=True, timeout=300
    )


def test_help_lists_the_commands() -> None:
    out = run("--help")
    assert out.returncode == 0
    for cmd in ("cameras", "synth", "walk", "bench"):
        assert cmd in out.stdout


def test_cameras_lists_backends_sdks_and_profiles(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["cameras"]) == 0
    out = capsys.readouterr().out
    assert "replay" in out and "synthetic" in out
    assert "pyrealsense2" in out and ("assist[realsense]" in out or "installed" in out)
    assert "pyzed.sl" in out and "never `pip install pyzed`" in out
    assert "glasses" in out and "oakd" in out


def test_cameras_survives_an_sdk_that_fails_to_enumerate(monkeypatch, capsys) -> None:  # type: ignore[no-untyped-def]
    from devices.oak import OakCamera

    def fails() -> list[object]:
        raise RuntimeError("Couldn't retrieve all connected devices - status 12")

    monkeypatch.setattr(OakCamera, "list_devices", staticmethod(fails))
    assert main(["cameras"]) == 0
    out = capsys.readouterr().out
    assert "(cannot list devices: Couldn't retrieve all connected devices - status 12)" in out
    assert "synthetic" in out and "camera profiles" in out  # the rest is still listed


def test_synth_info_view(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    walk = tmp_path / "w"
    assert (
        main(
            [
                "synth",
                "--camera",
                "glasses",
                "--frames",
                "4",
                "--seed",
                "2",
                "--size",
                "96x72",
                "--out",
                str(walk),
                "-q",
            ]
        )
        == 0
    )
    capsys.readouterr()
    assert main(["walk", "info", str(walk)]) == 0
    info = capsys.readouterr().out
    assert (
        "frames     4" in info
        and "intrinsics 96x72" in info
        and "depth      " in info
        and " m (1st-99th" in info
    )
    assert (walk / "synthetic.json").exists()
    assert (
        main(["walk", "view", str(walk), "--out", str(tmp_path / "sheet.png"), "--rows", "3"]) == 0
    )
    sheet = cv2.imread(str(tmp_path / "sheet.png"))
    assert sheet.shape[1] == 3 * 96 and sheet.shape[0] >= 3 * 72
    assert main(["walk", "view", str(walk), "--out", str(tmp_path / "walk.mp4")]) == 0
    video = cv2.VideoCapture(str(tmp_path / "walk.mp4"))
    assert int(video.get(cv2.CAP_PROP_FRAME_COUNT)) == 4
    assert main(["walk", "export", str(walk), "--out", str(tmp_path / "bag"), "-q"]) == 0
    assert (
        main(
            [
                "walk",
                "import",
                str(tmp_path / "bag" / "bag.mcap"),
                "--out",
                str(tmp_path / "w2"),
                "-q",
            ]
        )
        == 0
    )
    assert "frames     4" in capsys.readouterr().out


def test_user_errors_are_one_line_with_exit_code_2(tmp_path: Path) -> None:
    out = run("walk", "info", str(tmp_path / "missing"))
    assert out.returncode == 2
    assert out.stderr.strip().count("\n") == 0
    assert "missing: no such walk folder" in out.stderr
    out = run("synth", "--camera", "kinect", "--out", str(tmp_path / "x"), "-q")
    assert out.returncode == 2 and "unknown camera profile 'kinect'" in out.stderr
    out = run("synth", "--size", "320by240", "--out", str(tmp_path / "x"))
    assert out.returncode == 2 and "expected WIDTHxHEIGHT" in out.stderr
