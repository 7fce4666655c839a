"""Sound for the pedestrian: spatialised sonification and speech, mixed into one stereo signal.

Spatialisation is by interaural time and level differences (Woodworth ITD for a 8.75 cm head,
ILD up to 10 dB with |sin(bearing)|). Why not HRTFs: the cues only ever come from the frontal
half-plane, where ITD/ILD alone place sources clearly; they cost a few multiplications, need no
data set (the HRTF packages either download theirs at run time or break without PortAudio) and
stay stable on every headphone. Sonification: a short path tone panned to the walkable bearing,
repeating faster and higher as free distance shrinks; a beep for obstacles whose rate rises with
proximity; distinct earcons for curbs (two notes up or down) and drop-offs (a falling sweep).
Speech comes from pyttsx3 (espeak-ng) synthesised to a WAV and mixed in, so it never plays
through `aplay` and never overlaps itself. `Mixer.write_wav` renders everything offline.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import tempfile
import wave
from dataclasses import dataclass, field
from functools import lru_cache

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
    """Curb: two notes (up for a step up, down for a step down); drop-off: a falling sweep."""
    if kind == "dropoff":
        t = np.arange(int(0.35 * RATE)) / RATE
        f = 700 * np.exp(-t * 3.0)
        wave = np.sin(2 * np.pi * np.cumsum(f) / RATE)
        return (wave * np.minimum(1, (0.35 - t) / 0.05)).astype(np.float32)
    a, b = (520.0, 780.0) if step_m >= 0 else (780.0, 520.0)
    return np.concatenate([tone(a, 0.12), np.zeros(int(0.03 * RATE), np.float32), tone(b, 0.12)])


@lru_cache(maxsize=256)
def _speech_cached(text: str, rate_wpm: int, voice: str) -> np.ndarray:
    try:
        import pyttsx3
    except ImportError:
        raise SpeechUnavailable(
            "speech needs pyttsx3 and espeak-ng: pip install 'assist[audio]', apt install libespeak-ng1"
        ) from None
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "s.wav")
        try:
            engine = pyttsx3.init()
            engine.setProperty("rate", rate_wpm)
            with contextlib.suppress(Exception):
                engine.setProperty("voice", voice)
            with contextlib.redirect_stdout(io.StringIO()):  # pyttsx3 prints "Audio saved to ..."
                engine.save_to_file(text, path)
                engine.runAndWait()
            data, sr = read_wav(path)
        except (RuntimeError, OSError, EOFError, wave.Error) as exc:
            raise SpeechUnavailable(
                f"speech synthesis failed ({exc}); is libespeak-ng1 installed?"
            ) from None
    if data.ndim > 1:
        data = data.mean(axis=1)
    n = int(len(data) * RATE / sr)
    return np.interp(np.arange(n) * sr / RATE, np.arange(len(data)), data).astype(np.float32)


def speech(text: str, rate_wpm: float, voice: str) -> np.ndarray:
    """Mono float32 speech at RATE (cached per text)."""
    return _speech_cached(text, round(rate_wpm), voice)


@dataclass
class Mixer:
    """Collects timed stereo events and renders one signal."""

    volume_db: float = -12.0
    balance: float = 0.0
    events: list[tuple[float, np.ndarray]] = field(default_factory=list)
    notices: list[str] = field(default_factory=list)

    def add(self, t_s: float, stereo: np.ndarray) -> None:
        self.events.append((t_s, stereo))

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
            if str(exc) not in self.notices:
                self.notices.append(str(exc))
            return 0.0
        self.add_mono(t_s, mono, 0.0, gain_db)
        return len(mono) / RATE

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
