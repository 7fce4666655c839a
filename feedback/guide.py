"""One guidance step, the same in the live loop, `assist profile try` and the feedback benchmark.

`RoleMasks` are what the planner needs from perception: the walkable, curb, obstacle, road and
painted-crossing pixels of a frame, made from a segmentation (`from_segmentation`, the model's
output) or from a walk's ground-truth labels (`from_labels`). `Guide.step` takes a frame and its
masks (or None when perception failed for it, with the reason a `lost` cue would give) and runs
the planner (`plan`, with the IMU's gravity while `GravityCheck` trusts it), the bearing
`Tracker` and the cue `Scheduler`: the scene and the new cues come back; rendering them is the
caller's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from devices.frame import Frame
from devices.labels import LabelSet
from feedback.planner import DepthNoise, GravityCheck, Scene, Tracker, plan
from feedback.profile import FeedbackProfile
from feedback.scheduler import LOST, Cue, Scheduler


@dataclass
class RoleMasks:
    """Bool HxW masks of one frame, in the planner's terms."""

    traversable: np.ndarray
    curb: np.ndarray
    obstacle: np.ndarray
    road: np.ndarray
    crossing: np.ndarray | None = None  # None: the label set has no crosswalk class

    @classmethod
    def from_segmentation(cls, seg: Any) -> RoleMasks:
        """From `assist.runtime.Segmentation` (or anything with its masks, classes, labels)."""
        road, crossing = _named(seg.classes, seg.labels)
        return cls(seg.traversable, seg.curb, seg.obstacle, road, crossing)

    @classmethod
    def from_labels(cls, ids: np.ndarray, labels: LabelSet) -> RoleMasks:
        """From a class-id image of label set `labels` (a walk's ground truth)."""
        role = {r: np.isin(ids, labels.role_ids(r)) for r in ("traversable", "curb", "obstacle")}
        road, crossing = _named(ids, labels)
        return cls(role["traversable"], role["curb"], role["obstacle"], road, crossing)


def _named(ids: np.ndarray, labels: LabelSet) -> tuple[np.ndarray, np.ndarray | None]:
    """The road mask, and the crosswalk mask where the label set has that class."""
    names = {c.name: c.id for c in labels.classes}
    road = np.isin(ids, [names["road"]] if "road" in names else [])
    return road, (ids == names["crosswalk"]) if "crosswalk" in names else None


class Guide:
    """Frames and masks -> scenes and cues for one walker's profile.

    `distrust` holds, once, the reason gravity stopped being trusted (the caller says it)."""

    def __init__(self, profile: FeedbackProfile, scheduler: Scheduler | None = None) -> None:
        self.scheduler = scheduler or Scheduler(profile)
        self.tracker = Tracker()
        self.gravity = GravityCheck()
        self.distrust: str | None = None

    def plan(self, frame: Frame, masks: RoleMasks) -> Scene:
        """The planner's scene of a frame (bearing smoothed by the tracker)."""
        f = self.gravity.apply(frame)
        scene = plan(
            f.depth,
            f.intrinsics,
            masks.traversable,
            masks.curb,
            masks.obstacle,
            masks.road,
            f.imu.gravity if f.imu else None,
            noise=DepthNoise.from_meta(f.meta),
            crossing=masks.crossing,
        )
        why = self.gravity.update(scene)
        if why is not None:
            self.distrust = why
        if scene.ok:
            scene.best_bearing_deg = self.tracker.update(scene)
        return scene

    def step(
        self, t_s: float, frame: Frame, masks: RoleMasks | None, lost: str = LOST
    ) -> tuple[Scene | None, list[Cue]]:
        """One frame at session time `t_s`: its scene (None without masks) and the new cues.
        A frame without masks, or whose scene found no ground, counts towards `lost`."""
        scene = self.plan(frame, masks) if masks is not None else None
        return scene, self.schedule(t_s, frame.index, scene, lost)

    def schedule(self, t_s: float, index: int, scene: Scene | None, lost: str = LOST) -> list[Cue]:
        """The cues of a planned frame (the second half of `step`, timed apart by the live loop);
        a scene that found no ground counts as none."""
        return self.scheduler.update(
            t_s, index, scene if scene is not None and scene.ok else None, lost
        )
