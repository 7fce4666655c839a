"""The live loop under injected faults: each yields the right cue and the loop goes on.

The camera is a faithful fake of a live one: it serves the bundled sample walk by the loop's
time (the frame for "now", sleeping until the next), so a stall or a disconnect loses frames
and a reconnect continues from the present. The segmenter reads the walk's ground-truth labels
(fast and exact), so these tests exercise the loop, not the model; `test_assist_run_*` runs the
real model end to end, on the wall.

The threaded runs go on a `SimClock`: every thread of the loop, the fakes' paces, stalls and
hangs, the sound card's callbacks and the vibration device's pulses are simulated time, so a
run lasts as long as its computing (no waiting), a deadline of "within 500 ms" is the loop's
own time however busy the machine is, and every run asserts that no thread blocked outside
the clock (`stalls == 0`).
"""

from __future__ import annotations

import json
import os
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from app.cli import SAMPLE_WALK, main
from app.live import Clock, DropQueue, LiveConfig, LiveLoop, RunOptions, SimClock
from app.live.cpus import WORKER_NAME, cannot_pin
from app.live.guidance import Stamps
from devices.walk import Walk
from feedback.profile import load_feedback_profile
from tests.fakes.fake_sounddevice import FakeSoundDevice
from tests.fakes.live import LiveFake, TruthSegmenter


def run_with_faults(
    tmp_path: Path,
    seconds: float = 3.0,
    sd: Any = None,
    profile: str = "default",
    show: bool = False,
    haptics: Any = None,
    haptics_reopen: Any = None,
    repeat_input: Any = None,
    config: LiveConfig | None = None,
    clock: SimClock | None = None,
    camera: type[LiveFake] = LiveFake,
    pin_threads: bool = True,
    segmenter: type[TruthSegmenter] = TruthSegmenter,
    **faults: Any,
) -> tuple[dict[str, Any], list[dict[str, Any]], dict[str, Any]]:
    clock = clock or SimClock()
    shared: dict[str, Any] = {"walk": Walk.open(SAMPLE_WALK), "clock": clock, **faults}
    fps = shared["walk"].meta.fps
    opts = RunOptions(
        out=tmp_path / "run",
        profile=load_feedback_profile(profile),
        frames=int(seconds * fps),
        video=False,
        show=show,
        sd=sd or FakeSoundDevice(outputs=0),
        fps=fps,
        progress=False,
        haptics=haptics,
        haptics_reopen=haptics_reopen,
        repeat_input=repeat_input,
        config=config or LiveConfig(),
        clock=clock,
        pin_threads=pin_threads,
    )
    loop = LiveLoop(lambda: camera(shared), lambda: segmenter(shared), opts)
    shared["t0"] = clock.now()
    res = run_until(loop, clock, seconds + 15.0)
    assert clock.stalls == 0  # no thread of the loop blocked outside its clock
    # session time is the clock's time since the loop started: put fault times on it
    shift = shared["t0"] - loop.t_start
    cues = [json.loads(line) for line in (opts.out / "cues.jsonl").read_text().splitlines()]
    for c in cues:
        c["fault_s"] = c["t_s"] - shift
    return res.summary, cues, shared


def run_until(loop: LiveLoop, clock: SimClock, limit_s: float) -> Any:
    """`loop.run()`, stopped after `limit_s` of the clock: a loop that never recovers would
    wait for its frames for good; this ends it and lets the asserts fail."""
    done = threading.Event()

    def deadline() -> None:  # outside the clock's threads: it never holds time back
        if not clock.wait(done, limit_s):
            loop.stop()

    with clock.member():  # before the deadline's first wait: time waits for the loop to start
        threading.Thread(target=deadline, daemon=True).start()
        try:
            return loop.run()
        finally:
            done.set()


def _first(cues: list[dict[str, Any]], kind: str, after_s: float = 0.0) -> dict[str, Any]:
    return next(c for c in cues if c["kind"] == kind and c["fault_s"] >= after_s)


def test_drop_queue_never_blocks_and_drops_the_oldest() -> None:
    q: DropQueue[int] = DropQueue(2)
    for i in range(5):
        q.put(i)
    assert q.dropped == 3 and q.get(0.0) == 3 and q.get(0.0) == 4 and q.get(0.0) is None


def test_a_clean_run_guides_and_never_says_lost(tmp_path: Path) -> None:
    summary, cues, _ = run_with_faults(tmp_path, seconds=2.5)
    kinds = [c["kind"] for c in cues]
    assert "direction" in kinds and "lost" not in kinds
    assert summary["frames_processed"] >= 0.8 * 2.5 * 15
    assert not any(summary["faults"].values())
    for key in ("queue_wait", "model", "plan", "glass_to_feedback"):
        assert summary["stages_ms"][key]["n"] == summary["frames_processed"]
    cpu = summary["cpu_ms_per_frame"]  # where the CPU went: each stage thread, and the whole
    assert cpu["feedback"] > 0 and cpu["segment"] >= 0 and cpu["capture"] > 0
    parts = cpu["capture"] + cpu["segment"] + cpu["feedback"] + cpu["outputs"]
    assert parts == pytest.approx(cpu["total"], abs=0.05) and 0 < cpu["cores_busy"] <= (
        os.cpu_count() or 64
    )


def test_the_camera_opens_after_the_walks_phrases_are_ready(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # a camera streams from open(): opened before the speech was made, its first frames would
    # have waited that long, and the walker would hear them late
    import app.live.loop as loop_module
    from tests.fakes import live as fakes

    order: list[str] = []
    monkeypatch.setattr(loop_module, "speech", lambda text, *a: order.append("speech"))
    real_open = fakes.LiveFake.open

    def opened(self: Any) -> None:
        order.append("open")
        real_open(self)

    monkeypatch.setattr(fakes.LiveFake, "open", opened)
    run_with_faults(tmp_path, seconds=0.5)
    assert "speech" in order and order.index("open") > max(
        k for k, what in enumerate(order) if what == "speech"
    )


def test_a_missing_speech_engine_before_the_walk_is_logged_in_events(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import app.live.loop as loop_module
    from feedback.audio import SpeechUnavailable

    def mute(text: str, *a: Any) -> None:
        raise SpeechUnavailable("no speech engine here")

    monkeypatch.setattr(loop_module, "speech", mute)
    summary, _, _ = run_with_faults(tmp_path, seconds=0.5)
    assert "no speech engine here" in summary["notices"]
    events = (tmp_path / "run" / "events.jsonl").read_text()
    assert "no speech engine here" in events


def test_glass_to_cue_counts_the_backends_stereo_matching(tmp_path: Path) -> None:
    # the image existed before the backend matched the pair: every frame's feedback, and so
    # its cues (stamped the same way), is that much later after the glass
    plain, _, _ = run_with_faults(tmp_path / "plain", seconds=2.5)
    stereo, _, _ = run_with_faults(tmp_path / "stereo", seconds=2.5, backend_ms=40.0)
    f0, f1 = (s["stages_ms"]["glass_to_feedback"]["p50"] for s in (plain, stereo))
    assert f1 - f0 == pytest.approx(40.0, abs=5.0), (f0, f1)
    assert stereo["cues"] and stereo["glass_to_cue_ms"]["p50"] >= 40.0


class AffinityFake(LiveFake):
    """Notes the cores the thread reading it may run on."""

    def read(self) -> Any:
        self.s["read_cpus"] = os.sched_getaffinity(0)
        return super().read()


class StereoFake(AffinityFake):
    """As a stereo backend matched on the CPU says of itself."""

    cpu_stereo = True


def thread_events(run: Path) -> list[str]:
    events = [json.loads(line) for line in (run / "events.jsonl").read_text().splitlines()]
    return [e["message"] for e in events if e["source"] == "threads"]


@pytest.mark.skipif(cannot_pin() is not None, reason=str(cannot_pin()))
def test_a_cpu_stereo_camera_is_read_on_one_core_with_opencvs_workers_on_the_others(
    tmp_path: Path,
) -> None:
    allowed = os.sched_getaffinity(0)
    _, _, shared = run_with_faults(tmp_path, seconds=0.5, camera=StereoFake)
    assert shared["read_cpus"] == {min(allowed)}
    (said,) = thread_events(tmp_path / "run")
    assert said.startswith(f"capture thread on CPU {min(allowed)}, OpenCV's")
    workers = [
        int(t)
        for t in os.listdir("/proc/self/task")
        if Path(f"/proc/self/task/{t}/comm").read_text().strip() == WORKER_NAME
    ]
    assert workers and all(os.sched_getaffinity(t) == allowed for t in workers)  # released


class CalmableSegmenter(TruthSegmenter):
    """Has a calm session as `Segmenter` has; notes whether each call ran on it."""

    calm = False

    def add_calm_session(self) -> None:
        self.s["calm_sessions"] = self.s.get("calm_sessions", 0) + 1

    def segment(self, frame: Any) -> Any:
        self.s.setdefault("calm_calls", []).append(self.calm)
        return super().segment(frame)


@pytest.mark.parametrize("model_s, calm", [(0.0, False), (0.1, True)])
def test_with_cpu_stereo_a_call_a_new_frame_overlapped_is_followed_by_a_calm_one(
    tmp_path: Path, model_s: float, calm: bool
) -> None:
    # frames 1/15 s apart: a model that takes 0.1 s is overlapped by a delivery every call
    summary, _, shared = run_with_faults(
        tmp_path,
        seconds=1.0,
        camera=StereoFake,
        pin_threads=False,
        segmenter=CalmableSegmenter,
        model_s=model_s,
    )
    calls = shared["calm_calls"]
    assert shared["calm_sessions"] == 1 and len(calls) >= 5
    assert calls[0] is False  # nothing overlapped yet
    assert set(calls[1:]) == {calm}
    assert summary["model_calm_calls"] == calls.count(True)


def test_other_cameras_never_ask_for_the_calm_session(tmp_path: Path) -> None:
    summary, _, shared = run_with_faults(
        tmp_path, seconds=1.0, segmenter=CalmableSegmenter, model_s=0.1
    )
    assert "calm_sessions" not in shared and set(shared["calm_calls"]) == {False}
    assert summary["model_calm_calls"] == 0


@pytest.mark.parametrize("camera, pin", [(StereoFake, False), (AffinityFake, True)])
def test_other_cameras_and_no_pin_threads_leave_the_threads_to_the_os(
    tmp_path: Path, camera: type[LiveFake], pin: bool
) -> None:
    if not hasattr(os, "sched_getaffinity"):
        pytest.skip("no thread affinity on this system")
    _, _, shared = run_with_faults(tmp_path, seconds=0.5, camera=camera, pin_threads=pin)
    assert shared["read_cpus"] == os.sched_getaffinity(0)
    assert thread_events(tmp_path / "run") == []


def test_camera_disconnect_says_lost_then_back_after_reopening(tmp_path: Path) -> None:
    summary, cues, shared = run_with_faults(tmp_path, seconds=3.5, disconnect=(1.0, 1.8))
    lost = _first(cues, "lost", 0.9)
    assert "camera" in lost["text"]
    assert lost["fault_s"] - 1.0 <= 0.5  # said within 500 ms of the disconnect
    back = _first(cues, "info", 1.8)
    assert "back" in back["text"] and back["fault_s"] - 1.8 < 1.5
    assert summary["faults"]["camera_errors"] >= 1 and summary["faults"]["camera_reopens"] >= 1
    assert shared["opens"] >= 3  # the first open, failed retries, the one that worked
    assert shared["next"] > 3.0 * 15  # frames kept coming after the reconnect


def test_a_camera_stall_says_lost_within_500_ms(tmp_path: Path) -> None:
    summary, cues, _ = run_with_faults(tmp_path, seconds=3.0, stall=(1.0, 1.9))
    lost = _first(cues, "lost", 0.9)
    assert "camera" in lost["text"] and lost["fault_s"] - 1.0 <= 0.5
    assert _first(cues, "info", 1.9)["text"] == "perception back"
    assert summary["lost_cues"] and summary["lost_cues"][0]["after_last_scene_ms"] <= 500


def test_a_lost_audio_device_is_announced_and_reopened(tmp_path: Path) -> None:
    clock = SimClock()
    sd = FakeSoundDevice(clock=clock, unplug_after_s=1.0)
    summary, cues, shared = run_with_faults(tmp_path, seconds=3.0, sd=sd, clock=clock)
    texts = [c["text"] for c in cues]
    assert "audio lost" in texts and "audio back" in texts
    assert texts.index("audio lost") < texts.index("audio back")
    unplugged = sd.streams[0].unplugged_at
    assert unplugged is not None
    lost = next(c for c in cues if c["text"] == "audio lost")
    assert 0.0 <= lost["fault_s"] - (unplugged - shared["t0"]) <= 0.5  # said within 500 ms
    assert summary["faults"]["audio_lost"] == 1 and summary["audio"]["live"]
    assert len(sd.streams) >= 2  # reopened
    assert np.abs(sd.streams[-1].signal()).max(initial=0) > 0  # and sound again after


def test_assist_run_writes_the_four_outputs_with_the_real_model(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "out"
    assert main(["run", "--fast", "--frames", "30", "--out", str(out), "-q"]) == 0
    for name in ("cues.jsonl", "audio.wav", "overlay.mp4", "latency.json", "events.jsonl"):
        assert (out / name).stat().st_size > 0, name
    lat = json.loads((out / "latency.json").read_text())
    assert lat["frames_processed"] == 30 and lat["stages_ms"]["model"]["p50"] > 0
    assert "cues" in capsys.readouterr().out


def test_assist_run_names_a_missing_walk(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["run", "--walk", str(tmp_path / "nope"), "--out", str(tmp_path / "o")]) == 2
    assert "nope" in capsys.readouterr().err


@pytest.mark.parametrize("profile", ["haptic-only", "quiet"])
def test_other_profiles_run(tmp_path: Path, profile: str) -> None:
    summary, _, _ = run_with_faults(tmp_path, seconds=1.5, profile=profile)
    assert summary["frames_processed"] > 10
    if profile == "haptic-only":
        assert (tmp_path / "run" / "haptics.jsonl").read_text().strip()


def test_show_without_a_display_says_so_and_runs_on(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    summary, _, _ = run_with_faults(tmp_path, seconds=1.0, show=True)
    assert any(n.startswith("--show:") for n in summary["notices"])
    assert summary["frames_processed"] > 5


def test_record_keeps_the_walk_beside_the_cues(tmp_path: Path) -> None:
    out = tmp_path / "out"
    args = ["run", "--fast", "--frames", "12", "--record", "--no-video", "--out", str(out), "-q"]
    assert main(args) == 0
    walk = Walk.open(out / "walk")
    assert len(walk) == 12 and walk.frame(0).depth.shape == (240, 320)
    assert not (out / "overlay.mp4").exists()


class FakeSerialPort:
    """What pyserial's Serial gives SerialSink: write(bytes); raises once 'unplugged'."""

    def __init__(self, clock: Clock, unplug_after_s: float | None = None) -> None:
        self.lines: list[tuple[float, str]] = []
        self.clock = clock
        self.t0 = clock.now()
        self.unplug_after_s = unplug_after_s

    def write(self, data: bytes) -> int:
        now = self.clock.now() - self.t0
        if self.unplug_after_s is not None and now >= self.unplug_after_s:
            raise OSError("[Errno 5] Input/output error: '/dev/ttyACM0'")
        self.lines.append((now, data.decode("ascii")))
        return len(data)


def test_a_haptic_profile_drives_a_live_device_pulse_by_pulse(tmp_path: Path) -> None:
    from feedback.haptics import SerialSink

    clock = SimClock()
    port = FakeSerialPort(clock)
    summary, cues, _ = run_with_faults(
        tmp_path, seconds=2.0, profile="haptic-only", haptics=SerialSink(port), clock=clock
    )
    recorded = (tmp_path / "run" / "haptics.jsonl").read_text().splitlines()
    assert cues and port.lines and len(port.lines) == len(recorded)
    assert all(line.startswith("M") and line.count(":") == 2 for _, line in port.lines)
    assert summary["faults"]["haptics_lost"] == 0
    assert not any("no live vibration" in n for n in summary["notices"])


def test_a_lost_haptic_device_is_announced_and_the_loop_goes_on(tmp_path: Path) -> None:
    from feedback.haptics import SerialSink

    clock = SimClock()
    port = FakeSerialPort(clock, unplug_after_s=0.0)  # the first pulse fails
    summary, cues, _ = run_with_faults(
        tmp_path, seconds=1.0, profile="default", haptics=SerialSink(port), clock=clock
    )
    assert summary["faults"]["haptics_lost"] == 0  # default profile: haptics off, device unused
    assert any("haptics off" in n for n in summary["notices"])
    clock = SimClock()
    port = FakeSerialPort(clock, unplug_after_s=0.0)
    summary, cues, _ = run_with_faults(
        tmp_path / "b", seconds=3.0, profile="haptic-only", haptics=SerialSink(port), clock=clock
    )
    assert summary["faults"]["haptics_lost"] == 1
    texts = [c["text"] for c in cues]
    # a vibration-only profile has nothing else: it says so by sound and speech instead
    assert texts.count("vibration lost, using sound") == 1
    assert "vibration back" not in texts  # no way to reopen this one
    assert summary["frames_processed"] >= 40  # the walk went on
    assert "vibration device lost" in (tmp_path / "b" / "run" / "events.jsonl").read_text()
    assert any("no live audio" in n for n in summary["notices"])  # the fallback tried the card


def test_a_lost_haptic_device_is_reopened_and_vibration_comes_back(tmp_path: Path) -> None:
    from feedback.haptics import SerialSink

    clock = SimClock()
    ports: list[FakeSerialPort] = []
    t0 = clock.now()

    def reopen() -> SerialSink:
        if clock.now() - t0 < 1.0:  # unplugged for about a second
            raise OSError("could not open port /dev/ttyACM0")
        ports.append(FakeSerialPort(clock))
        return SerialSink(ports[-1])

    first = FakeSerialPort(clock, unplug_after_s=0.0)
    sd = FakeSoundDevice(clock=clock)
    summary, cues, _ = run_with_faults(
        tmp_path,
        seconds=4.0,
        profile="haptic-only",
        sd=sd,
        haptics=SerialSink(first),
        haptics_reopen=reopen,
        clock=clock,
    )
    f = summary["faults"]
    assert f["haptics_lost"] == 1 and f["haptics_reopens"] == 1
    texts = [c["text"] for c in cues]
    lost, back = texts.index("vibration lost, using sound"), texts.index("vibration back")
    assert lost < back
    assert ports and ports[0].lines  # the new device got the pulses after it came back
    events = (tmp_path / "run" / "events.jsonl").read_text()
    assert "reopening the vibration device failed" in events and "could not open port" in events
    assert sd.streams  # while vibration was down, the sound card was opened for the fallback
    assert summary["frames_processed"] >= 55


def test_a_haptic_profile_without_a_device_says_so(tmp_path: Path) -> None:
    summary, _, _ = run_with_faults(tmp_path, seconds=1.0, profile="haptic-only")
    assert any("no live vibration" in n for n in summary["notices"])


def test_assist_run_names_a_bad_haptics_device(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["run", "--haptics", "usb3", "--out", str(tmp_path), "--frames", "2"]) == 2
    assert "--haptics usb3: expected serial:PORT" in capsys.readouterr().err


def test_every_frame_gets_a_depth_only_check_even_those_a_slow_model_skips(tmp_path: Path) -> None:
    summary, cues, _ = run_with_faults(tmp_path, seconds=2.5, model_s=0.15)  # ~6 of 15 fps
    checks = summary["depth_only"]["checks"]
    dropped = summary["dropped"]["capture_queue"]
    assert dropped >= 10  # frames the model had no time for...
    assert checks >= summary["frames_processed"] + 10  # ...had their depth checked all the same
    assert summary["stages_ms"]["depth_check"]["n"] == checks
    assert summary["stages_ms"]["depth_check"]["p50"] < 50  # at capture, not after the model
    assert not any(c["kind"] == "lost" for c in cues)  # slow is not lost
    # (that a drop-off is warned from depth alone is test_live_stages.py's)


def run_hung(
    tmp_path: Path, seconds: float, **faults: Any
) -> tuple[dict[str, Any], list[dict[str, Any]], dict[str, Any]]:
    """run_with_faults where a call hangs until `release` is set (always set at the end)."""
    release = faults.setdefault("release", threading.Event())
    try:
        return run_with_faults(tmp_path, seconds=seconds, **faults)
    finally:
        release.set()


def _lost_then_back(cues: list[dict[str, Any]], says: str, at: float = 1.0) -> float:
    """A `lost` cue naming `says` in time after the fault at `at` s (a camera within 500 ms,
    a hung model within 1.5 s), then `perception back`; returns how long after the fault it
    was back."""
    lost = _first(cues, "lost", at - 0.1)
    assert says in lost["text"] and lost["fault_s"] - at <= (1.5 if says == "vision" else 0.5)
    back = _first(cues, "info", lost["fault_s"])
    assert back["text"] == "perception back"
    return float(back["fault_s"] - at)


def test_a_camera_read_that_never_returns_is_abandoned_and_the_camera_reopened(
    tmp_path: Path,
) -> None:
    config = LiveConfig(read_stuck_s=0.5)  # 2 s in use
    summary, cues, shared = run_hung(tmp_path, 2.5, hang=1.0, config=config)
    assert _lost_then_back(cues, "camera") < 0.5 + 1.0  # abandoned after 0.5 s, reopened at once
    assert summary["faults"]["camera_stuck"] == 1 and shared["opens"] == 2  # a fresh camera
    assert summary["frames_processed"] >= 30  # of 37: the walk went on
    events = (tmp_path / "run" / "events.jsonl").read_text()
    assert "blocked for" in events and "abandoning it" in events


def test_a_model_call_that_never_returns_is_abandoned_and_the_model_reloaded(
    tmp_path: Path,
) -> None:
    config = LiveConfig(model_stuck_s=1.0)  # 3 s in use
    summary, cues, shared = run_hung(tmp_path, 2.5, model_hang=1.0, config=config)
    assert _lost_then_back(cues, "vision") < 1.0 + 1.5
    assert summary["faults"]["model_stuck"] == 1 and shared["loads"] == 2
    assert shared["warm_ups"] == 2  # each model warmed up before its first frame
    assert summary["frames_processed"] >= 30  # of 37: the walk went on
    assert "abandoning it, reloading" in (tmp_path / "run" / "events.jsonl").read_text()


def test_a_camera_open_that_never_returns_is_abandoned_too(tmp_path: Path) -> None:
    # unplugged at 1 s; the first reopen hangs; the next one works (20 s in use: SDKs open
    # slowly)
    config = LiveConfig(open_stuck_s=0.5)
    summary, cues, shared = run_hung(
        tmp_path, 2.5, disconnect=(1.0, 1.1), open_hang=1.0, config=config
    )
    assert _lost_then_back(cues, "camera") < 0.5 + 1.5
    assert summary["faults"]["camera_stuck"] == 1 and shared["opens"] == 3
    assert "open() blocked for" in (tmp_path / "run" / "events.jsonl").read_text()


def test_a_model_load_that_never_returns_is_abandoned_too(tmp_path: Path) -> None:
    # the model hangs at 1 s, and so does its first reload; the second one works
    config = LiveConfig(model_stuck_s=1.0, load_stuck_s=0.5)  # 20 s for a load in use
    summary, cues, shared = run_hung(tmp_path, 2.5, model_hang=1.0, load_hang=True, config=config)
    assert _lost_then_back(cues, "vision") < 2.0 + 1.5
    assert summary["faults"]["model_stuck"] == 2 and shared["loads"] == 3
    events = (tmp_path / "run" / "events.jsonl").read_text()
    assert "segment() blocked for" in events and "load blocked for" in events


def test_capture_stamps_stay_bounded_when_depth_checks_outrun_the_model() -> None:
    # a slow model plans 6 of 15 frames, the depth-only checks note all 15: the stamps kept for
    # glass-to-cue must not grow with the walk (they did, by the frames the model skipped)
    stamps = Stamps(threading.Lock())
    for k in range(2000):
        stamps.note(k, float(k))
        if k % 5 == 0:
            stamps.note(k, float(k))  # the full plan of a frame already checked
    assert len(stamps) == 512 and stamps.get(2000 - 512) is not None  # the latest 512 kept
    assert stamps.get(2000 - 513) is None
    assert stamps.get(1999) == 1999.0 and stamps.get(3) is None


def test_a_full_disk_stops_the_recording_never_the_guidance(tmp_path: Path) -> None:
    """Every file output on a full disk (/dev/full answers each write with ENOSPC): the cues
    still reach the sound card, a camera stall is still announced, the run lasts its length,
    and the failure is said once per output instead of a traceback."""
    out = tmp_path / "run"
    out.mkdir()
    for name in ("cues.jsonl", "events.jsonl", "audio.wav", "latency.json"):
        (out / name).symlink_to("/dev/full")
    clock = SimClock()
    shared: dict[str, Any] = {
        "walk": Walk.open(SAMPLE_WALK),
        "disconnect": (1.0, 1.6),
        "clock": clock,
    }
    fps = shared["walk"].meta.fps
    sd = FakeSoundDevice(clock=clock)
    opts = RunOptions(
        out=out,
        profile=load_feedback_profile("default"),
        frames=int(3.0 * fps),
        video=False,
        sd=sd,
        fps=fps,
        progress=False,
        clock=clock,
    )
    loop = LiveLoop(lambda: LiveFake(shared), lambda: TruthSegmenter(shared), opts)
    shared["t0"] = clock.now()
    res = run_until(loop, clock, 20.0)
    assert clock.stalls == 0
    kinds = [c.kind for c in res.cues]
    assert "direction" in kinds and "lost" in kinds  # the stall was announced
    assert res.summary["frames_processed"] >= 0.6 * 3.0 * fps  # the walk went on
    assert np.abs(sd.streams[-1].signal()).max(initial=0) > 0  # and was heard
    stopped = [n for n in res.notices if n.startswith("recording stopped")]
    for name in ("cues.jsonl", "events.jsonl", "audio.wav", "latency.json"):
        assert [n for n in stopped if name in n] == [f"recording stopped: {name}: disk full"]
    assert loop.counts["output_errors"] == 4


def test_slow_model_calls_on_a_busy_machine_raise_no_false_stop(tmp_path: Path) -> None:
    """Calls of 0.8 s now and then (as the default model gave on a busy 2-core machine) are
    not "vision stopped": the model's own limit is at least 1.0 s."""
    _, cues, _ = run_with_faults(tmp_path, seconds=3.0, spikes=(8, 0.8))
    assert [c["text"] for c in cues if c["kind"] == "lost"] == []
    assert "perception back" not in [c["text"] for c in cues]


def test_the_repeat_button_says_the_last_cue_again_at_once(tmp_path: Path) -> None:
    clock = SimClock()

    def presses() -> Any:
        clock.sleep(1.5)  # after the first cues (the terminal's thread is outside the clock)
        yield "\n"

    _, cues, _ = run_with_faults(tmp_path, seconds=2.5, repeat_input=presses(), clock=clock)
    again = [k for k, c in enumerate(cues) if c["interrupt"] and c["fault_s"] >= 1.5]
    assert again and again[0] > 0, cues
    first, said = cues[again[0]], cues[again[0] - 1]  # the cue before it in the log
    assert (first["kind"], first["text"]) == (said["kind"], said["text"])
    assert first["fault_s"] - 1.5 < 0.5  # served within a feedback tick or so
