"""No network: `assist run` and `assist cameras` open no internet socket (strace)."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from devices.offline import OFFLINE_ENV

STRACE = shutil.which("strace")
pytestmark = pytest.mark.skipif(
    STRACE is None, reason="strace is not installed (Debian: apt install strace)"
)


def _internet_calls(tmp_path: Path, *args: str) -> list[str]:
    log = tmp_path / "strace.txt"
    env = {k: v for k, v in __import__("os").environ.items() if k not in OFFLINE_ENV}
    cmd = [str(STRACE), "-f", "-qq", "-e", "trace=network", "-o", str(log)]
    cmd += [sys.executable, "-m", "app.cli", *args]
    done = subprocess.run(
        cmd, env=env, capture_output=True, text=True, timeout=300, cwd=Path(__file__).parents[1]
    )
    assert done.returncode == 0, done.stderr[-2000:]
    calls = log.read_text().splitlines()
    return [c for c in calls if ("AF_INET" in c or "AF_INET6" in c) and "AF_UNIX" not in c]


def test_assist_cameras_stays_off_the_network(tmp_path: Path) -> None:
    assert _internet_calls(tmp_path, "cameras") == []


def test_assist_run_stays_off_the_network(tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert (
        _internet_calls(
            tmp_path, "run", "--fast", "--frames", "10", "--no-video", "--out", str(out), "-q"
        )
        == []
    )
