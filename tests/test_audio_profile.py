import json
from pathlib import Path

import numpy as np
import pytest

from app.cli import main
from feedback.audio import (
    RATE,
    Mixer,
    earcon,
    read_wav,
    spatialise,
    speech,
    tone,
    write_wav,
)


def test_spatialisation_puts_right_sounds_right() -> None:
    mono = tone(500.0, 0.2)
    st = spatialise(mono, 60.0)
    left, right = np.abs(st[:, 0]).sum(), np.abs(st[:, 1]).sum()
    assert right > 1.8 * left  # ILD: the near (right) ear is louder
    lag = int(np.argmax(np.abs(st[:, 0]) > 1e-3)) - int(np.argmax(np.abs(st[:, 1]) > 1e-3))
    assert 18 <= lag <= 30  # ITD: about 0.5 ms at 60 degrees
    centre = spatialise(mono, 0.0)
    assert np.allclose(centre[:, 0], centre[:, 1])


def test_an_engine_that_writes_no_sound_is_speech_unavailable_not_a_crash(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """espeak-ng once wrote an empty WAV on a loaded machine and `assist run` died in np.interp;
    an empty result is tried again, then said as speech being unavailable."""
    import feedback.audio as audio
    from devices.native import ESPEAK_NG, ensure

    if ensure(ESPEAK_NG) == "missing":
        pytest.skip(f"no espeak-ng library here ({ESPEAK_NG.hint()})")
    pytest.importorskip("pyttsx3", reason="the audio extra is not installed")
    calls = []

    def empty(path: str) -> tuple[np.ndarray, int]:
        calls.append(path)
        return np.zeros(0, np.float32), 22050

    monkeypatch.setattr(audio, "read_wav", empty)
    with pytest.raises(audio.SpeechUnavailable, match="gave no sound"):
        audio.speech("an empty engine, once", 170, "en")
    assert len(calls) == 2  # tried again first
    m = Mixer()
    assert m.add_speech(0.0, "an empty engine, twice", 170, "en") == 0.0  # the mix goes on
    assert any("gave no sound" in n for n in m.notices)


def test_earcons_differ_and_the_mix_never_clips() -> None:
    up, down, drop = earcon("curb", 1.0), earcon("curb", -1.0), earcon("dropoff")
    assert not np.allclose(up, down) and len(drop) == int(0.35 * RATE)
    m = Mixer(volume_db=0.0)
    for _ in range(20):
        m.add_mono(0.1, tone(440.0, 0.3), 0.0)
    mix = m.render(1.0)
    assert mix.shape[1] == 2 and np.abs(mix).max() <= 0.99 + 1e-6


def test_speech_is_synthesised_to_samples(tmp_path: Path) -> None:
    """Speech with no Debian package: the espeakng-loader wheel's library and voices serve
    where the system has no libespeak-ng. Skips only when neither is there."""
    from devices.native import ESPEAK_NG, ensure

    source = ensure(ESPEAK_NG)
    if source == "missing":
        pytest.skip(f"no espeak-ng library here ({ESPEAK_NG.hint()})")
    s = speech("curb ahead, step down", 170, "en")  # must not raise SpeechUnavailable
    duration_s = len(s) / RATE
    assert 0.6 < duration_s < 4.0, duration_s  # speech-length, not a click or a hang
    rms = float(np.sqrt(np.mean(s.astype(np.float64) ** 2)))
    assert rms > 0.01 and np.abs(s).max() > 0.1  # not digital silence
    voiced = np.abs(s) > 0.05
    assert 0.2 < voiced.mean() < 0.95  # syllables and gaps, not a constant tone
    write_wav(str(tmp_path / "speech.wav"), np.stack([s, s], 1), RATE)
    back, rate = read_wav(str(tmp_path / "speech.wav"))
    assert rate == RATE and len(back) == len(s)


def test_profile_try_writes_the_four_outputs(tmp_path: Path, small_walk: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "try"
    assert (
        main(["profile", "try", str(small_walk), "--profile", "beginner", "--out", str(out), "-q"])
        == 0
    )
    for name in ("cues.jsonl", "audio.wav", "overlay.mp4", "stats.json"):
        assert (out / name).exists() and (out / name).stat().st_size > 0
    stats = json.loads((out / "stats.json").read_text())
    assert (
        stats["profile"] == "beginner" and stats["duration_s"] > 0 and "longest_silence_s" in stats
    )
    audio, sr = read_wav(str(out / "audio.wav"))
    assert sr == RATE and audio.ndim == 2 and audio.shape[1] == 2
    for line in (out / "cues.jsonl").read_text().splitlines():
        cue = json.loads(line)
        assert {"t_s", "frame", "kind", "bearing_deg", "distance_m", "text"} <= set(cue)


def test_profile_new_and_diff(tmp_path: Path, small_walk: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    mine = tmp_path / "anna.yaml"
    assert main(["profile", "new", "anna", "--from", "expert", "--out", str(mine)]) == 0
    assert "name: anna" in mine.read_text()
    assert (
        main(["profile", "new", "anna", "--from", "expert", "--out", str(mine)]) == 2
    )  # never overwrites
    assert (
        main(
            [
                "profile",
                "diff",
                "default",
                str(mine),
                str(small_walk),
                "--out",
                str(tmp_path / "d"),
                "-q",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "cues_per_minute" in out and "default" in out and "anna" in out
    assert (
        main(
            ["profile", "try", str(small_walk), "--profile", "nosuch", "--out", str(tmp_path / "x")]
        )
        == 2
    )


@pytest.mark.parametrize("kind", ["stop", "lost", "obstacle", "curb", "dropoff"])
def test_every_safety_cue_is_heard_without_a_speech_engine(
    kind: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A speech-only profile on a machine where speech fails: the safety cues still sound."""
    import dataclasses

    import feedback.audio
    from feedback.audio import SpeechUnavailable
    from feedback.profile import load_feedback_profile
    from feedback.render import CueRenderer
    from feedback.scheduler import Cue

    def no_speech(*_args: object) -> np.ndarray:
        raise SpeechUnavailable("no speech engine here")

    monkeypatch.setattr(feedback.audio, "speech", no_speech)
    p = load_feedback_profile("default")
    p = dataclasses.replace(
        p, modalities=dataclasses.replace(p.modalities, sound=False, speech=True)
    )
    mixer = Mixer(p.volume_db, p.balance)
    heard: list[Cue] = []
    r = CueRenderer(p, mixer, on_output=heard.append)
    cue = Cue(0.0, 0, kind, 10.0, 1.5, kind, 0)
    r.cue(cue, 0.0)
    mix = mixer.render(1.5)
    assert np.abs(mix).max() > 0.05, f"{kind} is silent without speech"
    assert heard == [cue]  # its earcon went out at once
    assert mixer.notices == ["no speech engine here"]


def test_the_safety_earcons_differ() -> None:
    sounds = {k: earcon(k) for k in ("stop", "lost", "obstacle", "curb", "dropoff")}
    lengths = {k: len(v) for k, v in sounds.items()}
    assert len(set(lengths.values())) == len(lengths)  # five distinct patterns


def test_a_speech_only_cue_without_a_speech_engine_is_undelivered(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A direction cue whose only output is speech: not counted as heard, reported silent."""
    import dataclasses

    import feedback.audio
    from feedback.audio import SpeechUnavailable
    from feedback.profile import load_feedback_profile
    from feedback.render import CueRenderer
    from feedback.scheduler import Cue

    def no_speech(*_args: object) -> np.ndarray:
        raise SpeechUnavailable("no speech engine here")

    p = load_feedback_profile("default")
    p = dataclasses.replace(
        p, modalities=dataclasses.replace(p.modalities, sound=False, speech=True)
    )
    cue = Cue(0.0, 0, "direction", 10.0, None, "slightly right", 0)
    for broken in (False, True):
        if broken:
            monkeypatch.setattr(feedback.audio, "speech", no_speech)
        heard: list[Cue] = []
        silent: list[tuple[Cue, str]] = []
        r = CueRenderer(
            p,
            Mixer(p.volume_db, p.balance),
            on_output=heard.append,
            on_silent=lambda c, why, out=silent: out.append((c, why)),
        )
        r.cue(cue, 0.0)
        assert (heard, silent) == (([], [(cue, "no speech engine")]) if broken else ([cue], []))
