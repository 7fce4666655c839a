import io
import json

from feedback.haptics import BeltSink, RecordingSink, SerialSink, motor_for, pulses_for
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
