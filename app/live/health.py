"""The live outputs the walk depends on, kept alive: lost is said once, back is said once.

The sound card can vanish mid-walk (unplugged headphones, a Bluetooth drop), and so can a
vibration device (a serial cable). `Reopener` is the one rule that turns a device's health
into what the walker is told: the first check that finds it failed reports "<name> lost" (the
caller renders that cue, then closes the device), later checks reopen it with the one backoff
(`devices.recovery.Backoff`) and, once it opens, report "<name> back". Times come from the
caller, so the rule is tested without waiting.

`Channels` opens the run's sound and vibration outputs (audio.wav always, the sound card live,
haptics.jsonl always, a vibration device live), checks them every tick with that rule, and
closes them at the end. A profile whose only channel is vibration speaks and sounds while its
vibration device is down, so a vibration-only walker is never left with nothing.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Protocol, runtime_checkable

from app.live.config import RunOptions
from app.live.report import Report
from devices.recovery import Backoff
from feedback.audio import WavStream
from feedback.haptics import Fanout, RecordingSink, Sink, TimedSink
from feedback.output import LiveOutput, Tee, open_live_output
from feedback.render import CueRenderer, SpeechThread
from feedback.scheduler import CueKind

MAX_LOGGED = 3  # failed reopen attempts written to the event log (the rest are counted)


class Watched(Protocol):
    error: str | None

    def healthy(self) -> bool: ...


@runtime_checkable
class Reopenable(Watched, Protocol):
    def open(self) -> None: ...


class Reopener:
    """The lost/back rule for one output device. `reopens_itself`: the device retries on its
    own thread (the vibration device, `feedback.haptics.TimedSink`, with the same backoff), so
    this only watches for it to be healthy again; `can_return`: whether it ever may (a device
    with no way to reopen it is lost for the walk, and said so once)."""

    def __init__(
        self,
        name: str,
        event: Callable[[str, str, str], None],
        source: str | None = None,
        reopens_itself: bool = False,
        can_return: bool = True,
    ) -> None:
        self.name = name
        self.event = event  # (level, source, message) into events.jsonl
        self.source = source or name
        self.reopens_itself = reopens_itself
        self.can_return = can_return
        self.down = False
        self.lost = 0  # times it was lost
        self.back = 0  # times it came back
        self.retry = Backoff()

    def check(self, device: Watched, now: float) -> tuple[CueKind, str] | None:
        """What to tell the walker about `device` at `now`, if anything: ("lost", "<name>
        lost") when it has just failed, ("info", "<name> back") when it works again."""
        if not self.down:
            if device.healthy():
                return None
            self.down = True
            self.lost += 1
            then = "; reopening" if self.can_return else ""
            self.event("error", self.source, f"{self.name} device lost ({device.error}){then}")
            self.retry.reset()
            self.retry.failed(now)
            return ("lost", f"{self.name} lost")
        if self.reopens_itself:
            if not device.healthy():
                return None
        elif not self._reopen(device, now):
            return None
        self.down = False
        self.back += 1
        self.event("info", self.source, f"{self.name} device back")
        return ("info", f"{self.name} back")

    def _reopen(self, device: Watched, now: float) -> bool:
        if not self.can_return or not self.retry.due(now):
            return False
        assert isinstance(device, Reopenable), f"{self.name}: a device this rule reopens"
        try:
            device.open()
        except Exception as exc:  # still gone: try again after the next wait
            self.retry.failed(now)
            if self.retry.failures <= MAX_LOGGED + 1:
                self.event("error", self.source, f"reopen failed ({exc})")
            return False
        return True


Alert = Callable[[CueKind, str], None]  # render a cue of this kind saying this, now


class Channels:
    """The walker's channels for one run: sound (audio.wav, and the sound card live), speech
    (its own thread) and vibration (haptics.jsonl, and a live device), kept alive."""

    def __init__(self, opts: RunOptions, report: Report, now_s: Callable[[], float]) -> None:
        o, p = opts, opts.profile
        self.o, self.p = o, p
        self.report = report
        self.wav = WavStream(str(o.out / "audio.wav"), p.volume_db, p.balance)
        self.live: LiveOutput | None = None
        if o.live_audio and not o.fast and (p.modalities.sound or p.modalities.speech):
            self.live = self._open_card()
        elif o.fast:
            report.notice("--fast replay: audio goes to audio.wav only")
        self.sounds = Tee(self.wav, self.live, now_s)
        self.recorded = RecordingSink()
        self.timed: TimedSink | None = None
        if p.modalities.haptics and o.haptics is not None and not o.fast:
            self.timed = TimedSink(o.haptics, now_s, reopen=o.haptics_reopen, clock=o.clock)
        elif p.modalities.haptics:
            why = "--fast replay" if o.fast else "no --haptics device given"
            report.notice(f"no live vibration ({why}): pulses go to haptics.jsonl only")
        elif o.haptics is not None:
            report.notice(f"profile '{p.name}' has haptics off: the --haptics device stays unused")
        self.haptics: Sink = (
            self.recorded if self.timed is None else Fanout([self.recorded, self.timed])
        )
        self.audio = Reopener("audio", report.event)
        self.vibration = Reopener(
            "vibration",
            report.event,
            source="haptics",
            reopens_itself=True,
            can_return=o.haptics_reopen is not None,
        )
        self.renderer: CueRenderer | None = None
        self.speaker: SpeechThread | None = None

    def attach(self, renderer: CueRenderer) -> None:
        """The renderer that uses these channels (speech gets its thread)."""
        self.renderer = renderer
        if self.p.modalities.speech:
            self.speaker = SpeechThread(renderer)

    def check(self, now: float, alert: Alert) -> None:
        """Each tick: a lost or returned vibration device or sound card is said (`alert`), and
        the sound card reopened meanwhile."""
        if self.timed is not None:
            said = self.vibration.check(self.timed, now)
            if said is not None:
                self._vibration(said, alert)
        if self.live is not None:
            said = self.audio.check(self.live, now)
            if said is not None:
                alert(*said)
                if said[0] == "lost":
                    self.report.counts["audio_lost"] += 1
                    self.live.close()

    def _vibration(self, said: tuple[CueKind, str], alert: Alert) -> None:
        kind, text = said
        counts = self.report.counts
        p = self.p
        assert self.renderer is not None
        if kind == "lost":
            counts["haptics_lost"] += 1
            if not (p.modalities.sound or p.modalities.speech):
                text += ", using sound"
                self._sound_fallback(self.renderer)
            alert(kind, text)
        else:
            counts["haptics_reopens"] += 1
            alert(kind, text)
            self.renderer.p = p  # the profile's own modalities again

    def _sound_fallback(self, renderer: CueRenderer) -> None:
        """Sound and speech for a profile without them while its vibration device is down:
        the renderer's modalities widened, the sound card opened if it was not (None:
        audio.wav only, said once)."""
        p = self.p
        renderer.p = dataclasses.replace(
            p, modalities=dataclasses.replace(p.modalities, sound=True, speech=True)
        )
        if self.live is None and self.o.live_audio and not self.o.fast:
            self.live = self.sounds.live = self._open_card()
        if self.speaker is None:
            self.speaker = SpeechThread(renderer)

    def _open_card(self) -> LiveOutput | None:
        live, notice = open_live_output(self.p.volume_db, sd=self.o.sd, clock=self.o.clock.now)
        if notice:
            self.report.notice(f"{notice} ({self.o.out / 'audio.wav'})")
        return live

    def close(self, session_s: float) -> float | None:
        """Everything said is flushed and closed; returns the sound card's latency in ms
        (None without one). A file that cannot be written is said once, never raised."""
        report, o = self.report, self.o
        if self.speaker is not None:
            self.speaker.close()
            if self.speaker.errors:
                report.event("error", "speech", self.speaker.errors[0])
        timed = self.timed
        if timed is not None:
            timed.close()
            if timed.reopen_errors:
                report.event(
                    "error",
                    "haptics",
                    f"reopening the vibration device failed {timed.reopen_failures} time(s), "
                    f"first: {timed.reopen_errors[0]}",
                )
        latency_ms = None
        if self.live is not None:
            latency_ms = round(self.live.latency_s * 1000.0, 1)
            report.counts["audio_underflows"] += self.live.underflows
            self.live.close()
        wav = self.wav
        report.counts["late_sounds"] += wav.late
        wav.close(session_s + 0.5)
        if wav.error is not None:
            report.output_failed("audio.wav", wav.error)
        for n in wav.notices:
            if not n.startswith("recording stopped"):  # said by output_failed
                report.notice(n)
        if self.p.modalities.haptics:
            try:
                (o.out / "haptics.jsonl").write_text(self.recorded.to_jsonl())
            except OSError as exc:
                report.output_failed("haptics.jsonl", exc)
        return latency_ms
