"""Live audio output: a low-latency sounddevice (PortAudio) callback stream.

`open_live_output()` returns a started `LiveOutput`, or None and a one-line notice saying why
audio goes only to the WAV file (no sounddevice or PortAudio, no output device, the device
refused the stream). Sounds are queued with `play()` and mixed inside the PortAudio callback,
so queueing never blocks. `healthy()` notices a lost device: the stream finished on its own,
PortAudio reported an error, or the callback stopped being called. `Tee` sends every sound to
the WAV stream (always, for the record) and to the live device (while it works).
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable
from types import ModuleType
from typing import Any

import numpy as np

from feedback.audio import RATE, Sounds, WavStream

BLOCK = 256  # samples per callback: 5.8 ms at 44.1 kHz
STALL_S = 0.5  # no callback for this long while running = the device is gone


def _sounddevice() -> ModuleType:
    import sounddevice

    return sounddevice


class LiveOutput:
    """Plays stereo float32 sounds on an output device as soon as they are queued."""

    def __init__(
        self,
        volume_db: float = -12.0,
        device: int | str | None = None,
        sd: ModuleType | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.sd = sd or _sounddevice()
        self.device = device
        self.gain = np.float32(10 ** (volume_db / 20))
        self.clock = clock
        self._lock = threading.Lock()
        self._pending: list[tuple[int, np.ndarray]] = []  # (start sample, stereo)
        self._pos = 0  # samples handed to the device
        self._stream: Any = None
        self._last_callback = 0.0
        self.error: str | None = None
        self.underflows = 0
        self.latency_s = 0.0

    def open(self) -> None:
        """Open and start the stream; raises the backend's error (PortAudioError) on failure."""
        self.error = None
        self._stream = self.sd.OutputStream(
            samplerate=RATE,
            blocksize=BLOCK,
            device=self.device,
            channels=2,
            dtype="float32",
            latency="low",
            callback=self._callback,
            finished_callback=self._finished,
        )
        self._stream.start()
        self._last_callback = self.clock()
        self.latency_s = float(getattr(self._stream, "latency", 0.0) or 0.0)

    def _callback(self, outdata: np.ndarray, frames: int, time_info: Any, status: Any) -> None:
        self._last_callback = self.clock()
        if status:
            self.underflows += 1
        outdata.fill(0)
        with self._lock:
            pos, end = self._pos, self._pos + frames
            keep = []
            for start, s in self._pending:
                a, b = max(start, pos), min(start + len(s), end)
                if a < b:
                    outdata[a - pos : b - pos] += s[a - start : b - start]
                if start + len(s) > end:
                    keep.append((start, s))
            self._pending = keep
            self._pos = end
        np.clip(outdata * self.gain, -1.0, 1.0, out=outdata)

    def _finished(self) -> None:
        if self._stream is not None and self.error is None:
            self.error = "the audio stream stopped (device unplugged or lost)"

    def play(self, stereo: np.ndarray, delay_s: float = 0.0) -> None:
        """Queue `stereo` (float32 Nx2) to start `delay_s` from now (the next callback)."""
        with self._lock:
            self._pending.append((self._pos + max(0, round(delay_s * RATE)), stereo))

    def healthy(self) -> bool:
        if self._stream is None:
            return False
        if self.error is None and self.clock() - self._last_callback > STALL_S:
            self.error = f"the audio device stopped asking for samples ({STALL_S:.1f} s)"
        return self.error is None

    def close(self) -> None:
        stream, self._stream = self._stream, None
        if stream is not None:
            with contextlib.suppress(Exception):  # a lost device may fail to close
                stream.stop()
                stream.close()
        with self._lock:
            self._pending.clear()


def open_live_output(
    volume_db: float = -12.0,
    device: int | str | None = None,
    sd: ModuleType | None = None,
    clock: Callable[[], float] = time.monotonic,
) -> tuple[LiveOutput | None, str | None]:
    """A started live output, or (None, a one-line notice saying why there is none); `clock`
    times its stall check (the live loop passes its own)."""
    try:
        sd = sd or _sounddevice()
    except (ImportError, OSError) as exc:
        why = (
            "PortAudio is missing (apt install libportaudio2)"
            if isinstance(exc, OSError)
            else ("sounddevice is not installed (pip install 'assist[audio]')")
        )
        return None, f"no live audio: {why}; audio goes to the WAV file only"
    try:
        sd.query_devices(device, kind="output")
    except (sd.PortAudioError, ValueError):
        return None, "no live audio: no audio output device found; audio goes to the WAV file only"
    out = LiveOutput(volume_db, device, sd, clock)
    try:
        out.open()
    except sd.PortAudioError as exc:
        return None, f"no live audio: the output device refused the stream ({exc}); WAV only"
    return out, None


class Tee(Sounds):
    """Every sound to the WAV stream; also to the live device while one works.

    Times are session seconds; `now_s()` says what session time it is, so a sound meant for
    later (speech after an earcon) is delayed on the device by the same amount.
    """

    def __init__(self, wav: WavStream, live: LiveOutput | None, now_s: Callable[[], float]) -> None:
        self.wav = wav
        self.live = live
        self.now_s = now_s
        self.balance = wav.balance
        self.notices = wav.notices

    def add(self, t_s: float, stereo: np.ndarray) -> None:
        self.wav.add(t_s, stereo)
        if self.live is not None and self.live.error is None:
            self.live.play(stereo, t_s - self.now_s())
