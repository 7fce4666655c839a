"""Live audio output (against a faithful fake sounddevice), the WAV stream and speech off-thread."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from feedback.audio import RATE, WavStream, read_wav, tone
from feedback.output import LiveOutput, Tee, open_live_output
from feedback.profile import load_feedback_profile
from feedback.render import CueRenderer, SpeechThread
from feedback.scheduler import Cue
from tests.fakes.fake_sounddevice import FakeSoundDevice


def _wait(cond, timeout_s: float = 3.0) -> bool:  # type: ignore[no-untyped-def]
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.01)
    return False


def test_wav_stream_matches_the_timeline_and_forgets_finished_sounds(tmp_path: Path) -> None:
    path = tmp_path / "a.wav"
    beep = np.stack([tone(440.0, 0.1)] * 2, axis=1)
    with WavStream(str(path), volume_db=0.0) as w:
        w.add(0.5, beep)
        w.advance(0.55)  # half of it written, the sound kept for the rest
        assert len(w._events) == 1
        w.advance(1.0)
        assert w._events == []
        w.add(0.2, beep)  # already written: it starts at the head, late but not lost
        assert w.late == 1
    data, rate = read_wav(str(path))
    assert rate == RATE and data.shape[1] == 2
    on = np.flatnonzero(np.abs(data[:, 0]) > 1e-3)
    assert abs(on[0] / RATE - 0.5) < 0.01
    assert abs(len(data) / RATE - 1.1) < 0.01  # the late sound ran from 1.0 s to 1.1 s
    assert np.abs(data[int(1.02 * RATE) : int(1.08 * RATE)]).max() > 0.5


def test_no_output_device_falls_back_to_wav_with_one_line_notice() -> None:
    out, notice = open_live_output(sd=FakeSoundDevice(outputs=0))
    assert out is None and notice is not None and "\n" not in notice
    assert "no audio output device" in notice and "WAV" in notice
    out, notice = open_live_output(sd=FakeSoundDevice(refuse=True))
    assert out is None and notice is not None and "refused" in notice


def test_this_machine_has_no_sound_card_and_says_so() -> None:
    try:
        import sounddevice  # noqa: F401
    except (ImportError, OSError) as exc:  # OSError: PortAudio itself is missing
        pytest.skip(f"sounddevice cannot load here ({exc})")
    out, notice = open_live_output()  # the real sounddevice and PortAudio, no device here
    if out is not None:
        out.close()
        pytest.skip("this machine has an audio output device")
    assert notice is not None and notice.startswith("no live audio:")


def test_live_output_plays_queued_sounds_in_the_callback() -> None:
    sd = FakeSoundDevice()
    out, notice = open_live_output(volume_db=0.0, sd=sd)
    assert out is not None and notice is None
    stream = sd.streams[0]
    beep = np.stack([tone(880.0, 0.05)] * 2, axis=1)
    out.play(beep)
    assert _wait(lambda: len(stream.played) * stream.blocksize > len(beep) + 2 * stream.blocksize)
    out.close()
    sig = stream.signal()
    assert np.abs(sig).max() > 0.5
    assert np.count_nonzero(np.abs(sig[:, 0]) > 1e-3) > 0.8 * len(beep) * 0.9
    assert out.healthy() is False  # closed


@pytest.mark.parametrize("finish", [True, False])
def test_a_lost_device_is_noticed(finish: bool) -> None:
    sd = FakeSoundDevice()
    out, _ = open_live_output(sd=sd)
    assert out is not None and out.healthy()
    sd.streams[0].unplug(finish=finish)  # finished by itself, or callbacks just stopped
    assert _wait(lambda: not out.healthy(), timeout_s=2.0)
    assert out.error is not None
    out.close()
    out.open()  # the recovery path: a fresh stream on the same device
    assert out.healthy() and len(sd.streams) == 2
    out.close()


def test_tee_sends_to_the_wav_and_the_device(tmp_path: Path) -> None:
    sd = FakeSoundDevice()
    live = LiveOutput(volume_db=0.0, sd=sd)
    live.open()
    wav = WavStream(str(tmp_path / "t.wav"), volume_db=0.0)
    start = time.monotonic()
    tee = Tee(wav, live, now_s=lambda: time.monotonic() - start)
    tee.add_mono(0.0, tone(660.0, 0.05), 30.0)
    assert _wait(lambda: np.abs(sd.streams[0].signal()).max(initial=0) > 0.1)
    live.close()
    wav.close(0.2)
    data, _ = read_wav(str(tmp_path / "t.wav"))
    assert np.abs(data[:, 1]).sum() > np.abs(data[:, 0]).sum()  # 30 degrees right: louder right


def test_speech_thread_reports_each_cue_once_when_its_first_sound_is_out(tmp_path: Path) -> None:
    pytest.importorskip("pyttsx3")
    p = load_feedback_profile("beginner")
    wav = WavStream(str(tmp_path / "s.wav"))
    out: list[Cue] = []
    r = CueRenderer(p, wav, on_output=out.append)
    speech = SpeechThread(r)
    curb = Cue(0.0, 0, "curb", 10.0, 2.5, "curb, 2 metres", 1)
    direction = Cue(0.5, 5, "direction", 0.0, 6.0, "straight ahead", 2)
    r.cue(curb, 0.0)
    assert out == [curb]  # the earcon went out at once; speech follows on the thread
    r.cue(direction, 0.5)
    assert _wait(lambda: len(out) == 2)
    assert out[1] is direction  # speech-only: out once its speech was mixed
    speech.close()
    wav.close()
    assert not speech.errors and not wav.notices


def test_cached_speech_is_mixed_at_once_and_never_overtakes_queued_speech(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import threading
    from collections import OrderedDict

    import feedback.audio as audio

    p = load_feedback_profile("beginner")
    rate, voice = round(p.speech_rate_wpm), p.voice
    monkeypatch.setattr(audio, "_SPEECH", OrderedDict())
    audio._SPEECH[("straight ahead", rate, voice)] = tone(300.0, 0.2)
    release = threading.Event()
    made: list[str] = []

    def slow(text: str, rate_wpm: int, voice: str) -> np.ndarray:  # a phrase not made yet
        release.wait(3.0)
        made.append(text)
        return tone(400.0, 0.2)

    monkeypatch.setattr(audio, "_synthesise", slow)
    wav = WavStream(str(tmp_path / "s.wav"))
    out: list[Cue] = []
    r = CueRenderer(p, wav, on_output=out.append)
    speech = SpeechThread(r)
    ahead = Cue(0.0, 0, "direction", 0.0, 6.0, "straight ahead", 1)
    r.cue(ahead, 0.0)
    assert out == [ahead]  # cached: out before r.cue returned, no hand-off to the thread
    left = Cue(0.5, 5, "direction", -30.0, 6.0, "at 11 o'clock", 2)
    again = Cue(0.9, 9, "direction", 0.0, 6.0, "straight ahead", 3)
    r.cue(left, 0.5)  # to be synthesised: on the thread
    r.cue(again, 0.9)  # cached, but speech is still being made before it: it waits its turn
    assert out == [ahead]
    release.set()
    assert _wait(lambda: len(out) == 3)
    assert out == [ahead, left, again] and made == ["at 11 o'clock"]
    speech.close()
    wav.close()
    assert not speech.errors


def test_profile_try_play_plays_the_mix_or_says_why_not(tmp_path: Path) -> None:
    from app.profile_try import play_wav
    from feedback.audio import write_wav

    path = tmp_path / "m.wav"
    write_wav(str(path), np.stack([tone(500.0, 0.1)] * 2, axis=1) * 0.5, RATE)
    sd = FakeSoundDevice()
    assert play_wav(path, sd=sd) is None
    assert np.abs(sd.streams[0].signal()).max() > 0.4
    why = play_wav(path, sd=FakeSoundDevice(outputs=0))
    assert why is not None and str(path) in why and "no audio output device" in why
