import io
import json
import time
from typing import Any

import pytest

from devices.clock import Clock, SimClock
from feedback.haptics import (
    BeltSink,
    Pulse,
    RecordingSink,
    SerialSink,
    TimedSink,
    motor_for,
    open_haptics,
    pulses_for,
)
from feedback.scheduler import Cue


def cue(kind: str, bearing: float | None = 0.0, distance: float | None = 2.0) -> Cue:
    return Cue(1.0, 15, kind, bearing, distance, kind, 1)


def test_motor_nearest_the_bearing_clockwise_from_the_front() -> None:
    assert motor_for(0.0, 8) == 0 and motor_for(44.0, 8) == 1 and motor_for(90.0, 8) == 2
    assert motor_for(-45.0, 8) == 7 and motor_for(-170.0, 8) == 4


def test_each_cue_kind_has_its_pattern() -> None:
    assert [p.motor for p in pulses_for(cue("direction", 45.0), 8, 0.5)] == [1]
    curb = pulses_for(cue("curb", -45.0), 8, 0.5)
    assert len(curb) == 2 and {p.motor for p in curb} == {7} and curb[1].t_s > curb[0].t_s
    assert len(pulses_for(cue("dropoff"), 8, 0.5)) == 3
    stop = pulses_for(cue("stop", None), 8, 0.9)
    assert {p.motor for p in stop} == set(range(8)) and stop[0].duration_s == 0.6
    near, far = (
        pulses_for(cue("obstacle", 0.0, 0.5), 8, 1.0),
        pulses_for(cue("obstacle", 0.0, 3.0), 8, 1.0),
    )
    assert near[0].duration_s < far[0].duration_s  # closer = faster pulses


def test_sinks() -> None:
    rec = RecordingSink()
    stream = io.BytesIO()
    ser = SerialSink(stream)
    for p in pulses_for(cue("curb", 90.0), 4, 0.5):
        rec.send(p)
        ser.send(p)
    assert stream.getvalue().decode() == "M1:128:150\nM1:128:150\n"
    assert [json.loads(line)["motor"] for line in rec.to_jsonl().splitlines()] == [1, 1]

    class FakeBelt:
        def __init__(self) -> None:
            self.calls: list[tuple[float, int, int]] = []

        def vibrate_at_angle(self, angle: float, channel_index: int, intensity: int) -> None:
            self.calls.append((angle, channel_index, intensity))

    belt = FakeBelt()
    BeltSink(belt, 16).send(pulses_for(cue("direction", 90.0), 16, 0.7)[0])
    assert belt.calls == [(90.0, 1, 70)]


def test_profile_try_writes_haptics_for_a_haptic_profile(tmp_path, small_walk) -> None:  # type: ignore[no-untyped-def]
    from app.cli import main

    out = tmp_path / "h"
    assert (
        main(
            ["profile", "try", str(small_walk), "--profile", "haptic-only", "--out", str(out), "-q"]
        )
        == 0
    )
    assert (out / "haptics.jsonl").exists()
    cues = (out / "cues.jsonl").read_text().splitlines()
    pulses = (out / "haptics.jsonl").read_text().splitlines()
    assert (len(pulses) > 0) == (len(cues) > 0)


class StampedSink:
    """Records when (on `clock`) each pulse reaches the device."""

    def __init__(self, clock: Clock, fail_after: int | None = None) -> None:
        self.clock = clock
        self.got: list[tuple[float, Pulse]] = []
        self.fail_after = fail_after

    def send(self, pulse: Pulse) -> None:
        if self.fail_after is not None and len(self.got) >= self.fail_after:
            raise OSError("device reports readiness to read but returned no data")
        self.got.append((self.clock.now(), pulse))


def timed(clock: SimClock, dev: Any, **kw: Any) -> TimedSink:
    """A TimedSink on `clock`, its session time counted from now."""
    t0 = clock.now()
    return TimedSink(dev, lambda: clock.now() - t0, clock=clock, **kw)


def test_timed_sink_sends_each_pulse_at_its_time_in_order() -> None:
    clock = SimClock()
    t0 = clock.now()
    dev = StampedSink(clock)
    with clock.member():
        sink = timed(clock, dev)
        cue = Cue(0.1, 0, "dropoff", 0.0, 2.0, "drop-off ahead", 1)  # three pulses, 0.14 s apart
        for p in reversed(pulses_for(cue, 8, 0.8)):  # out of order on purpose
            sink.send(p)
        clock.sleep(0.6)
        sink.close()
    assert [p.t_s for _, p in dev.got] == sorted(p.t_s for p in pulses_for(cue, 8, 0.8))
    for sent_at, p in dev.got:
        assert sent_at - t0 == pytest.approx(p.t_s, abs=0.002)  # at its time, never early
    assert sink.healthy() and sink.sent == 3 and clock.stalls == 0


def test_timed_sink_marks_a_failing_device_and_drops_the_rest() -> None:
    clock = SimClock()
    dev = StampedSink(clock, fail_after=1)
    with clock.member():
        sink = timed(clock, dev)
        for k in range(3):
            sink.send(Pulse(0.01 * k, 0, 1.0, 0.1))
        clock.sleep(0.2)
        sink.close()
    assert not sink.healthy() and "returned no data" in (sink.error or "")
    assert len(dev.got) == 1 and clock.stalls == 0


def test_timed_sink_reopens_a_lost_device_with_backoff_and_goes_on() -> None:
    clock = SimClock()
    t0 = clock.now()
    first = StampedSink(clock, fail_after=1)
    opened: list[StampedSink] = []
    tries: list[float] = []

    def reopen() -> StampedSink:
        tries.append(clock.now() - t0)
        if len(tries) < 3:  # still unplugged twice
            raise OSError("could not open port /dev/ttyACM0: No such file or directory")
        opened.append(StampedSink(clock))
        return opened[-1]

    with clock.member():
        sink = timed(clock, first, reopen=reopen, backoff_s=(0.05, 0.1))
        sink.send(Pulse(0.0, 0, 1.0, 0.1))
        sink.send(Pulse(0.01, 1, 1.0, 0.1))  # fails: the device is gone
        sink.send(Pulse(0.03, 2, 1.0, 0.1))  # due while down: dropped
        for _ in range(200):
            if sink.healthy() and opened:
                break
            clock.sleep(0.01)
        assert sink.healthy() and sink.lost == 1 and sink.reopened == 1
        assert len(tries) == 3 and "No such file" in sink.reopen_errors[0]
        # the backoff's waits exactly, the last one repeating
        assert tries[1] - tries[0] == pytest.approx(0.1, abs=1e-6)
        assert tries[2] - tries[1] == pytest.approx(0.1, abs=1e-6)
        sink.send(Pulse(clock.now() - t0 + 0.01, 3, 1.0, 0.1))
        sink.close()
    assert [p.motor for _, p in first.got] == [0]
    assert [p.motor for _, p in opened[0].got] == [3]  # nothing stale replayed
    assert clock.stalls == 0


def test_timed_sink_closes_the_device_it_drove() -> None:
    port = io.BytesIO()
    own = SerialSink(port)
    own._own = True  # as if SerialSink had opened it itself
    TimedSink(own, time.perf_counter).close()
    assert port.closed
    given = io.BytesIO()
    TimedSink(SerialSink(given), time.perf_counter).close()
    assert not given.closed  # a stream the caller gave stays the caller's


def test_open_haptics_names_what_it_expected() -> None:
    with pytest.raises(RuntimeError, match="expected serial:PORT"):
        open_haptics("usb")
    with pytest.raises(RuntimeError, match="baud rate must be a number"):
        open_haptics("serial:/dev/ttyACM0@fast")


def test_closing_finishes_the_last_pattern_but_not_later_ones() -> None:
    clock = SimClock()
    t0 = clock.now()
    dev = StampedSink(clock)
    with clock.member():
        sink = timed(clock, dev)
        sink.send(Pulse(0.3, 1, 1.0, 0.1))  # due within the drain
        sink.send(Pulse(5.0, 2, 1.0, 0.1))  # long after: dropped
        sink.close(drain_s=0.5)
    assert [p.motor for _, p in dev.got] == [1]
    assert dev.got[0][0] - t0 == pytest.approx(0.3, abs=0.002)
    assert clock.now() - t0 == pytest.approx(0.3, abs=0.002)  # closed once the last was sent
    assert clock.stalls == 0
