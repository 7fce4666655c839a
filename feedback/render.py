"""From cues and scenes to what the pedestrian hears and feels, one profile's way.

`CueRenderer.cue()` renders one cue: the haptic pattern (when the profile uses haptics), an
earcon for every safety cue (curb, drop-off, stop, lost, obstacle; whenever the profile uses
sound or speech, so a warning is heard even where no speech engine works) and the spoken text
(when it uses speech; after the earcon so both are heard). `CueRenderer.frame()` is the continuous sonification: a
short path tone panned to the walkable bearing, higher and more frequent as the free distance
shrinks, or an obstacle beep whose rate rises with proximity. The same renderer serves the
offline tuning tool (`assist profile try`) and the live loop; in the live loop speech is
synthesised on its own thread (`SpeechThread`) so a new phrase never holds up a warning.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable

import numpy as np

from feedback.audio import Sounds, earcon, speech_ready, tone
from feedback.haptics import Sink, pulses_for
from feedback.planner import Scene
from feedback.profile import FeedbackProfile
from feedback.scheduler import Cue

HAPTIC_MOTORS = 8  # a belt of 8 motors, motor 0 ahead
EARCON_LEAD_S = 0.3  # speech follows an earcon by this much
# Cues that carry an earcon: every one a walker must not miss.
SAFETY_KINDS = ("curb", "dropoff", "stop", "lost", "obstacle")


class CueRenderer:
    """Renders cues and scenes into `sounds` and `haptics` for one profile.

    `on_output(cue)` is called once per cue, the moment its first sound or pulse is handed
    to an output (the live loop measures glass-to-cue latency there); `on_silent(cue, why)`
    when a cue reached no output at all (speech was its only one and no speech engine works),
    so it is logged as undelivered instead of counted as heard.
    """

    def __init__(
        self,
        profile: FeedbackProfile,
        sounds: Sounds,
        haptics: Sink | None = None,
        motors: int = HAPTIC_MOTORS,
        on_output: Callable[[Cue], None] | None = None,
        speak: Callable[[Cue, float, bool], None] | None = None,
        on_silent: Callable[[Cue, str], None] | None = None,
    ) -> None:
        self.p = profile
        self.sounds = sounds
        self.haptics = haptics
        self.motors = motors
        self.on_output = on_output
        self.on_silent = on_silent
        self.speak = speak or self.speak_now  # SpeechThread puts its own here
        self._next_tone = 0.0

    def cue(self, c: Cue, t_s: float) -> None:
        p = self.p
        haptics = self.haptics if p.modalities.haptics else None
        if haptics is not None:
            for pulse in pulses_for(c, self.motors, p.haptic_intensity):
                haptics.send(pulse)
        audible = p.modalities.sound or p.modalities.speech
        earcon_played = audible and c.kind in SAFETY_KINDS
        if earcon_played:
            step = -1.0 if c.kind == "dropoff" else 1.0
            bearing = c.bearing_deg if c.kind != "lost" else None
            self.sounds.add_mono(t_s, earcon(c.kind, step), bearing, 0.0)
        # out now: a pulse, an earcon, or nothing more to come (a silent profile)
        out_now = haptics is not None or earcon_played or not p.modalities.speech
        if out_now and self.on_output is not None:
            self.on_output(c)
        if p.modalities.speech:
            self.speak(c, t_s + (EARCON_LEAD_S if earcon_played else 0.0), not out_now)

    def speak_now(self, c: Cue, t_s: float, first: bool = False) -> None:
        """Synthesise and mix `c.text` at t_s (blocking; cached per phrase); `first`: this
        speech is the cue's first output."""
        p = self.p
        spoken = self.sounds.add_speech(t_s, c.text, p.speech_rate_wpm, p.voice, p.speech_gain_db)
        if first and spoken > 0 and self.on_output is not None:
            self.on_output(c)
        elif first and spoken == 0 and self.on_silent is not None:
            self.on_silent(c, "no speech engine")

    def frame(self, scene: Scene, t_s: float) -> None:
        """The continuous sonification for one frame's scene (rate-limited by itself)."""
        p = self.p
        if not (p.modalities.sound and scene.ok) or t_s < self._next_tone:
            return
        b = scene.best_bearing_deg
        ob = scene.nearest("obstacle")
        if ob is not None and ob.distance_m < p.warn_m:
            self.sounds.add_mono(t_s, tone(1200.0, 0.05, "beep"), ob.bearing_deg, -6.0)
            self._next_tone = t_s + max(0.12, 0.15 * ob.distance_m)
        elif b is not None:
            free = float(scene.free_m[int(np.abs(scene.bearings_deg - b).argmin())])
            share = min(1.0, free / 6.0)
            pitch = p.pitch_max_hz - (p.pitch_max_hz - p.pitch_min_hz) * share
            self.sounds.add_mono(t_s, tone(pitch, 0.08), b, -10.0)
            self._next_tone = t_s + 0.3 + 0.15 * free


class SpeechThread:
    """Synthesises speech off the caller's thread, then mixes it (for the live loop).

    The live loop synthesises the fixed phrases (stop, lost, directions) before a walk, so most
    cues find their speech cached: such a cue, with no other speech queued or being made, is
    mixed at once on the caller's thread, without waiting for this thread to wake. When a newer
    cue is already waiting, the speech of a cue that has sounded otherwise (its earcon or
    pulse) is skipped: stale speech is worse than none.
    """

    def __init__(self, renderer: CueRenderer) -> None:
        self.r = renderer
        self._q: queue.Queue[tuple[Cue, float, bool] | None] = queue.Queue()
        self._thread = threading.Thread(target=self._run, name="speech", daemon=True)
        self._lock = threading.Lock()
        self._pending = 0  # cues handed to the thread and not yet spoken or skipped
        self.errors: list[str] = []
        renderer.speak = self.submit
        self._thread.start()

    def submit(self, c: Cue, t_s: float, first: bool = False) -> None:
        p = self.r.p
        with self._lock:
            if self._pending == 0 and speech_ready(c.text, p.speech_rate_wpm, p.voice):
                self._speak(c, t_s, first)  # nothing before it: in order, and no hand-off
                return
            self._pending += 1
        self._q.put((c, t_s, first))

    def _speak(self, c: Cue, t_s: float, first: bool) -> None:
        try:
            self.r.speak_now(c, t_s, first)
        except Exception as exc:  # never let speech take the loop down
            self.errors.append(f"speech: {exc}")

    def _run(self) -> None:
        while True:
            item = self._q.get()
            if item is None:
                return
            c, t_s, first = item
            # a newer cue is waiting and this one already sounded: skip it, not late
            if self._q.empty() or first:
                self._speak(c, t_s, first)
            with self._lock:
                self._pending -= 1

    def close(self, timeout_s: float = 2.0) -> None:
        self._q.put(None)
        self._thread.join(timeout_s)
