"""The guidance stage: each segmented frame planned, scheduled and rendered; each new frame's
depth checked at once; the watchdog's `lost` cue; the repeat button.

- A frame with a segmentation is planned (`feedback.guide.Guide`: ground, free space, hazards)
  and its cues scheduled and rendered: earcons, sonification and haptics at once, speech on its
  own thread. A frame without depth is "no depth, stop and wait", unless the camera has no depth
  at all (RGB-only glasses with a mount and gravity): then the ground plane gives the depth of
  the pixels segmented as walkable or curb (`RGB_ONLY_NOTICE`, said once).
- Every new frame's depth alone is checked against the last full frame's ground plane (if under
  `depth_plane_max_age_s` old): a close obstacle or a drop-off is cued within a few ms of
  capture, whatever the model's pace (`feedback.planner.depth_hazards`).
- Guidance first: a cue goes to the walker, then to `cues.jsonl`; a log that fails (a full
  disk) stops that output only.
- Glass-to-cue is timed from each frame's capture stamp to the first output of its first cue.
"""

from __future__ import annotations

import dataclasses
import functools
import threading
from typing import IO, Any

import numpy as np

from app.live.config import RunOptions
from app.live.health import Channels
from app.live.queues import DropQueue, Job
from app.live.report import Report
from app.live.supervisor import Supervisor
from app.live.watchdog import Watchdog
from assist.ground import Plane
from devices.clock import Clock
from devices.frame import Frame, Intrinsics
from feedback.guide import Guide, RoleMasks
from feedback.planner import DepthNoise, Scene, depth_hazards, ground_depth
from feedback.render import CueRenderer
from feedback.scheduler import LOST, Cue, CueKind, Scheduler

#: Said once when a camera without depth (RGB-only glasses) is guided from segmentation alone.
RGB_ONLY_NOTICE = (
    "RGB only: guiding from the segmentation on the ground plane (mounting height and gravity); "
    "obstacles are not detected without depth"
)

MAX_STAMPS = 512  # capture stamps kept for glass-to-cue (the latest frames')


class Stamps:
    """Capture stamps of the latest `MAX_STAMPS` frames, for their cues' glass-to-cue (the
    depth-only checks note frames the model skips, so more come than are planned)."""

    def __init__(self, lock: threading.Lock) -> None:
        self._lock = lock
        self._cap_of: dict[int, float] = {}

    def note(self, index: int, cap: float) -> None:
        with self._lock:
            self._cap_of[index] = cap
            while len(self._cap_of) > MAX_STAMPS:  # insertion order: the oldest first
                del self._cap_of[next(iter(self._cap_of))]

    def get(self, index: int) -> float | None:
        with self._lock:
            return self._cap_of.get(index)

    def __len__(self) -> int:
        return len(self._cap_of)


class Guidance:
    """What the walker is told, frame by frame and tick by tick."""

    def __init__(
        self,
        opts: RunOptions,
        report: Report,
        channels: Channels,
        overlay: DropQueue[tuple[Job, Scene | None, str, str]],
        cues_file: IO[str],
    ) -> None:
        self.o = opts
        self.p = opts.profile
        self.config = opts.config
        self.clock: Clock = opts.clock
        self.report = report
        self.overlay = overlay
        self.cues_file = cues_file
        self.cues: list[Cue] = []
        self.guide = Guide(self.p, Scheduler(self.p, lost_after_s=self.config.watchdog.stall_s))
        self.sched = self.guide.scheduler
        self.renderer = CueRenderer(
            self.p,
            channels.sounds,
            channels.haptics,
            on_output=self._cue_out,
            on_silent=self._cue_silent,
        )
        channels.attach(self.renderer)
        self.t_session = 0.0  # the session's time (cues' t_s), as far as guidance has got
        self.last_index = -1  # the latest planned frame
        self.last_good_wall: float | None = None  # when the last usable scene came (clock)
        self.last_good_t = 0.0  # and its session time
        self.last_plane: Plane | None = None  # its ground plane
        self.last_painted: np.ndarray | None = None  # and its painted-crossing cells
        self.caption, self.caption_until = "", -1.0
        self.stamps = Stamps(report.lock)  # frame index -> capture stamp (recent frames)
        self._tick_cues: set[int] = set()  # cues the watchdog made, with no frame of their own
        self._depth_cues: set[int] = set()  # cues of the depth-only check, made before the model

    def session_now(self) -> float:
        """Session time now: wall time since the start, or (`--fast`) the walk's time."""
        if self.o.fast:
            return self.t_session
        return self.clock.now() - self.report.t_start

    # -- per frame -------------------------------------------------------------------------

    def frame(self, job: Job, now: float, watch: Watchdog) -> list[Cue]:
        """Plan, schedule and render one segmented (or failed) frame; its new cues."""
        assert job.frame is not None and job.cap is not None
        f, o, report = job.frame, self.o, self.report
        t = max(job.t_s, self.t_session) if o.fast else job.t_s
        self.t_session = t
        self.last_index = f.index
        self.stamps.note(f.index, job.cap)
        fb0 = self.clock.now()
        why = job.error and "vision stopped, stop and wait"
        scene: Scene | None = None
        if job.seg is not None:
            scene, why = self._plan(f, job.seg, why)
        plan1 = self.clock.now()
        watch.frame_why = why or None
        new = self.guide.schedule(t, f.index, scene, why or LOST)
        if scene is not None and scene.ok:
            self.last_good_wall, self.last_good_t = now, t
            self.last_plane = scene.plane
            self.last_painted = scene.painted
        # sounds go out now: at the frame's time for --fast replay, else the wall's
        t_out = t if o.fast else self.session_now()
        for c in new:
            self.render(c, t_out)
            self.caption, self.caption_until = c.text, t + 2.0
        if scene is not None:
            self.renderer.frame(scene, t_out)
        fb1 = self.clock.now()
        st = report.stages
        st.add("queue_wait", job.seg0 - job.cap)
        st.add("model", job.seg1 - job.seg0)
        st.add("handoff", fb0 - job.seg1)
        st.add("plan", plan1 - fb0)
        st.add("schedule_render", fb1 - plan1)
        st.add("glass_to_feedback", fb1 - job.cap)
        report.counts["processed"] += 1
        if o.video or o.record or o.show:
            caption = self.caption if t < self.caption_until else ""
            self.overlay.put((job, scene, caption, self.sched.state.value))
        return new

    def _plan(self, f: Frame, seg: Any, why: str | None) -> tuple[Scene | None, str | None]:
        """The frame's scene (None: no depth), and why there is none."""
        report = self.report
        if isinstance(f.meta.get("gravity"), str):  # no or assumed IMU
            report.notice(f"gravity: {f.meta['gravity']}")
        valid = float(np.isfinite(f.depth[::4, ::4]).mean())
        if valid < self.config.min_depth_valid:
            rgb_only = rgb_only_ground(f, seg)
            if rgb_only is None:
                report.counts["no_depth_frames"] += 1
                return None, "no depth, stop and wait"
            f = rgb_only
            report.counts["rgb_only_frames"] += 1
            report.notice(RGB_ONLY_NOTICE)
        scene = self.guide.plan(f, RoleMasks.from_segmentation(seg))
        if self.guide.distrust is not None:
            report.counts["gravity_distrusted"] += 1
            report.event("warning", "imu", self.guide.distrust)
            report.notice(f"gravity: {self.guide.distrust}")
            self.guide.distrust = None
        return scene, why

    def depth_check(self, job: Job, now: float) -> None:
        """Depth-only hazards of a new frame (newer than the last fully planned one) against
        the last ground plane, if that is recent."""
        plane, since = self.last_plane, self.last_good_wall
        f = job.frame
        if plane is None or since is None or f is None or job.cap is None:
            return
        if f.index <= self.last_index or now - since > self.config.depth_plane_max_age_s:
            return
        f = self.guide.gravity.apply(f)
        counts = self.report.counts
        hazards = depth_hazards(
            f.depth,
            f.intrinsics,
            plane,
            f.imu.gravity if f.imu else None,
            noise=DepthNoise.from_meta(f.meta),
            painted=self.last_painted,
        )
        counts["depth_checks"] += 1
        self.stamps.note(f.index, job.cap)
        for c in self.sched.update_hazards(job.t_s, f.index, hazards):
            counts["depth_cues"] += 1
            self._depth_cues.add(id(c))
            self.render(c, self.session_now())
        self.report.stages.add("depth_check", self.clock.now() - job.cap)

    # -- per tick --------------------------------------------------------------------------

    def lost(self, now: float, stalled_since: float, why: str) -> None:
        """The watchdog's `lost` cue (the scheduler says it once, and again only after
        `perception back`), timed from the last usable scene."""
        o = self.o
        if o.fast:
            t_tick = max(self.t_session, self.last_good_t + (now - stalled_since))
            self.t_session = t_tick
        else:
            t_tick = now - self.report.t_start
        for c in self.sched.update(t_tick, self.last_index, None, why, stalled=True):
            self._tick_cues.add(id(c))  # a cue with no frame of its own
            self.report.lost_delays.append(
                {
                    "t_s": round(c.t_s, 3),
                    "text": c.text,
                    "after_last_scene_ms": round((now - stalled_since) * 1000.0, 1),
                }
            )
            self.render(c, t_tick)
            self.caption, self.caption_until = c.text, t_tick + 2.0

    def alert(self, kind: CueKind, text: str) -> None:
        """A cue about the run itself (a device lost or back), said now."""
        c = self.sched.alert(self.session_now(), self.last_index, kind, text)
        self.render(c, c.t_s)

    def repeat(self) -> None:
        """The pedestrian asked to hear the last cue again."""
        again = self.sched.repeat_last(self.session_now(), self.last_index)
        if again is not None:
            self.report.counts["repeats"] += 1
            self.render(again, again.t_s)

    # -- rendering -------------------------------------------------------------------------

    def render(self, c: Cue, t: float) -> None:
        """Guidance first: the cue goes to the walker, then to the log (a log that fails, a
        full disk say, stops that output only)."""
        report = self.report
        self.cues.append(c)
        report.counts[f"cue_{c.kind}"] += 1
        try:
            self.renderer.cue(c, t)
        except Exception as exc:
            report.event("error", "render", f"{c.kind} cue: {exc}")
        if "cues.jsonl" not in report.failed_outputs:
            try:
                self.cues_file.write(c.to_json() + "\n")
                self.cues_file.flush()
            except OSError as exc:
                report.output_failed("cues.jsonl", exc)

    def close(self) -> None:
        try:
            self.cues_file.close()
        except OSError as exc:
            self.report.output_failed("cues.jsonl", exc)

    def _cue_out(self, cue: Cue) -> None:
        """The renderer handed `cue`'s first sound or pulse to an output: glass-to-cue.

        Called once per cue (the renderer reports only the first output), possibly from the
        speech thread; cues the watchdog made have no frame of their own and are not timed.
        """
        now = self.clock.now()
        cap = self.stamps.get(cue.frame)
        if cap is not None and cue.kind != "lost" and id(cue) not in self._tick_cues:
            path = "depth_check" if id(cue) in self._depth_cues else "model"
            self.report.cue_timed((now - cap) * 1000.0, path)

    def _cue_silent(self, cue: Cue, why: str) -> None:
        """A cue reached no output (`CueRenderer.on_silent`): logged and counted, not timed."""
        self.report.counts["undelivered_cues"] += 1
        self.report.event("warning", "output", f"{cue.kind} cue '{cue.text}' not delivered ({why})")


def watch_tick(
    guidance: Guidance, watch: Watchdog, sup: Supervisor, now: float, t_start: float, busy: bool
) -> None:
    """The watchdog's part of each tick: nothing usable for its limit is said as `lost`,
    naming the cause (`busy`: a result just came, planned before anything is judged)."""
    model = sup.call("model")
    stalled_since = watch.stalled_since(
        now, guidance.last_good_wall, t_start, guidance.last_index >= 0, model is not None
    )
    if now - stalled_since >= watch.limit_s(now, model) and not busy:
        guidance.lost(now, stalled_since, watch.why(now, model is not None))


@functools.lru_cache(maxsize=4)
def _ground_depth(K: Intrinsics, gravity: tuple[float, ...], height_m: float) -> np.ndarray:
    """planner.ground_depth, once per camera, gravity (to 1e-4) and height: an RGB-only camera
    assumes one gravity for the whole walk, so it is not recomputed every frame."""
    out = ground_depth(K, np.array(gravity), height_m)
    out.flags.writeable = False
    return out


def rgb_only_ground(f: Frame, seg: Any) -> Frame | None:
    """A frame from a camera without depth (meta "degraded" with a mount and gravity), its
    depth made from the ground plane for the pixels segmented as walkable or curb: the planner
    then finds the walkable bearing and the curbs of the curb class; everything else stays
    unseen, so obstacles end the free space where they hide the ground, but are not detected."""
    mount = f.meta.get("mount")
    if not (f.meta.get("degraded") and isinstance(mount, dict) and f.imu is not None):
        return None
    g = tuple(round(float(v), 4) for v in f.imu.gravity)
    ground = _ground_depth(f.intrinsics, g, float(mount["height_m"]))
    depth = np.where(seg.traversable | seg.curb, ground, np.float32(np.nan)).astype(np.float32)
    return dataclasses.replace(f, depth=depth)
