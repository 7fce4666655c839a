"""Sound for the pedestrian: spatialised sonification and speech, mixed into one stereo signal.

Spatialisation is by interaural time and level differences (Woodworth ITD for a 8.75 cm head,
ILD up to 10 dB with |sin(bearing)|). Why not HRTFs: the cues only ever come from the frontal
half-plane, where ITD/ILD alone place sources clearly; they cost a few multiplications, need no
data set (the HRTF packages either download theirs at run time or break without PortAudio) and
stay stable on every headphone. Sonification: a short path tone panned to the walkable bearing,
repeating faster and higher as free distance shrinks; a beep for obstacles whose rate rises with
proximity; distinct earcons for curbs (two notes up or down) and drop-offs (a falling sweep).
Speech comes from pyttsx3 (espeak-ng: the system library, else the one the espeakng-loader wheel
bundles, see devices.native) synthesised to a WAV and mixed in, so it never plays
through `aplay` and never overlaps itself. `Mixer.write_wav` renders everything offline;
`WavStream` writes a WAV as a walk goes, in bounded memory; `feedback.output` plays live.
"""

from __future__ import annotations

import contextlib
import errno
import io
import math
import os
import tempfile
import threading
import wave
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

import numpy as np

RATE = 44100


class SpeechUnavailable(RuntimeError):  # noqa: N818 - a state, said once
    """pyttsx3 or espeak-ng is missing; speech is skipped with a notice."""


def spatialise(mono: np.ndarray, bearing_deg: float, balance: float = 0.0) -> np.ndarray:
    """float32 N mono -> float32 Nx2 stereo from `bearing_deg` (positive = right)."""
    th = math.radians(max(-90.0, min(90.0, bearing_deg)))
    itd = 0.0875 / 343.0 * (abs(th) + math.sin(abs(th)))  # seconds the far ear lags
    lag = round(itd * RATE)
    far = 10 ** (-10.0 * abs(math.sin(th)) / 20.0)
    near_sig = mono
    far_sig = np.concatenate([np.zeros(lag, np.float32), mono])[: len(mono)] * far
    left, right = (far_sig, near_sig) if th > 0 else (near_sig, far_sig)
    gl, gr = min(1.0, 1.0 - balance), min(1.0, 1.0 + balance)
    return np.stack([left * gl, right * gr], axis=1).astype(np.float32)


def tone(freq_hz: float, dur_s: float, kind: str = "sine") -> np.ndarray:
    t = np.arange(int(dur_s * RATE)) / RATE
    wave = np.sin(2 * np.pi * freq_hz * t)
    if kind == "beep":
        wave = np.sign(wave) * 0.5 + 0.5 * wave  # a brighter, square-ish beep
    env = np.minimum(1.0, np.minimum(t / 0.005, (dur_s - t) / 0.02))  # click-free ramps
    return (wave * np.clip(env, 0, 1)).astype(np.float32)


def earcon(kind: str, step_m: float = 0.0) -> np.ndarray:
    """The sound of a safety cue, heard with or without speech (speech comes on top).

    Curb: two notes (up for a step up, down for a step down); drop-off: a falling sweep;
    stop: three short high beeps; lost (perception or a device gone): a low two-note fall,
    twice; obstacle: a sharp double beep."""
    gap = np.zeros(int(0.03 * RATE), np.float32)
    if kind == "dropoff":
        t = np.arange(int(0.35 * RATE)) / RATE
        f = 700 * np.exp(-t * 3.0)
        wave = np.sin(2 * np.pi * np.cumsum(f) / RATE)
        return (wave * np.minimum(1, (0.35 - t) / 0.05)).astype(np.float32)
    if kind == "stop":
        beep = tone(1400.0, 0.07, "beep")
        return np.concatenate([beep, gap, gap, beep, gap, gap, beep])
    if kind == "lost":
        fall = np.concatenate([tone(440.0, 0.15), gap, tone(330.0, 0.2)])
        return np.concatenate([fall, np.zeros(int(0.12 * RATE), np.float32), fall])
    if kind == "obstacle":
        beep = tone(1100.0, 0.05, "beep")
        return np.concatenate([beep, gap, beep])
    a, b = (520.0, 780.0) if step_m >= 0 else (780.0, 520.0)
    return np.concatenate([tone(a, 0.12), gap, tone(b, 0.12)])


# One pyttsx3 engine for the process, used by one thread at a time. pyttsx3 keeps its engines
# by weak reference, and espeak-ng's synthesis callback can fire after a local engine was
# collected ("ReferenceError: weakly-referenced object no longer exists" on stderr).
_ENGINE: list[object] = []
_ENGINE_LOCK = threading.Lock()


#: Phrases kept synthesised, the least recently spoken dropped first.
SPEECH_CACHE_SIZE = 256
_SPEECH: OrderedDict[tuple[str, int, str], np.ndarray] = OrderedDict()
_SPEECH_LOCK = threading.Lock()


def _synthesise(text: str, rate_wpm: int, voice: str) -> np.ndarray:
    from devices.native import ESPEAK_NG, ensure

    source = ensure(ESPEAK_NG)  # the system's libespeak-ng, else the espeakng-loader wheel's
    try:
        import pyttsx3
    except ImportError:
        raise SpeechUnavailable(
            "speech needs pyttsx3 and espeak-ng: pip install 'assist[audio]'"
        ) from None
    with tempfile.TemporaryDirectory() as tmp, _ENGINE_LOCK:
        path = os.path.join(tmp, "s.wav")
        try:
            if not _ENGINE:
                _ENGINE.append(pyttsx3.init())
            engine: Any = _ENGINE[0]
            engine.setProperty("rate", rate_wpm)
            with contextlib.suppress(Exception):
                engine.setProperty("voice", voice)
            for _ in range(2):  # espeak-ng once wrote an empty file on a loaded machine: retry
                with contextlib.redirect_stdout(io.StringIO()):  # pyttsx3 prints "Audio saved"
                    engine.save_to_file(text, path)
                    engine.runAndWait()
                data, sr = read_wav(path)
                if data.size and sr > 0:
                    break
        except (RuntimeError, OSError, EOFError, wave.Error) as exc:
            hint = f"; {ESPEAK_NG.hint()}" if source == "missing" else ""
            raise SpeechUnavailable(f"speech synthesis failed ({exc}){hint}") from None
    if not data.size or sr <= 0:  # said as speech being unavailable, never a crash mid-walk
        raise SpeechUnavailable(f"speech synthesis gave no sound for '{text}'")
    if data.ndim > 1:
        data = data.mean(axis=1)
    n = int(len(data) * RATE / sr)
    return np.interp(np.arange(n) * sr / RATE, np.arange(len(data)), data).astype(np.float32)


def speech(text: str, rate_wpm: float, voice: str) -> np.ndarray:
    """Mono float32 speech at RATE, cached per phrase, rate and voice (a failed synthesis is
    not cached: it raises SpeechUnavailable each time)."""
    key = (text, round(rate_wpm), voice)
    with _SPEECH_LOCK:
        mono = _SPEECH.get(key)
        if mono is not None:
            _SPEECH.move_to_end(key)
            return mono
    mono = _synthesise(*key)
    with _SPEECH_LOCK:
        _SPEECH[key] = mono
        while len(_SPEECH) > SPEECH_CACHE_SIZE:
            _SPEECH.popitem(last=False)
    return mono


def speech_ready(text: str, rate_wpm: float, voice: str) -> bool:
    """Whether `speech` has this phrase synthesised already (it then returns at once)."""
    with _SPEECH_LOCK:
        return (text, round(rate_wpm), voice) in _SPEECH


class Sounds:
    """Something timed stereo sounds can be added to: an offline mix, a WAV stream, a device."""

    balance: float = 0.0
    notices: list[str]

    def add(self, t_s: float, stereo: np.ndarray) -> None:
        raise NotImplementedError

    def add_mono(
        self, t_s: float, mono: np.ndarray, bearing_deg: float | None, gain_db: float = 0.0
    ) -> None:
        g = np.float32(10 ** (gain_db / 20))
        self.add(t_s, spatialise(mono * g, bearing_deg or 0.0, self.balance))

    def add_speech(
        self, t_s: float, text: str, rate_wpm: float, voice: str, gain_db: float = 0.0
    ) -> float:
        """Mix spoken `text` from t_s; returns its duration (0 when speech is unavailable)."""
        try:
            mono = speech(text, rate_wpm, voice)
        except SpeechUnavailable as exc:
            self.notice(str(exc))
            return 0.0
        self.add_mono(t_s, mono, 0.0, gain_db)
        return len(mono) / RATE

    def notice(self, text: str) -> None:
        if text not in self.notices:
            self.notices.append(text)


@dataclass
class Mixer(Sounds):
    """Collects timed stereo events and renders one signal, normalised so it never clips."""

    volume_db: float = -12.0
    balance: float = 0.0
    events: list[tuple[float, np.ndarray]] = field(default_factory=list)
    notices: list[str] = field(default_factory=list)

    def add(self, t_s: float, stereo: np.ndarray) -> None:
        self.events.append((t_s, stereo))

    def render(self, duration_s: float) -> np.ndarray:
        end = max([duration_s] + [t + len(s) / RATE for t, s in self.events])
        out = np.zeros((int(end * RATE) + 1, 2), np.float32)
        for t, s in self.events:
            i = int(t * RATE)
            out[i : i + len(s)] += s[: len(out) - i]
        peak = float(np.abs(out).max()) if len(out) else 0.0
        gain = 10 ** (self.volume_db / 20)
        if peak * gain > 0.99:  # never clip: scale the whole mix down
            gain = 0.99 / peak
        return out * np.float32(gain)

    def write_wav(self, path: str, duration_s: float) -> np.ndarray:
        mix = self.render(duration_s)
        write_wav(path, mix, RATE)
        return mix


class WavStream(Sounds):
    """Mixes timed stereo sounds into a 16-bit WAV file as time advances.

    Unlike `Mixer`, memory stays bounded over any length of walk: `advance(t_s)` writes every
    sample before `t_s` and forgets the sounds that have ended. A sound added for a time already
    written starts at the write head instead (late, never lost). The gain is fixed
    (`volume_db`) and the rare overlap above full scale is clipped.
    """

    def __init__(self, path: str, volume_db: float = -12.0, balance: float = 0.0) -> None:
        self.path = path
        self.balance = balance
        self.notices = []
        self.gain = np.float32(10 ** (volume_db / 20))
        self._w = wave.open(path, "wb")  # noqa: SIM115 - open for the stream's life; close()
        self._w.setnchannels(2)
        self._w.setsampwidth(2)
        self._w.setframerate(RATE)
        self._head = 0  # samples written
        self._events: list[tuple[int, np.ndarray]] = []
        self.late = 0  # sounds that arrived after their time was written
        self._closed = False
        self._lock = threading.Lock()  # sounds may come from a speech thread
        self.error: OSError | None = None  # the write that stopped the recording

    def add(self, t_s: float, stereo: np.ndarray) -> None:
        start = round(t_s * RATE)
        with self._lock:
            if start < self._head:
                start, self.late = self._head, self.late + 1
            self._events.append((start, stereo))

    def advance(self, t_s: float) -> None:
        with self._lock:
            self._advance(round(t_s * RATE))

    def _advance(self, end: int) -> None:
        if end <= self._head:
            return
        buf = np.zeros((end - self._head, 2), np.float32)
        keep = []
        for start, s in self._events:
            a, b = max(start, self._head), min(start + len(s), end)
            if a < b:
                buf[a - self._head : b - self._head] += s[a - start : b - start]
            if start + len(s) > end:
                keep.append((start, s))
        self._events = keep
        pcm = (np.clip(buf * self.gain, -1.0, 1.0) * 32767.0).astype("<i2")
        self._head = end
        if self.error is None:
            try:
                self._w.writeframes(pcm.tobytes())
            except OSError as exc:  # a full disk stops the recording, never the sound
                self._stopped(exc)

    def close(self, end_s: float = 0.0) -> None:
        """Write what is left (to `end_s` or the last sound's end) and close the file."""
        if self._closed:
            return
        self._closed = True
        last = max([self._head] + [start + len(s) for start, s in self._events])
        self.advance(max(end_s, last / RATE))
        try:
            self._w.close()
        except OSError as exc:
            self._stopped(exc)

    def _stopped(self, exc: OSError) -> None:
        if self.error is None:
            self.error = exc
            why = "disk full" if exc.errno == errno.ENOSPC else (exc.strerror or str(exc))
            self.notices.append(f"recording stopped: {os.path.basename(self.path)}: {why}")

    def __enter__(self) -> WavStream:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_wav(path: str, samples: np.ndarray, rate: int) -> None:
    """float -1..1, N or Nx2 -> 16-bit PCM WAV (standard library only)."""
    pcm = (np.clip(samples, -1.0, 1.0) * 32767.0).astype("<i2")
    with wave.open(path, "wb") as w:
        w.setnchannels(1 if pcm.ndim == 1 else pcm.shape[1])
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(pcm.tobytes())


def read_wav(path: str) -> tuple[np.ndarray, int]:
    """16-bit PCM WAV -> float32 N (mono) or NxC, and the sample rate."""
    with wave.open(path, "rb") as w:
        if w.getsampwidth() != 2:
            raise wave.Error(f"{path}: expected 16-bit PCM, found {8 * w.getsampwidth()}-bit")
        data = np.frombuffer(w.readframes(w.getnframes()), "<i2").astype(np.float32) / 32768.0
        ch, rate = w.getnchannels(), w.getframerate()
    return (data if ch == 1 else data.reshape(-1, ch)), rate
