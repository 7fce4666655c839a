"""The benchmarks of the live loop (app/bench/live.py, app/bench/watchdog.py): each runs and
reports what it claims. They run the real model on the wall clock by design: what they measure
is the machine's time."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from app.cli import SAMPLE_WALK, main
from assist.runtime import Segmenter
from tests.conftest import write_synthetic_walk


@pytest.mark.slow
def test_the_live_benchmark_runs_and_reports_every_target(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    walk = write_synthetic_walk(tmp_path / "walk", frames=20, profile="zedmini", size=(320, 240))
    out = tmp_path / "live.json"
    args = ["--frames", "30", "--reps", "1", "--walk", str(walk), "--json", str(out)]
    assert main(["bench", "--suite", "live", *args]) == 0
    res = json.loads(out.read_text())
    assert len(res["targets"]) == 4 and res["model_only_fps"] > 0 and res["pipeline_fps"] > 0
    assert res["memory"]["frames"] == 30 and len(res["memory"]["rss_mb"]) >= 1
    assert res["realtime"]["frames"] > 0  # one pass of the walk at its own pace
    assert res["model_only_cpu_ms"] > 0 and res["pipeline_cpu_ms"]["segment"] > 0
    text = capsys.readouterr().out
    assert "CPU per frame" in text
    assert "glass-to-cue" in text and "of model only" in text


@pytest.mark.slow
def test_the_live_benchmark_runs_through_the_stereo_backend(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    calm_sessions: list[Segmenter] = []
    add = Segmenter.add_calm_session

    def counted(self: Segmenter) -> None:
        calm_sessions.append(self)
        add(self)

    monkeypatch.setattr(Segmenter, "add_calm_session", counted)
    out = tmp_path / "live.json"
    args = ["--depth", "stereo", "--frames", "20", "--reps", "1", "--json", str(out)]
    assert main(["bench", "--suite", "live", *args]) == 0
    res = json.loads(out.read_text())
    assert res["frames"] == 20 and res["frames_delivered"] + res["dropped"] >= 15
    assert res["stereo_ms_p50"] > 0 and res["model_only_latency_ms"] > 0
    # each cue over the mean of the model's times just before and after its pass
    rep = res["reps"][0]
    around = (rep["model_only"]["latency_ms_p50"] + rep["model_only_after"]["latency_ms_p50"]) / 2
    assert rep["model_ms"] == pytest.approx(around, abs=0.01)
    ratios = [c / rep["model_ms"] for c in rep["realtime"]["glass_to_cue_all_ms"]]
    if ratios:
        want = float(np.percentile(ratios, 95))
        assert res["glass_to_cue_over_model_p95"] == pytest.approx(want, abs=2e-3)
    assert list(res["targets"]) == ["glass-to-cue p95 <= 2 x model"]
    # the cues that waited for the model are some of them, counted apart
    after_model = rep["realtime"]["glass_to_cue_model_ms"]
    assert res["model_path_cues_n"] == len(after_model) <= len(ratios)
    assert all(v in rep["realtime"]["glass_to_cue_all_ms"] for v in after_model)
    # the zedmini-uvc backend matches on the CPU: the loop gave its model a calm session (the
    # model alone, timed around the pass, has none); its calls are reported, summed
    assert len(calm_sessions) == 1
    assert res["model_calm_calls"] == rep["realtime"]["model_calm_calls"]
    text = capsys.readouterr().out
    assert "stereo in the backend" in text and "glass-to-cue" in text
    assert "calm session" in text


def test_the_watchdog_bench_injects_and_times_both_faults() -> None:
    from app.bench.watchdog import report, run
    from app.segment import default_model

    res = run(default_model(), SAMPLE_WALK, seconds=1.0, reps=1)
    kinds = [(r["kind"], r["injected"], r.get("announced")) for r in res["faults"]]
    assert kinds == [("camera", True, True), ("model", True, True)]
    assert all(r["named_right"] for r in res["faults"]), res["faults"]
    assert res["camera_delay_ms_max"] is not None and res["model_delay_ms_max"] is not None
    assert "camera stall: 1/1 announced, 1 named right" in report(res)


def test_the_stereo_bench_feeds_frames_as_a_zed_sends_them() -> None:
    """The live stereo bench's frames go through YUV 4:2:2 and OpenCV's YUYV conversion, as a
    ZED's uncompressed UVC stream does: grey (what stereo matching sees) survives within a level,
    colour within a few, and the stream ends like a video file."""
    import cv2

    from app.bench.live import YuyvStream, to_yuyv

    rng = np.random.default_rng(3)
    x = np.linspace(0, 255, 64)
    bgr = np.stack([np.tile(x, (48, 1)), np.tile(x[::-1], (48, 1)), np.full((48, 64), 90.0)], -1)
    bgr = np.clip(bgr + rng.normal(0, 2, bgr.shape), 0, 255).astype(np.uint8)
    yuyv = to_yuyv(bgr)
    assert yuyv.shape == (48, 64, 2) and yuyv.dtype == np.uint8
    stream = YuyvStream([yuyv, yuyv], 15.0)
    assert stream.isOpened() and stream.get(cv2.CAP_PROP_FPS) == 15.0
    ok, back = stream.read()
    assert ok and back is not None and back.shape == bgr.shape
    grey = cv2.cvtColor(back, cv2.COLOR_BGR2GRAY).astype(int)
    assert np.abs(grey - cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)).mean() < 1.0
    assert np.abs(back.astype(int) - bgr).mean() < 4.0
    assert stream.read()[0] and stream.read() == (False, None)
