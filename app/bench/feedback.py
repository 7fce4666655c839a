"""`assist bench --suite feedback`: the planner and cue scheduler against synthetic ground truth.

Synthetic walks know every height step on the route (curbs, drop-offs, steps, each at a route
distance) and the walker's route, so for each walk (seeds x camera profiles) it measures:
- warnings: an approach to a curb or drop-off is warned in time when a curb/drop-off/step cue
  came while the walker was at least 2.0 m before it (and at most warn_m + 2 m);
- false warnings per minute: curb/drop-off cues with no route hazard within warn_m + 1 m ahead
  and no height edge of the world (the true walking surface changing by 6 cm or more) within
  0.6 m of the warned distance along the warned bearing: an edge the route turns away from
  before reaching it (a sidewalk's far side) is real. The route-only count is reported too;
- direction error: the planner's tracked bearing against the route's own direction 3 m ahead
  (the ground-truth free path), median over frames where the planner found ground;
- time: planner + scheduler per frame (ms), from the masks and depth to the cues.
Masks come from the ground-truth labels, so this measures the feedback stage alone; with a
segmenter (`--masks model`) they come from the model run on each frame's colour image instead,
so the figures measure perception and feedback together (the time stays the planner and
scheduler's; the model's own time per frame is reported beside it). With `stereo`, depth comes
from the side-by-side stereo backend instead of the camera's depth model: each walk's stereo
pair is rendered to a lossless side-by-side video with its calibration and played through
`devices/sbs.py` (rectification, OpenCV matching); the planner gets that backend's frames
(its depth, no IMU gravity, as on a ZED without its SDK) with the left eye's true labels.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import statistics
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from tqdm import tqdm

from app.bench.stats import pct
from devices.frame import Frame
from devices.labels import load_label_set
from devices.synthetic.camera import SyntheticCamera
from devices.walk import Walk
from feedback.guide import Guide, RoleMasks
from feedback.profile import load_feedback_profile

if TYPE_CHECKING:
    from assist.runtime import Segmenter

WARN_KINDS = ("curb", "dropoff")


@dataclass
class WalkResult:
    profile: str
    seed: int
    approaches: int
    warned: int
    false_warnings: int
    minutes: float
    direction_errors: list[float]
    ms: list[float]
    false_route_only: int = 0  # counted against the route's hazards alone
    model_ms: list[float] = field(default_factory=list)  # segmentation per frame, model masks


def _edge_there(
    cam: SyntheticCamera,
    pose: np.ndarray,
    bearing_deg: float | None,
    distance_m: float | None,
    within_m: float = 0.6,
    edge_m: float = 0.06,
) -> bool:
    """Whether the world's true walking surface has a height edge where a cue points."""
    world = cam.world
    if world is None or bearing_deg is None or distance_m is None:
        return False
    fwd = pose[:2, 2] / max(float(np.linalg.norm(pose[:2, 2])), 1e-9)
    a = math.radians(-bearing_deg)  # bearings are positive to the right (clockwise)
    d = np.array(
        [fwd[0] * math.cos(a) - fwd[1] * math.sin(a), fwd[0] * math.sin(a) + fwd[1] * math.cos(a)]
    )
    r = np.arange(max(0.0, distance_m - within_m), distance_m + within_m, 0.05)
    xy = pose[:2, 3][None] + r[:, None] * d[None]
    z = world.ground_z(xy[:, 0], xy[:, 1])
    return bool(len(z) and float(z.max() - z.min()) >= edge_m)


def _route_bearing(
    cam: SyntheticCamera, pose: np.ndarray, s_m: float, ahead_m: float = 3.0
) -> float | None:
    route = cam.route
    assert route is not None
    k = min(int((s_m + ahead_m) / 0.02), len(route.xy) - 1)
    target = route.xy[k] - pose[:2, 3]
    fwd = pose[:2, 2]  # the optical axis projected on the ground
    if np.linalg.norm(fwd) < 1e-6 or np.linalg.norm(target) < 0.5:
        return None
    ang = math.atan2(fwd[0] * target[1] - fwd[1] * target[0], fwd @ target)
    return -math.degrees(ang)  # positive = to the right, like the planner's bearings


def _masks(f: Any, segmenter: Segmenter | None) -> tuple[RoleMasks, float | None]:
    """A frame's role masks: from its labels, or from the segmenter (with its latency, ms)."""
    if segmenter is None:
        assert f.labels is not None
        return RoleMasks.from_labels(f.labels, load_label_set("assist")), None
    seg = segmenter.segment(f)
    return RoleMasks.from_segmentation(seg), seg.latency_ms


def run_walk(
    profile: str,
    seed: int,
    frames: int,
    size: tuple[int, int],
    feedback_profile: str,
    segmenter: Segmenter | None = None,
    stereo: bool = False,
) -> WalkResult:
    with contextlib.ExitStack() as stack:
        pair = _stereo_pair(stack, profile, seed, frames, size) if stereo else None
        return _run_walk(profile, seed, frames, size, feedback_profile, segmenter, pair)


def _stereo_pair(
    stack: contextlib.ExitStack, profile: str, seed: int, frames: int, size: tuple[int, int]
) -> tuple[Any, Walk]:
    """The walk's stereo pair rendered to a temporary side-by-side video, opened as a camera,
    and the left eye's ground-truth walk."""
    from devices.sbs import SideBySideCamera
    from devices.synthetic.stereo import render_stereo_walk

    tmp = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="assist-stereo-")))
    render_stereo_walk(tmp / "pair", profile, seed, frames, eye_size=size, progress=False)
    cam = SideBySideCamera(
        profile,
        device=str(tmp / "pair" / "sbs.avi"),
        calibration=tmp / "pair" / "stereo.yaml",
        realtime=False,
    )
    return stack.enter_context(cam), Walk.open(tmp / "pair" / "walk")


def _frames(cam: SyntheticCamera, pair: tuple[Any, Walk] | None) -> Iterator[Frame]:
    """The walk's frames: rendered by `cam`, or from the stereo backend with the truth's labels
    and the route's poses (`cam` then only holds the world and the route)."""
    if pair is None:
        yield from cam
        return
    sbs, walk = pair
    for k, s in enumerate(sbs):
        pose, s_m = cam.pose_at(k / cam.fps)
        yield dataclasses.replace(s, labels=walk.frame(k).labels, pose=pose, route_s_m=s_m)


def _run_walk(
    profile: str,
    seed: int,
    frames: int,
    size: tuple[int, int],
    feedback_profile: str,
    segmenter: Segmenter | None,
    pair: tuple[Any, Walk] | None,
) -> WalkResult:
    fp = load_feedback_profile(feedback_profile)
    cam = SyntheticCamera(profile, seed=seed, frames=frames, width=size[0], height=size[1])
    guide = Guide(fp)
    cues: list[tuple[float, str]] = []  # (route distance at the cue, kind)
    edge_seen: list[bool] = []  # per curb/drop-off cue: a world height edge where it points
    errors: list[float] = []
    ms: list[float] = []
    model_ms: list[float] = []
    s_first = s_last = 0.0
    with cam:
        assert cam.route is not None
        hazards = list(cam.route.hazards)
        for f in _frames(cam, pair):
            assert f.route_s_m is not None and f.pose is not None  # a synthetic frame has both
            s_m = f.route_s_m
            s_first = s_first if f.index else s_m
            s_last = s_m
            masks, seg_ms = _masks(f, segmenter)
            if seg_ms is not None:
                model_ms.append(seg_ms)
            t0 = time.perf_counter()  # from the masks (the runtime's output) to the cues
            scene, new = guide.step(f.t_s, f, masks)
            assert scene is not None
            ms.append(1000 * (time.perf_counter() - t0))
            for c in new:
                if c.kind in (*WARN_KINDS, "step"):
                    cues.append((s_m, c.kind))
                if c.kind in WARN_KINDS:
                    edge_seen.append(_edge_there(cam, f.pose, c.bearing_deg, c.distance_m))
            truth = _route_bearing(cam, f.pose, s_m)
            if truth is not None and scene.best_bearing_deg is not None:
                errors.append(abs(scene.best_bearing_deg - truth))
    # approaches: hazards the walker reached after having seen at least 2 m of approach
    approach = [h for h in hazards if s_first + 2.0 <= h.s_m <= s_last]
    warned = sum(
        any(h.s_m - (fp.warn_m + 2.0) <= s <= h.s_m - 2.0 for s, _k in cues) for h in approach
    )
    off_route = [
        not any(0.0 <= h.s_m - s <= fp.warn_m + 1.0 for h in hazards)
        for s, k in cues
        if k in WARN_KINDS
    ]
    false_route = sum(off_route)
    false = sum(o and not e for o, e in zip(off_route, edge_seen, strict=True))
    minutes = frames / cam.fps / 60.0
    return WalkResult(
        profile, seed, len(approach), warned, false, minutes, errors, ms, false_route, model_ms
    )


def run(
    seeds: list[int],
    profiles: list[str],
    frames: int,
    size: tuple[int, int],
    feedback_profile: str,
    progress: bool = True,
    segmenter: Segmenter | None = None,
    stereo: bool = False,
) -> dict[str, Any]:
    """Every walk (seeds x camera profiles), masks from ground truth or from `segmenter`,
    depth from the camera's depth model or (`stereo`) from the side-by-side stereo backend."""
    results = []
    cases = [(p, s) for s in seeds for p in profiles]
    for p, s in tqdm(cases, desc="feedback bench", unit="walk", disable=not progress):
        results.append(run_walk(p, s, frames, size, feedback_profile, segmenter, stereo))
    approaches = sum(r.approaches for r in results)
    warned = sum(r.warned for r in results)
    minutes = sum(r.minutes for r in results)
    errors = [e for r in results for e in r.direction_errors]
    ms = [m for r in results for m in r.ms]
    model_ms = [m for r in results for m in r.model_ms]
    return {
        "masks": "ground truth" if segmenter is None else "model",
        "depth": "stereo (devices/sbs.py)" if stereo else "camera depth model",
        "model": None if segmenter is None else str(segmenter.path),
        "model_ms_per_frame_median": statistics.median(model_ms) if model_ms else None,
        "walks": len(results),
        "seeds": list(seeds),
        "frames_per_walk": frames,
        "size": list(size),
        "feedback_profile": feedback_profile,
        "approaches": approaches,
        "warned_2m_before": warned,
        "warned_fraction": warned / approaches if approaches else None,
        "false_warnings_per_min": sum(r.false_warnings for r in results) / minutes
        if minutes
        else None,
        "false_warnings_route_only_per_min": sum(r.false_route_only for r in results) / minutes
        if minutes
        else None,
        "direction_error_median_deg": statistics.median(errors) if errors else None,
        "ms_per_frame_median": statistics.median(ms) if ms else None,
        "ms_per_frame_p95": pct(ms, 95) if ms else None,
        "per_walk": [
            {
                "profile": r.profile,
                "seed": r.seed,
                "approaches": r.approaches,
                "warned": r.warned,
                "false_warnings": r.false_warnings,
                "false_warnings_route_only": r.false_route_only,
                "direction_error_median_deg": statistics.median(r.direction_errors)
                if r.direction_errors
                else None,
            }
            for r in results
        ],
    }
