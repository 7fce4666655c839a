"""A faithful stand-in for the `sounddevice` module's output side (no sound card here).

What it copies from sounddevice 0.5 / PortAudio: `query_devices(device, kind="output")` raises
`PortAudioError` when there is no output device; `OutputStream(samplerate, blocksize, device,
channels, dtype, latency, callback, finished_callback)` calls `callback(outdata, frames, time,
status)` from its own thread, one block of `blocksize` frames each blocksize/samplerate
seconds, with `outdata` a float32 frames x channels array to fill; `stop()` ends the callbacks
and calls `finished_callback`; `latency` is the output latency in seconds. `unplug()` does what
a lost device does: callbacks stop, and with `finish=True` the stream finishes by itself.

With `clock` (the live loop's) the callbacks come in that clock's time, a `SimClock`'s in the
threaded tests; `unplug_after_s` unplugs the first stream that long after it started.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import numpy as np

from devices.clock import Clock


class PortAudioError(Exception):
    pass


class FakeSoundDevice:
    """Use an instance where the module would go (`open_live_output(sd=FakeSoundDevice())`)."""

    PortAudioError = PortAudioError

    def __init__(
        self,
        outputs: int = 1,
        refuse: bool = False,
        clock: Clock | None = None,
        unplug_after_s: float | None = None,
    ) -> None:
        self.outputs = outputs
        self.refuse = refuse
        self.clock = clock or Clock()
        self.unplug_after_s = unplug_after_s
        self.streams: list[FakeOutputStream] = []

    def query_devices(self, device: Any = None, kind: str | None = None) -> dict[str, Any]:
        if self.outputs == 0:
            raise PortAudioError("Error querying device -1")
        return {"name": "fake output", "max_output_channels": 2, "default_samplerate": 44100.0}

    def OutputStream(self, **kw: Any) -> FakeOutputStream:  # noqa: N802 - the module's name
        if self.refuse:
            raise PortAudioError(
                "Error opening OutputStream: Device unavailable [PaErrorCode -9985]"
            )
        unplug = self.unplug_after_s if not self.streams else None
        s = FakeOutputStream(**kw, clock=self.clock, unplug_after_s=unplug)
        self.streams.append(s)
        return s


class FakeOutputStream:
    def __init__(
        self,
        samplerate: float,
        blocksize: int,
        channels: int,
        dtype: str,
        callback: Callable[..., None],
        finished_callback: Callable[[], None] | None = None,
        device: Any = None,
        latency: Any = None,
        clock: Clock | None = None,
        unplug_after_s: float | None = None,
    ) -> None:
        assert dtype == "float32"
        self.samplerate, self.blocksize, self.channels = samplerate, blocksize, channels
        self.callback, self.finished_callback = callback, finished_callback
        self.latency = 2 * blocksize / samplerate
        self.played: list[np.ndarray] = []
        self.active = False
        self.clock = clock or Clock()
        self.unplug_after_s = unplug_after_s
        self.unplugged_at: float | None = None  # the clock's time of an unplug_after_s
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        self.active = True
        self._thread = self.clock.spawn(self._run, "fake-sound-card")

    def _run(self) -> None:
        period = self.blocksize / self.samplerate
        t0 = self.clock.now()
        while not self.clock.wait(self._stop, period):
            if self.unplug_after_s is not None and self.clock.now() - t0 >= self.unplug_after_s:
                self.unplugged_at = self.clock.now()
                self._end(finish=True)  # as unplug(): from this thread, so no join
                return
            out = np.empty((self.blocksize, self.channels), np.float32)
            self.callback(out, self.blocksize, None, None)
            self.played.append(out.copy())

    def _end(self, finish: bool) -> None:
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self.clock.join(self._thread, None)
        self.active = False
        if finish and self.finished_callback is not None:
            self.finished_callback()

    def stop(self) -> None:
        if self.active:
            self._end(True)

    def close(self) -> None:
        self.stop()

    def unplug(self, finish: bool = True) -> None:
        self._end(finish)

    def signal(self) -> np.ndarray:
        return np.concatenate(self.played) if self.played else np.zeros((0, self.channels))
