"""The one guidance step: role masks from labels or a segmentation, plan, track, schedule."""

import numpy as np

from config import SAMPLE_WALK
from devices.labels import load_label_set
from devices.walk import Walk
from feedback.guide import Guide, RoleMasks
from feedback.planner import Tracker, plan
from feedback.profile import load_feedback_profile
from feedback.scheduler import Scheduler


class Seg:
    """What a segmentation hands on: masks by role, the class map and its label set."""

    def __init__(self, ids: np.ndarray) -> None:
        labels = load_label_set("assist")
        self.labels, self.classes = labels, ids
        for r in ("traversable", "curb", "obstacle"):
            setattr(self, r, np.isin(ids, labels.role_ids(r)))


def test_masks_from_labels_and_from_a_segmentation_agree() -> None:
    ids = Walk.open(SAMPLE_WALK).frame(10).labels
    assert ids is not None
    a = RoleMasks.from_labels(ids, load_label_set("assist"))
    b = RoleMasks.from_segmentation(Seg(ids))
    for k in ("traversable", "curb", "obstacle", "road", "crossing"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    assert a.crossing is not None and np.array_equal(a.crossing, ids == 3)  # the crosswalk id
    assert a.road.any() or a.traversable.any()


def test_a_walk_guided_step_by_step_says_what_plan_track_schedule_say() -> None:
    walk, labels = Walk.open(SAMPLE_WALK), load_label_set("assist")
    profile = load_feedback_profile("default")
    guide = Guide(profile)
    sched, tracker = Scheduler(profile), Tracker()
    for k in range(60):
        f = walk.frame(k)
        assert f.labels is not None
        m = RoleMasks.from_labels(f.labels, labels)
        t = k / walk.meta.fps
        scene, cues = guide.step(t, f, m)
        ref = plan(
            f.depth,
            f.intrinsics,
            m.traversable,
            m.curb,
            m.obstacle,
            m.road,
            f.imu.gravity if f.imu else None,
            crossing=m.crossing,
        )
        if ref.ok:
            ref.best_bearing_deg = tracker.update(ref)
        assert scene is not None and scene.best_bearing_deg == ref.best_bearing_deg
        assert [c.text for c in cues] == [c.text for c in sched.update(t, k, ref)]
    t_fail = 60 / walk.meta.fps + 1.0
    _, first = guide.step(t_fail, walk.frame(60), None, "camera lost, stop and wait")
    _, lost = guide.step(t_fail + 0.4, walk.frame(61), None, "camera lost, stop and wait")
    assert first == [] and [c.text for c in lost] == ["camera lost, stop and wait"]
