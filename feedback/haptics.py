"""Vibration for the pedestrian: a pattern per cue on an N-motor belt (or any motor array).

Motors are spread evenly around the body, motor 0 straight ahead, indices increasing clockwise
(to the right). A cue drives the motor nearest its bearing with a pattern that says what it is:
direction one short pulse; curb two pulses; drop-off three quick pulses; obstacle a buzz whose
pulses shorten with proximity; stop and lost every motor (a long pulse, a slow double).

Sinks: `RecordingSink` keeps the pulses (tests, `assist profile try`); `SerialSink` writes one
line per pulse, `M<motor>:<intensity 0-255>:<duration ms>\\n`, to a microcontroller's serial
port (pyserial, or any writable stream); `BeltSink` drives a feelSpace naviBelt through
`pybelt` (`BeltController.vibrate_at_angle`), an optional extra. `TimedSink` sends each pulse
to a live device at its time (`assist run --haptics serial:PORT` or `--haptics belt`).
"""

from __future__ import annotations

import contextlib
import functools
import heapq
import json
import threading
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import IO, Any, Protocol

from devices.clock import Clock
from devices.recovery import BACKOFF_S, Backoff
from feedback.scheduler import Cue


@dataclass
class Pulse:
    t_s: float
    motor: int
    intensity: float  # 0-1
    duration_s: float


class Sink(Protocol):
    def send(self, pulse: Pulse) -> None: ...


@dataclass
class RecordingSink:
    pulses: list[Pulse] = field(default_factory=list)

    def send(self, pulse: Pulse) -> None:
        self.pulses.append(pulse)

    def to_jsonl(self) -> str:
        return "".join(
            json.dumps(
                {k: round(v, 3) if isinstance(v, float) else v for k, v in asdict(p).items()}
            )
            + "\n"
            for p in self.pulses
        )


class SerialSink:
    """One ASCII line per pulse to a serial port or stream (`M3:180:200`)."""

    def __init__(self, port: IO[bytes] | str, baudrate: int = 115200) -> None:
        if isinstance(port, str):
            try:
                import serial
            except ImportError:
                raise RuntimeError(
                    "the serial haptics sink needs pyserial: pip install pyserial"
                ) from None
            self.stream: Any = serial.Serial(port, baudrate=baudrate, timeout=0.1)
            self._own = True
        else:
            self.stream, self._own = port, False

    def send(self, pulse: Pulse) -> None:
        line = f"M{pulse.motor}:{round(255 * max(0.0, min(1.0, pulse.intensity)))}:{round(1000 * pulse.duration_s)}\n"
        self.stream.write(line.encode("ascii"))

    def close(self) -> None:
        """Close the port this sink opened (a stream it was given stays the caller's)."""
        if self._own:
            self.stream.close()


class BeltSink:
    """The feelSpace naviBelt through pybelt; motors map to angles around the belt."""

    def __init__(self, controller: Any, motors: int) -> None:
        self.belt = controller
        self.motors = motors

    @classmethod
    def connect(cls, motors: int = 16) -> BeltSink:
        try:
            from pybelt.belt_controller import BeltController
        except ImportError:
            raise RuntimeError("the naviBelt sink needs pybelt: pip install pybelt") from None
        belt = BeltController()
        belt.connect()
        return cls(belt, motors)

    def send(self, pulse: Pulse) -> None:
        angle = (360.0 * pulse.motor / self.motors) % 360.0
        self.belt.vibrate_at_angle(angle, channel_index=1, intensity=round(100 * pulse.intensity))

    def close(self) -> None:
        self.belt.disconnect_belt()


class TimedSink:
    """Sends each pulse to a live device at its own time, from a thread of its own.

    A cue's pattern is several pulses at later times (`pulses_for`); a device takes a pulse
    when it is sent, so this holds each one until the session clock `now_s()` reaches its
    `t_s`. A device that raises is marked unhealthy (`error`, `lost` counts it) and the pulses
    due while it is down are dropped (stale vibration is worse than none); the caller announces
    it. With `reopen` (a function that opens the device again), this thread retries after
    `backoff_s` (the last wait repeating) and, once it succeeds, is healthy again (`reopened`
    counts it). `close()` closes the device when it has a `close()`. Its thread waits through
    `clock` (the live loop's; the wall by default), whose time `now_s()` must follow.
    """

    def __init__(
        self,
        device: Sink,
        now_s: Callable[[], float],
        reopen: Callable[[], Sink] | None = None,
        backoff_s: tuple[float, ...] = BACKOFF_S,
        clock: Clock | None = None,
    ) -> None:
        self.device = device
        self.clock = clock or Clock()
        self.now_s = now_s
        self.reopen = reopen
        self.backoff_s = backoff_s
        self.error: str | None = None
        self.sent = 0
        self.lost = 0
        self.reopened = 0
        self.reopen_errors: list[str] = []  # the first few failed attempts, for the log
        self.reopen_failures = 0
        self._retry = Backoff(backoff_s)
        self._heap: list[tuple[float, int, Pulse]] = []
        self._seq = 0
        self._wake = threading.Condition()
        self._changes = 0  # sends, reopens and the close, for a waiting thread to see
        self._stop_at: float | None = None  # set by close(): send nothing due after this
        self._thread = self.clock.spawn(self._run, "haptics")

    def healthy(self) -> bool:
        return self.error is None

    def send(self, pulse: Pulse) -> None:
        with self._wake:
            heapq.heappush(self._heap, (pulse.t_s, self._seq, pulse))
            self._seq += 1
            self._changed()

    def _changed(self) -> None:
        """With `_wake` held: wake the thread to look again."""
        self._changes += 1
        self._wake.notify()

    def _changed_since(self, seen: int) -> bool:
        return self._changes != seen

    def _run(self) -> None:
        while True:
            pulse: Pulse | None = None
            with self._wake:
                while True:
                    now = self.now_s()
                    due = self._heap[0][0] if self._heap else None
                    if due is not None and due <= now + 0.002:
                        pulse = heapq.heappop(self._heap)[2]
                        break
                    retry = self.error is not None and self.reopen is not None
                    if self._stop_at is not None and (due is None or due > self._stop_at):
                        return
                    if retry and self._retry.due(now):
                        break
                    wake = min(
                        due if due is not None else float("inf"),
                        self._retry.retry_at if retry else float("inf"),
                    )
                    self.clock.wait_cond(
                        self._wake,
                        functools.partial(self._changed_since, self._changes),
                        None if wake == float("inf") else max(0.001, wake - now),
                    )
            if self.error is not None:
                if pulse is None:
                    self._try_reopen()
                continue  # a pulse due while the device is down: dropped
            assert pulse is not None
            try:
                self.device.send(pulse)
                self.sent += 1
            except Exception as exc:  # unplugged, port closed: the caller announces it
                self.error = f"{type(exc).__name__}: {exc}"
                self.lost += 1
                self._retry.reset()
                self._retry.failed(self.now_s())
                _close_quietly(self.device)

    def _try_reopen(self) -> None:
        assert self.reopen is not None
        try:
            device = self.reopen()
        except Exception as exc:
            self.reopen_failures += 1
            if len(self.reopen_errors) < 3:
                self.reopen_errors.append(f"{type(exc).__name__}: {exc}")
            self._retry.failed(self.now_s())
            return
        with self._wake:
            self.device, self.error = device, None
            self.reopened += 1
            now = self.now_s()
            self._heap = [item for item in self._heap if item[0] >= now]  # nothing stale
            heapq.heapify(self._heap)
            self._changed()

    def close(self, drain_s: float = 1.0) -> None:
        """Stop once the pulses due within `drain_s` are sent (the last cue's pattern ends),
        at once for a failed device; then close the device."""
        with self._wake:
            self._stop_at = self.now_s() + (drain_s if self.error is None else 0.0)
            self._changed()
        self.clock.join(self._thread, drain_s + 1.0)
        if not self._thread.is_alive():
            _close_quietly(self.device)


def _close_quietly(device: Any) -> None:
    """Close a device that has close() (a serial port); a lost device may fail to close."""
    close = getattr(device, "close", None)
    if callable(close):
        with contextlib.suppress(Exception):
            close()


@dataclass
class Fanout:
    """One pulse to every sink (the recording and the live device)."""

    sinks: list[Sink]

    def send(self, pulse: Pulse) -> None:
        for sink in self.sinks:
            sink.send(pulse)


def open_haptics(spec: str) -> Sink:
    """A live haptic device from `serial:PORT[@BAUD]` or `belt[:MOTORS]`; raises RuntimeError
    with a one-line reason when it cannot be opened."""
    kind, _, arg = spec.partition(":")
    if kind == "serial" and arg:
        port, _, baud = arg.partition("@")
        try:
            return SerialSink(port, int(baud) if baud else 115200)
        except ValueError:
            raise RuntimeError(f"--haptics {spec}: baud rate must be a number") from None
        except OSError as exc:  # pyserial's SerialException is an OSError
            raise RuntimeError(f"--haptics {spec}: cannot open the port ({exc})") from None
        except RuntimeError as exc:  # pyserial missing
            raise RuntimeError(f"--haptics {spec}: {exc}") from None
    if kind == "belt":
        try:
            return BeltSink.connect(int(arg) if arg else 16)
        except ValueError:
            raise RuntimeError(f"--haptics {spec}: motor count must be a number") from None
        except RuntimeError as exc:  # pybelt missing
            raise RuntimeError(f"--haptics {spec}: {exc}") from None
    raise RuntimeError(f"--haptics {spec}: expected serial:PORT[@BAUD] or belt[:MOTORS]")


def motor_for(bearing_deg: float, motors: int) -> int:
    return round((bearing_deg % 360.0) / (360.0 / motors)) % motors


PATTERNS = {  # (count, on seconds, gap seconds)
    "direction": (1, 0.15, 0.0),
    "curb": (2, 0.15, 0.1),
    "dropoff": (3, 0.08, 0.06),
    "stop": (1, 0.6, 0.0),
    "lost": (2, 0.4, 0.3),
    "info": (1, 0.1, 0.0),
}


def pulses_for(cue: Cue, motors: int, intensity: float) -> list[Pulse]:
    """The pulses that announce one cue."""
    if cue.kind == "obstacle":
        near = max(0.2, min(1.0, (cue.distance_m or 3.0) / 3.0))
        count, on, gap = 3, 0.12 * near, 0.08 * near
    else:
        count, on, gap = PATTERNS[cue.kind]
    every = cue.kind in ("stop", "lost")
    which = (
        list(range(motors))
        if every or cue.bearing_deg is None
        else [motor_for(cue.bearing_deg, motors)]
    )
    out = []
    for k in range(count):
        t = cue.t_s + k * (on + gap)
        out += [Pulse(t, m, intensity, on) for m in which]
    return out
