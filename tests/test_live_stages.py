"""The live loop's stages one by one, on a ManualClock: each rule driven by time, no waiting.

The whole loop, with its threads on the wall clock, is tested in test_live.py; here each stage
runs in the test's own thread (capture, segment and guidance bodies are plain calls), and every
wait the stage asks for passes at once and is recorded.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from app.cli import SAMPLE_WALK
from app.live import Job, LiveConfig, ManualClock, RunOptions
from app.live.capture import Capture
from app.live.context import StageContext
from app.live.guidance import RGB_ONLY_NOTICE, Guidance, watch_tick
from app.live.health import Channels
from app.live.model import Segment
from app.live.queues import DropQueue
from app.live.report import Report
from app.live.supervisor import Supervisor
from app.live.watchdog import Watchdog
from devices.camera import Camera, CameraError, EndOfStream
from devices.frame import Frame, FrameError
from devices.walk import Walk
from feedback.profile import load_feedback_profile
from feedback.scheduler import Cue
from tests.fakes.live import truth_seg

WALK = Walk.open(SAMPLE_WALK)


class StoppingClock(ManualClock):
    """A ManualClock that stops the run (sets `stop`) at its n-th wait, if n is given."""

    def __init__(self, stop: threading.Event, after: int | None) -> None:
        super().__init__()
        self.stop, self.after = stop, after

    def wait(self, event: threading.Event, seconds: float) -> bool:
        if self.after is not None and len(self.waits) + 1 >= self.after:
            self.stop.set()
        return super().wait(event, seconds)


class KeptReport(Report):
    """A Report that also keeps each event as "level source: message"."""

    def __init__(self, clock: ManualClock) -> None:
        super().__init__(clock)
        self.kept: list[str] = []

    def event(self, level: str, source: str, message: str) -> None:
        self.kept.append(f"{level} {source}: {message}")
        super().event(level, source, message)


class Rig:
    """The shared parts every stage is given, on a manual clock."""

    def __init__(self, stop_after_waits: int | None = None, **config: Any) -> None:
        self.stop = threading.Event()
        self.clock = StoppingClock(self.stop, stop_after_waits)
        self.config = LiveConfig(**config)
        self.report = KeptReport(self.clock)
        self.events = self.report.kept
        self.watch = Watchdog(self.config.watchdog)
        self.sup = Supervisor(self.config, self.clock, self.report, self.stop)

    def ctx(self) -> StageContext:
        return StageContext(
            self.config, self.clock, self.report, self.watch, self.sup, self.stop, fast=False
        )


def drain(q: DropQueue[Job]) -> list[Job]:
    out = []
    while (job := q.get(0.0)) is not None:
        out.append(job)
    return out


# -- supervisor: calls that never return ------------------------------------------------------


def _stage(rig: Rig, stage: str = "camera", hold: threading.Event | None = None) -> list[int]:
    """A stage whose threads record their generation (and, with `hold`, stay blocked)."""
    started: list[int] = []

    def body(gen: int) -> None:
        started.append(gen)
        if hold is not None:
            hold.wait(10.0)

    rig.sup.add(stage, body, stage, "reopening")
    return started


def test_a_read_blocked_for_read_stuck_s_is_abandoned_and_the_stage_restarted() -> None:
    rig = Rig()
    started = _stage(rig)
    with rig.sup.watched("camera", 0, "read()", "cam0"):
        rig.clock.advance(1.9)
        assert rig.sup.unstick("camera", rig.clock.now()) is None  # not yet
        rig.clock.advance(0.2)
        gave_up = rig.sup.unstick("camera", rig.clock.now())
    assert gave_up is not None and gave_up.call.device == "cam0"
    assert gave_up.why == "read() blocked for 2.1 s"
    assert not rig.sup.current("camera", 0) and rig.sup.current("camera", 1)
    rig.sup.join(1.0)
    assert started == [1] and rig.report.counts["camera_stuck"] == 1
    assert rig.events == ["error camera: read() blocked for 2.1 s; abandoning it, reopening"]


@pytest.mark.parametrize(
    ("call", "limit_s"), [("open()", 20.0), ("load", 20.0), ("segment()", 3.0)]
)
def test_each_call_has_its_own_limit(call: str, limit_s: float) -> None:
    rig = Rig()
    _stage(rig, "model")
    with rig.sup.watched("model", 0, call):
        rig.clock.advance(limit_s - 0.05)
        assert rig.sup.unstick("model", rig.clock.now()) is None
        rig.clock.advance(0.1)
        assert rig.sup.unstick("model", rig.clock.now()) is not None
    rig.sup.join(1.0)


def test_a_slow_model_is_given_ten_times_its_median_before_it_counts_as_stuck() -> None:
    rig = Rig()
    _stage(rig, "model")
    recent = [0.5] * 9  # a model of 0.5 s a call: stuck only after 5 s, not 3
    with rig.sup.watched("model", 0, "segment()"):
        rig.clock.advance(4.9)
        assert rig.sup.unstick("model", rig.clock.now(), recent) is None
        rig.clock.advance(0.2)
        assert rig.sup.unstick("model", rig.clock.now(), recent) is not None
    rig.sup.join(1.0)


def test_at_most_max_abandoned_calls_stay_blocked_then_recovery_waits_for_one() -> None:
    rig = Rig(read_stuck_s=0.2)
    hold = threading.Event()
    _stage(rig, hold=hold)
    rig.sup.start("camera")  # generation 0, blocked in its read
    try:
        for gen in range(3):
            with rig.sup.watched("camera", gen, "read()"):
                rig.clock.advance(0.3)
                assert rig.sup.unstick("camera", rig.clock.now()) is not None
        with rig.sup.watched("camera", 3, "read()"):
            rig.clock.advance(0.3)
            assert rig.sup.unstick("camera", rig.clock.now()) is None  # held: 3 still blocked
            assert rig.report.counts["camera_stuck"] == 3
            assert any("no more recovery attempts" in e for e in rig.events)
            # the device answers: the blocked calls return, and the held call is timed afresh
            hold.set()
            for th in rig.sup.threads["camera"]:
                th.join(1.0)
            rig.clock.advance(0.1)
            assert rig.sup.unstick("camera", rig.clock.now()) is None  # resumed, timed from now
            rig.clock.advance(0.15)
            assert rig.sup.unstick("camera", rig.clock.now()) is None
            rig.clock.advance(0.1)
            assert rig.sup.unstick("camera", rig.clock.now()) is not None
    finally:
        hold.set()
    rig.sup.join(1.0)


# -- capture ------------------------------------------------------------------------------------


class ScriptedCamera(Camera):
    """Opens fail `fail_opens` times (over all objects); reads follow `script`: "ok" a frame of
    the sample walk, "corrupt" a FrameError, "lost" a disconnect, "inf" a frame with infinite
    depth, then the end of the stream."""

    name = "scripted"

    def __init__(self, shared: dict[str, Any]) -> None:
        self.s = shared

    def open(self) -> None:
        self.s["opens"] = self.s.get("opens", 0) + 1
        if self.s["opens"] <= self.s.get("fail_opens", 0):
            raise CameraError("no device")

    def read(self) -> Frame:
        script: list[str] = self.s["script"]
        if not script:
            raise EndOfStream()
        what = script.pop(0)
        k = self.s["k"] = self.s.get("k", -1) + 1
        if what == "corrupt":
            raise FrameError("truncated frame buffer")
        if what == "lost":
            if self.s.get("stays_lost"):
                self.s["fail_opens"] = 10**6
            raise CameraError("device disconnected")
        f = WALK.frame(k % len(WALK))
        f.index = k
        if what == "inf":
            f.depth = np.full_like(f.depth, np.inf)
        return f

    def close(self) -> None:
        self.s["closes"] = self.s.get("closes", 0) + 1


def _capture(rig: Rig, shared: dict[str, Any]) -> tuple[Capture, DropQueue[Job]]:
    out: DropQueue[Job] = DropQueue(100)
    cap = Capture(
        lambda: ScriptedCamera(shared),
        rig.ctx(),
        out=out,
        depth_out=DropQueue(1),
        wake=DropQueue(1),
    )
    rig.sup.add("camera", cap.run, "capture", "reopening")
    return cap, out


def test_capture_reopens_a_camera_with_the_backoff_and_says_how_many_attempts() -> None:
    rig = Rig()
    shared: dict[str, Any] = {"fail_opens": 2, "script": ["ok", "ok"]}
    cap, out = _capture(rig, shared)
    cap.run(0)
    assert rig.clock.waits == [0.2, 0.5]  # the backoff table's first two waits
    assert "info camera: reopened after 2 attempt(s)" in rig.events
    jobs = drain(out)
    assert [j.frame.index if j.frame else None for j in jobs] == [0, 1, None]  # then the end
    assert rig.report.counts["camera_reopens"] == 1 and rig.watch.camera_down is None


def test_capture_skips_corrupt_frames_and_reopens_after_a_disconnect() -> None:
    rig = Rig()
    shared: dict[str, Any] = {"script": ["ok", "corrupt", "inf", "ok", "lost", "ok"]}
    cap, out = _capture(rig, shared)
    cap.run(0)
    counts = rig.report.counts
    assert counts["corrupt_frames"] == 2 and counts["camera_errors"] == 1
    assert shared["opens"] == 2 and shared["closes"] == 2  # the lost one, then the last
    assert rig.clock.waits == [0.2]
    assert any("infinite depth values" in e for e in rig.events)
    assert [j.frame.index for j in drain(out) if j.frame] == [0, 3, 5]
    assert rig.watch.last_frame is not None


def test_a_frame_is_stamped_when_its_image_arrived_as_its_backend_says() -> None:
    from app.live.capture import _backend_s

    f = WALK.frame(0)
    assert _backend_s(f) == 0.0  # a backend that says nothing: delivered as it arrived
    f.meta.update(stereo_ms=20.0)
    assert _backend_s(f) == pytest.approx(0.020)  # the matching came after the image
    f.meta.update(since_image_ms=95.0)
    assert _backend_s(f) == pytest.approx(0.095)  # and a late read's wait before it
    f.meta.update(since_image_ms=float("nan"))
    assert _backend_s(f) == pytest.approx(0.020)  # nonsense is not believed


def test_a_disconnect_marks_the_camera_down_for_the_watchdog() -> None:
    rig = Rig(stop_after_waits=1)  # the walk ends at the first backoff wait
    shared: dict[str, Any] = {"script": ["lost"], "stays_lost": True}
    cap, _ = _capture(rig, shared)
    cap.run(0)
    assert "error camera: read failed (device disconnected); reopening" in rig.events
    assert str(rig.watch.camera_down).startswith("CameraError")  # then "no device" on reopen
    assert rig.watch.why(rig.clock.now(), model_busy=False) == "camera lost, stop and wait"


# -- segment ------------------------------------------------------------------------------------


class ScriptedModel:
    """Each call takes 0.05 s of the manual clock; calls whose number is in `fail` raise."""

    def __init__(self, rig: Rig, shared: dict[str, Any]) -> None:
        self.rig, self.s = rig, shared
        shared["loads"] = shared.get("loads", 0) + 1

    def segment(self, frame: Frame) -> Any:
        self.rig.clock.advance(0.05)
        n = self.s["calls"] = self.s.get("calls", 0) + 1
        if n in self.s["fail"]:
            raise RuntimeError("CUDA error: an illegal memory access")
        return truth_seg(frame)


class PacedQueue(DropQueue[Job]):
    """Jobs that arrive one camera frame apart on the manual clock."""

    def __init__(self, clock: ManualClock) -> None:
        super().__init__(100)
        self.clock = clock

    def get(self, timeout_s: float) -> Job | None:
        self.clock.advance(1.0 / WALK.meta.fps)
        return super().get(timeout_s)


def test_model_errors_are_logged_and_five_in_a_row_reload_the_model() -> None:
    rig = Rig()
    shared: dict[str, Any] = {"fail": set(range(3, 8))}  # calls 3-7 fail
    inp = PacedQueue(rig.clock)
    out: DropQueue[Job] = DropQueue(100)
    seg = Segment(lambda: ScriptedModel(rig, shared), rig.ctx(), inp=inp, out=out)
    rig.sup.add("model", seg.run, "segment", "reloading")
    seg.segmenter = ScriptedModel(rig, shared)
    for k in range(16):
        inp.put(Job(WALK.frame(k), cap=rig.clock.now()))
    inp.put(Job(None))
    seg.run(0)
    jobs = drain(out)
    assert len(jobs) == 17 and jobs[-1].frame is None
    failed = [j for j in jobs if j.error]
    assert rig.report.counts["model_errors"] == 5 and rig.report.counts["model_reloads"] == 1
    assert shared["loads"] == 2 and "info model: reloaded" in rig.events
    assert all("CUDA error" in str(j.error) for j in failed[:5])
    # while it reloaded (after its backoff), frames went on without masks, said as such
    assert any(j.error and j.error.startswith("model unavailable") for j in jobs)
    assert jobs[-2].seg is not None and rig.watch.model_down is None  # back by the end
    assert len([e for e in rig.events if "illegal memory access" in e]) == 3  # the first 3


# -- guidance -----------------------------------------------------------------------------------


def _guidance(tmp_path: Path, rig: Rig, profile: str = "quiet") -> tuple[Guidance, Channels]:
    opts = RunOptions(
        out=tmp_path,
        profile=load_feedback_profile(profile),
        video=False,
        live_audio=False,
        progress=False,
        config=rig.config,
        clock=rig.clock,
    )
    channels = Channels(opts, rig.report, lambda: rig.clock.now() - rig.report.t_start)
    g = Guidance(opts, rig.report, channels, DropQueue(1), (tmp_path / "cues.jsonl").open("w"))
    return g, channels


def _walk_through(
    rig: Rig, g: Guidance, seconds: float, change: Any = None, tick: bool = True
) -> list[Cue]:
    """Frames of the sample walk at its rate, each planned at once (as a fast model does),
    `change(t, frame, job)` altering some; the watchdog's tick after each."""
    dt = 1.0 / WALK.meta.fps
    for k in range(int(seconds * WALK.meta.fps)):
        f = WALK.frame(k % len(WALK))
        f.index = k
        now = rig.clock.now()
        job = Job(f, t_s=now - rig.report.t_start, cap=now, seg0=now, seg1=now)
        job.seg = truth_seg(f)
        if change is not None:
            change(job.t_s, f, job)
        rig.watch.last_frame = now
        if job.seg is not None:
            rig.watch.last_seg = now
        new = g.frame(job, now, rig.watch)
        if tick:
            watch_tick(g, rig.watch, rig.sup, rig.clock.now(), rig.report.t_start, bool(new))
        rig.clock.advance(dt)
    return g.cues


def test_missing_depth_is_said_as_no_depth_within_the_stall_limit_then_back(
    tmp_path: Path,
) -> None:
    rig = Rig()
    _stage(rig, "model")

    def no_depth(t: float, f: Frame, job: Job) -> None:
        if 1.0 <= t < 1.8:
            f.depth = np.full_like(f.depth, np.nan)

    g, channels = _guidance(tmp_path, rig)
    cues = _walk_through(rig, g, 3.0, no_depth)
    channels.close(g.t_session)
    lost = next(c for c in cues if c.kind == "lost")
    assert lost.text == "no depth, stop and wait" and 1.0 <= lost.t_s <= 1.0 + 0.5
    back = next(c for c in cues if c.kind == "info" and c.t_s > lost.t_s)
    assert back.text == "perception back" and back.t_s >= 1.8
    assert rig.report.counts["no_depth_frames"] >= 10


def test_frames_the_model_failed_on_are_said_as_vision_stopped(tmp_path: Path) -> None:
    rig = Rig()
    _stage(rig, "model")

    def model_error(t: float, f: Frame, job: Job) -> None:
        if 1.0 <= t < 1.8:
            job.seg, job.error = None, "RuntimeError: CUDA error"

    g, channels = _guidance(tmp_path, rig)
    cues = _walk_through(rig, g, 2.5, model_error)
    channels.close(g.t_session)
    lost = next(c for c in cues if c.kind == "lost")
    assert lost.text.startswith("vision stopped") and lost.t_s - 1.0 <= 0.5
    assert any(c.text == "perception back" and c.t_s >= 1.8 for c in cues)


def test_an_rgb_only_camera_is_guided_from_the_ground_plane(tmp_path: Path) -> None:
    rig = Rig()
    _stage(rig, "model")

    def rgb_only(t: float, f: Frame, job: Job) -> None:
        f.depth = np.full_like(f.depth, np.nan)
        f.meta.update(degraded="rgb-only", mount={"height_m": 1.55, "pitch_deg": 12.0})

    g, channels = _guidance(tmp_path, rig, "default")
    cues = _walk_through(rig, g, 4.0, rgb_only)
    channels.close(g.t_session)
    assert rig.report.counts["rgb_only_frames"] > 0 and rig.report.counts["no_depth_frames"] == 0
    assert not any("no depth" in c.text for c in cues)  # no stop on every frame
    assert {"direction", "curb"} & {c.kind for c in cues}, [c.text for c in cues]
    assert rig.report.notices.count(RGB_ONLY_NOTICE) == 1  # said once


def test_frames_the_model_skips_get_a_depth_only_check_against_the_last_plane(
    tmp_path: Path,
) -> None:
    rig = Rig()
    g, channels = _guidance(tmp_path, rig, "default")
    dt = 1.0 / WALK.meta.fps
    for k in range(len(WALK)):  # the model plans one frame in three; every frame is checked
        f = WALK.frame(k)
        now = rig.clock.now()
        job = Job(f, t_s=now - rig.report.t_start, cap=now, seg0=now, seg1=now)
        if k % 3 == 0:
            job.seg = truth_seg(f)
            g.frame(job, now, rig.watch)
        else:
            g.depth_check(job, now)
        rig.clock.advance(dt)
    channels.close(g.t_session)
    counts = rig.report.counts
    assert counts["processed"] == 35 and counts["depth_checks"] == 70
    # the sample walk's curb down to the road, warned from depth alone
    assert counts["depth_cues"] >= 1 and "dropoff" in [c.kind for c in g.cues]
    assert len(rig.report.stages.ms["depth_check"]) == 70
    # the depth-only check's cues are timed apart from those of the model's scene
    by_path = rig.report.glass_to_cue_by_path
    assert len(by_path["depth_check"]) >= 1 and len(by_path["model"]) >= 1


def test_a_stale_ground_plane_is_not_used_for_depth_checks(tmp_path: Path) -> None:
    rig = Rig()
    g, channels = _guidance(tmp_path, rig, "default")
    f0 = WALK.frame(0)
    now = rig.clock.now()
    g.frame(Job(f0, cap=now, seg0=now, seg1=now, seg=truth_seg(f0)), now, rig.watch)
    rig.clock.advance(1.1)  # more than depth_plane_max_age_s later
    g.depth_check(Job(WALK.frame(1), cap=rig.clock.now()), rig.clock.now())
    channels.close(g.t_session)
    assert rig.report.counts["depth_checks"] == 0


def test_the_repeat_button_says_the_last_cue_again_interrupting(tmp_path: Path) -> None:
    rig = Rig()
    g, channels = _guidance(tmp_path, rig, "default")
    cues = _walk_through(rig, g, 1.0, tick=False)
    said = cues[-1]
    g.repeat()
    channels.close(g.t_session)
    again = g.cues[-1]
    assert (again.kind, again.text, again.interrupt) == (said.kind, said.text, True)
    assert rig.report.counts["repeats"] == 1
