import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from app.cli import main
from devices.walk import Walk

ROOT = Path(__file__).resolve().parents[1]


def test_record_from_replay_loses_no_frame(tmp_path: Path, small_walk: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert (
        main(
            [
                "record",
                "--camera",
                "replay",
                "--walk",
                str(small_walk),
                "--out",
                str(tmp_path / "r"),
                "--fast",
                "-q",
            ]
        )
        == 0
    )
    assert "dropped 0" in capsys.readouterr().out
    src, rec = Walk.open(small_walk), Walk.open(tmp_path / "r")
    assert len(rec) == len(src) and rec.meta.complete and rec.meta.labels == "assist"
    for k in range(len(src)):
        a, b = src.frame(k), rec.frame(k)
        assert np.array_equal(np.isfinite(a.depth), np.isfinite(b.depth))
        assert np.nanmax(np.abs(a.depth - b.depth)) <= 0.001
        assert np.array_equal(a.labels, b.labels)


def test_killing_the_recorder_leaves_a_readable_walk(tmp_path: Path) -> None:
    out = tmp_path / "killed"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "app.cli",
            "record",
            "--camera",
            "synthetic",
            "--camera-profile",
            "oakd",
            "--frames",
            "300",
            "--fast",
            "--out",
            str(out),
            "-q",
        ],
        cwd=ROOT,
    )
    ts = out / "timestamps.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if ts.exists() and ts.read_text().count("\n") >= 6:
            break
        time.sleep(0.2)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    walk = Walk.open(out)
    assert len(walk) >= 5 and not walk.meta.complete
    assert all(f.index == k for k, f in enumerate(walk.frames()))
