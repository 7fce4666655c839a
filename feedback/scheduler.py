"""Cue scheduling: what to say or sound, when, and what to keep quiet about.

Priorities: stop / imminent obstacle (and perception lost) > drop-off and curb > an obstacle
ahead > direction > info, so a drop-off seen while an obstacle warning is still being spoken
cuts in. Each kind has a minimum interval (from the profile) and hysteresis: a warning fires
when a hazard comes within `warn_m` and re-arms only when it has moved beyond
`warn_m + rearm_m` or been gone for a while, so a curb seen flickering at 2.9-3.1 m is
announced once. Speech never overlaps: while a spoken cue is playing, lower-priority cues wait
(and are dropped if stale); a higher-priority cue interrupts. States: starting, guiding,
warning, stopped, perception lost. Losing perception (no scene for `lost_after_s`) produces
one `lost` cue; regaining it an `info` cue.
"""

from __future__ import annotations

import enum
import functools
import json
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Literal, get_args

from feedback.planner import Hazard, Scene, nearest_hazard
from feedback.profile import FeedbackProfile

#: What a `lost` cue says when the cause is not known more precisely.
LOST = "perception lost, stop and wait"
#: The kinds of cue a walker hears, most urgent first in PRIORITY.
CueKind = Literal["direction", "curb", "dropoff", "obstacle", "stop", "lost", "info"]
KINDS: tuple[CueKind, ...] = get_args(CueKind)
PRIORITY: dict[CueKind, int] = {
    "stop": 0,
    "lost": 0,
    "dropoff": 1,
    "curb": 1,
    "obstacle": 2,
    "direction": 3,
    "info": 4,
}


class State(enum.Enum):
    STARTING = "starting"
    GUIDING = "guiding"
    WARNING = "warning"
    STOPPED = "stopped"
    LOST = "lost"


@dataclass
class Cue:
    """One cue event; the timeline is these as JSON lines."""

    t_s: float
    frame: int
    kind: CueKind
    bearing_deg: float | None
    distance_m: float | None
    text: str
    priority: int
    interrupt: bool = False

    def to_json(self) -> str:
        d = asdict(self)
        for k in ("bearing_deg", "distance_m"):
            if d[k] is not None:
                d[k] = round(d[k], 2)
        d["t_s"] = round(d["t_s"], 3)
        return json.dumps(d)


def direction_words(bearing_deg: float, style: str) -> str:
    """Spoken direction: clock face, degrees or left/right."""
    b = bearing_deg
    if style == "clock":
        hour = round(b / 30.0) % 12 or 12
        return "straight ahead" if hour == 12 else f"at {hour} o'clock"
    if style == "degrees":
        if abs(b) < 3:
            return "straight ahead"
        return f"{abs(round(b))} degrees {'right' if b > 0 else 'left'}"
    if abs(b) < 8:
        return "straight ahead"
    side = "right" if b > 0 else "left"
    return f"slightly {side}" if abs(b) < 25 else f"bear {side}"


class Scheduler:
    """Turns scenes into cues for one profile."""

    def __init__(
        self,
        profile: FeedbackProfile,
        lost_after_s: float = 0.3,
        rearm_m: float = 0.75,
        forget_s: float = 1.5,
        confirm: tuple[int, float] = (3, 0.5),
    ) -> None:
        """confirm: a curb or drop-off is warned only once seen within warn_m in this many
        frames within this many seconds (stereo noise makes one-frame phantom steps; a real
        edge is seen frame after frame, so this costs a few centimetres of lead)."""
        self.p = profile
        self.confirm_n, self.confirm_s = confirm
        self._sightings: dict[str, list[float]] = {"curb": [], "dropoff": []}
        self.lost_after_s = lost_after_s
        self.rearm_m = rearm_m
        self.forget_s = forget_s
        self.state = State.STARTING
        self.last_cue: Cue | None = None
        self._last_time: dict[str, float] = {}
        self._armed: dict[str, bool] = {k: True for k in ("curb", "dropoff", "obstacle", "stop")}
        self._last_seen: dict[str, float] = {}
        self._speech_until = -1.0
        self._last_scene_t: float | None = None
        self._first_t: float | None = None
        self._fail_t: float | None = None  # the first failed frame since the last good scene
        self._last_bearing: float | None = None

    def _speech_s(self, text: str) -> float:
        return 0.3 + len(text.split()) * 60.0 / self.p.speech_rate_wpm

    def _emit(
        self,
        out: list[Cue],
        t: float,
        frame: int,
        kind: CueKind,
        bearing: float | None,
        distance: float | None,
        text: str,
        priority: int | None = None,
    ) -> bool:
        """Say a cue unless it would overlap a cue still being spoken that it does not outrank;
        False when held back, so the caller keeps it armed and it comes once it is due again."""
        prio = PRIORITY[kind] if priority is None else priority
        busy = t < self._speech_until
        last = self.last_cue
        # a more urgent cue interrupts; so does a top-priority cue of another kind ("back" after "lost")
        interrupt = (
            busy
            and last is not None
            and (prio < last.priority or (prio == 0 and kind != last.kind))
        )
        if busy and not interrupt:
            return False  # no overlapping speech
        cue = Cue(t, frame, kind, bearing, distance, text, prio, interrupt)
        out.append(cue)
        self.last_cue = cue
        self._last_time[kind] = t
        self._speech_until = t + self._speech_s(text)
        return True

    def _due(self, kind: str, t: float, interval: float) -> bool:
        return t - self._last_time.get(kind, -1e9) >= interval

    def repeat_last(self, t_s: float, frame: int) -> Cue | None:
        """The last cue again (a button for the pedestrian)."""
        if self.last_cue is None:
            return None
        c = self.last_cue
        return Cue(t_s, frame, c.kind, c.bearing_deg, c.distance_m, c.text, c.priority, True)

    def alert(self, t_s: float, frame: int, kind: CueKind, text: str) -> Cue:
        """A top-priority cue from outside perception (the audio device lost or back).

        It interrupts whatever is playing and is never held back by rate limits.
        """
        out: list[Cue] = []
        self._speech_until = -1.0
        self._emit(out, t_s, frame, kind, None, None, text, priority=PRIORITY["lost"])
        return out[0]

    def _warn(
        self,
        out: list[Cue],
        t_s: float,
        frame: int,
        nearest: Callable[[str], Hazard | None],
        rearm: bool = True,
    ) -> bool:
        """Curb, drop-off and obstacle warnings for one frame's hazards; True if any.
        rearm: this frame may re-arm a warning (full frames; depth-only ones, which see no
        curb class, only keep a hazard 'seen', so they can warn earlier but never twice)."""
        p = self.p
        warned = False
        warn_kinds: tuple[tuple[CueKind, str], ...] = (
            ("dropoff", "drop-off"),
            ("curb", "curb"),
            ("obstacle", "obstacle"),
        )
        for kind, word in warn_kinds:
            hz = nearest(kind) or (nearest("step") if kind == "curb" else None)
            if hz is not None:
                self._last_seen[kind] = t_s
            if rearm and (
                (hz is not None and hz.distance_m > p.warn_m + self.rearm_m)
                or (hz is None and t_s - self._last_seen.get(kind, -1e9) > self.forget_s)
            ):
                self._armed[kind] = True
            confirmed = True
            if kind in self._sightings:
                seen = self._sightings[kind]
                if hz is not None and hz.distance_m <= p.warn_m and t_s not in seen:
                    seen.append(t_s)  # once per frame (its depth-only check has its time too)
                seen[:] = [x for x in seen if t_s - x <= self.confirm_s]
                confirmed = len(seen) >= self.confirm_n
            if (
                hz is not None
                and hz.distance_m <= p.warn_m
                and confirmed
                and self._armed[kind]
                and self._due(kind, t_s, p.intervals.warning_s)
            ):
                text = (
                    word
                    if p.verbosity < 2
                    else f"{word}, {hz.distance_m:.0f} metres"
                    if hz.distance_m >= 1.5
                    else f"{word}, close"
                )
                if p.verbosity >= 1:
                    text += ", " + direction_words(hz.bearing_deg, p.direction_style)
                # held back while another cue is spoken, it stays armed and comes when due
                if self._emit(out, t_s, frame, kind, hz.bearing_deg, hz.distance_m, text):
                    self._armed[kind] = False
                    warned = True
        return warned

    def update_hazards(self, t_s: float, frame: int, hazards: list[Hazard]) -> list[Cue]:
        """Cues for a new frame before (or without) the model's result, from its depth-only hazards
        (`planner.depth_hazards`): `stop` for an obstacle closer than stop_m, and the same
        warnings (sharing their arming, confirmation and rate limits with full frames; only
        full frames re-arm). Nothing while perception is lost; no directions (there is no free
        space without the segmentation), and it never ends a stop: only a full frame does.
        """
        out: list[Cue] = []
        if self.state in (State.LOST, State.STARTING):
            return out
        ob = nearest_hazard(hazards, "obstacle")
        if ob is not None and ob.distance_m < self.p.stop_m:
            self._stop(out, t_s, frame, ob)
            return out
        nearest = functools.partial(nearest_hazard, hazards)
        if self.state is not State.STOPPED and self._warn(out, t_s, frame, nearest, rearm=False):
            self.state = State.WARNING
        return out

    def _stop(self, out: list[Cue], t_s: float, frame: int, ob: Hazard | None) -> None:
        """`stop` (once until the way is clear again), for an obstacle or no safe path."""
        if self._armed["stop"]:
            bearing, dist = (ob.bearing_deg, ob.distance_m) if ob is not None else (None, None)
            if self._emit(out, t_s, frame, "stop", bearing, dist, "stop"):
                self._armed["stop"] = False
        self.state = State.STOPPED

    def update(
        self,
        t_s: float,
        frame: int,
        scene: Scene | None,
        lost_text: str = LOST,
        stalled: bool = False,
    ) -> list[Cue]:
        """Cues for one frame; `scene` None (or not ok) means perception failed for it.

        lost_text: what the `lost` cue says if this failure is the one that crosses
        `lost_after_s` (the live loop names the cause: camera, model, depth).
        A frame that failed is `lost` once frames have failed for `lost_after_s` in a row: one
        failed frame after a slow model call (a long gap since the last good scene) is not.
        `stalled`: no frame came at all (the live loop's watchdog, which has waited itself):
        `lost` once the last good scene is `lost_after_s` old.
        """
        out: list[Cue] = []
        p = self.p
        if self._first_t is None:
            self._first_t = t_s
        if scene is None or not scene.ok:
            last = self._last_scene_t if self._last_scene_t is not None else self._first_t
            if self._fail_t is None:
                self._fail_t = t_s
            since = t_s - (last if stalled else max(last, self._fail_t))
            if self.state is not State.LOST and since >= self.lost_after_s:
                self.state = State.LOST
                self._speech_until = -1.0  # this one interrupts whatever was playing
                self._emit(out, t_s, frame, "lost", None, None, lost_text)
            return out
        self._fail_t = None
        if self.state is State.LOST:
            # as urgent as "lost": the pedestrian was told to stop and wait
            self._emit(
                out, t_s, frame, "info", None, None, "perception back", priority=PRIORITY["lost"]
            )
        self._last_scene_t = t_s
        ob = scene.nearest("obstacle")
        if (ob is not None and ob.distance_m < p.stop_m) or scene.no_safe_path:
            self._stop(out, t_s, frame, ob)
            return out
        self._armed["stop"] = True
        if self._warn(out, t_s, frame, scene.nearest):
            self.state = State.WARNING
            return out
        self.state = State.GUIDING
        b = scene.best_bearing_deg
        if (
            b is not None
            and p.verbosity >= 1
            and self._due("direction", t_s, p.intervals.direction_s)
        ):
            changed = self._last_bearing is None or abs(b - self._last_bearing) >= 15.0
            if changed or p.verbosity >= 3:
                free = float(scene.free_m[int(abs(scene.bearings_deg - b).argmin())])
                words = direction_words(b, p.direction_style)
                if self._emit(out, t_s, frame, "direction", b, free, words):
                    self._last_bearing = b
        if (
            b is not None
            and p.verbosity >= 3
            and not out
            and self._due("info", t_s, p.intervals.info_s)
        ):
            # what the way ahead is, every info_s while nothing else is said
            free = float(scene.free_m[int(abs(scene.bearings_deg - b).argmin())])
            what = "road" if scene.road_share >= 0.5 else "way"
            self._emit(out, t_s, frame, "info", b, free, f"{what} ahead, {free:.0f} metres free")
        return out
