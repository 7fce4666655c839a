"""`assist profile try|diff|new`: tune a feedback profile on a recorded walk.

`try` replays a walk through the planner, the cue scheduler and the renderers with one profile,
and writes what the pedestrian would have got: `cues.jsonl` (the cue timeline), `audio.wav`
(the stereo mix: sonification and speech), `overlay.mp4` (masks, walkable direction, cue
captions), `haptics.jsonl` (vibration pulses, when the profile uses haptics) and `stats.json` (cues per minute, each warning's lead distance and time, the longest
silence). Masks come from `--model`, else from the walk's ground-truth labels, else from the
default model.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from app.viewer import VideoOut, overlay_image
from devices.frame import FrameError
from devices.labels import LabelSet, load_label_set
from devices.replay import open_recording
from devices.schema import ConfigError
from devices.walk import WalkError
from feedback.audio import RATE, Mixer
from feedback.guide import Guide, RoleMasks
from feedback.haptics import RecordingSink
from feedback.profile import FeedbackProfile
from feedback.render import CueRenderer
from feedback.scheduler import Cue

ASSUMED_SPEED_M_S = 1.2


@dataclass
class TryResult:
    cues: list[Cue]
    stats: dict[str, Any]
    notices: list[str]


def _masks(frame: Any, segmenter: Any, labels: LabelSet | None) -> RoleMasks:
    if segmenter is not None:
        return RoleMasks.from_segmentation(segmenter.segment(frame))
    assert labels is not None
    return RoleMasks.from_labels(frame.labels, labels)


def try_profile(
    walk: Path,
    profile: FeedbackProfile,
    out: Path,
    model: Path | None = None,
    frames: int | None = None,
    progress: bool = True,
    video: bool = True,
    video_name: str = "overlay.mp4",
    on_frame: Callable[[int, int], None] | None = None,
) -> TryResult:
    """Replay `walk` with `profile` into `out` (cues.jsonl, audio.wav, overlay.mp4, stats.json).

    `video_name` ending in `.webm` writes the overlay as VP8 WebM (what a browser plays; the
    studio uses it), else MPEG-4. `on_frame(k, n)` is called after each of the n frames.

    Everything is written to a temporary folder beside `out` and moved into place only when the
    run succeeds, so a failed try never leaves half its outputs beside an earlier run's. Frames
    that cannot be read are skipped, counted and named (`stats["skipped_frames"]`, `stats["skipped"]`), as `assist run`
    does; a walk with no readable frame is an error."""
    import shutil
    import tempfile

    refuse_inside(out, walk)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        res = _try_profile(walk, profile, tmp, model, frames, progress, video, video_name, on_frame)
        out.mkdir(parents=True, exist_ok=True)
        for item in tmp.iterdir():
            os.replace(item, out / item.name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return res


def refuse_inside(out: Path, walk: Path) -> None:
    """No command writes into a walk folder it reads."""
    w, o = Path(walk).resolve(), Path(out).resolve()
    if w.is_dir() and (o == w or w in o.parents):
        raise WalkError(f"{out}: inside the walk {walk} being read; choose an --out outside it")


def _try_profile(
    walk: Path,
    profile: FeedbackProfile,
    out: Path,
    model: Path | None,
    frames: int | None,
    progress: bool,
    video: bool,
    video_name: str = "overlay.mp4",
    on_frame: Callable[[int, int], None] | None = None,
) -> TryResult:
    rec = open_recording(walk)
    if len(rec) == 0:
        raise WalkError(f"{walk}: the walk has no frames")
    segmenter, walk_labels = _mask_source(rec, model)
    out.mkdir(parents=True, exist_ok=True)
    guide, mixer = Guide(profile), Mixer(profile.volume_db, profile.balance)
    haptics = RecordingSink()
    renderer = CueRenderer(profile, mixer, haptics)
    n = len(rec) if frames is None else min(frames, len(rec))
    t0 = rec.t_ns[0]
    cues: list[Cue] = []
    writer = VideoOut(out / video_name, rec.meta.fps) if video else None
    caption, caption_until = "", -1.0
    duration = 0.0
    skipped: list[str] = []
    for k in tqdm(range(n), desc=f"profile {profile.name}", unit="frame", disable=not progress):
        try:
            f = rec.frame(k)
        except (WalkError, FrameError, OSError) as exc:  # a bad frame is skipped, as in run
            skipped.append(str(exc))
        else:
            t = duration = (f.t_ns - t0) * 1e-9
            masks = _masks(f, segmenter, walk_labels)
            scene, new = guide.step(t, f, masks)
            assert scene is not None
            cues += new
            for c in new:
                renderer.cue(c, t)
                caption, caption_until = c.text, t + 2.0
            renderer.frame(scene, t)
            if writer is not None:
                shown = caption if t < caption_until else ""
                writer.write(_overlay(f, masks, scene, shown, guide.scheduler.state.value))
        if on_frame is not None:
            on_frame(k + 1, n)
    if writer is not None:
        writer.close()
    if len(skipped) == n:
        raise WalkError(f"{walk}: no readable frame (first problem: {skipped[0]})")
    stats = _stats(cues, duration, _walking_speed(walk), profile)
    stats["skipped_frames"] = len(skipped)
    stats["skipped"] = skipped[:100]  # why, naming each frame's file (the first 100)
    _write(out, cues, haptics if profile.modalities.haptics else None, mixer, duration, stats)
    notices = list(mixer.notices)
    if skipped:
        notices.append(f"skipped {len(skipped)} unreadable frames (first: {skipped[0]})")
    return TryResult(cues, stats, notices)


def _mask_source(rec: Any, model: Path | None) -> tuple[Any, LabelSet | None]:
    """Where the masks come from: the walk's own labels (a synthetic or labelled walk, with a
    label set this install ships), else the model (`model`, or the default)."""
    walk_labels = None
    if rec.meta.labels is not None:
        # A label set this install does not ship: the model makes the masks.
        with contextlib.suppress(ConfigError):
            walk_labels = load_label_set(rec.meta.labels)
    if model is None and walk_labels is not None:
        return None, walk_labels
    from app.segment import default_model
    from assist.runtime import Segmenter

    return Segmenter(model or default_model()), walk_labels


def _walking_speed(walk: Path) -> float:
    """The walker's speed: the synthetic world's, else ASSUMED_SPEED_M_S."""
    truth = Path(walk) / "synthetic.json"
    if truth.exists():
        return float(json.loads(truth.read_text()).get("walking_speed_m_s", ASSUMED_SPEED_M_S))
    return ASSUMED_SPEED_M_S


def _overlay(f: Any, masks: RoleMasks, scene: Any, caption: str, state: str) -> np.ndarray:
    return overlay_image(
        f,
        masks.traversable,
        masks.curb,
        masks.obstacle,
        scene.best_bearing_deg if scene.ok else None,
        caption,
        state,
    )


def _write(
    out: Path,
    cues: list[Cue],
    haptics: RecordingSink | None,
    mixer: Mixer,
    duration_s: float,
    stats: dict[str, Any],
) -> None:
    """The try's files: cues.jsonl, haptics.jsonl (with haptics on), audio.wav, stats.json."""
    (out / "cues.jsonl").write_text("".join(c.to_json() + "\n" for c in cues))
    if haptics is not None:
        (out / "haptics.jsonl").write_text(haptics.to_jsonl())
    mixer.write_wav(str(out / "audio.wav"), duration_s + 0.5)
    (out / "stats.json").write_text(json.dumps(stats, indent=1))


def _stats(
    cues: list[Cue], duration_s: float, speed: float, profile: FeedbackProfile
) -> dict[str, Any]:
    minutes = max(duration_s / 60.0, 1e-9)
    kinds: dict[str, int] = {}
    for c in cues:
        kinds[c.kind] = kinds.get(c.kind, 0) + 1
    times = [0.0] + [c.t_s for c in cues] + [duration_s]
    warnings = [
        {
            "t_s": round(c.t_s, 2),
            "kind": c.kind,
            "lead_distance_m": round(c.distance_m, 2),
            "lead_time_s": round(c.distance_m / speed, 2),
        }
        for c in cues
        if c.kind in ("curb", "dropoff", "obstacle") and c.distance_m is not None
    ]
    return {
        "profile": profile.name,
        "duration_s": round(duration_s, 2),
        "cues": len(cues),
        "cues_per_minute": round(len(cues) / minutes, 2),
        "cues_per_minute_by_kind": {k: round(v / minutes, 2) for k, v in sorted(kinds.items())},
        "warnings": warnings,
        "longest_silence_s": round(
            float(np.max(np.diff(times))) if len(times) > 1 else duration_s, 2
        ),
        "walking_speed_m_s": speed,
        "audio_rate_hz": RATE,
    }


def diff_rows(stats: list[dict[str, Any]]) -> list[tuple[str, list[float | int]]]:
    """The `profile diff` figures of several tries, one row per figure with one value per try:
    cues, cues per minute, longest silence, each cue kind's rate, and the shortest warning lead
    in metres and seconds (NaN where a try warned of nothing)."""
    rows: list[tuple[str, list[float | int]]] = [
        (k, [s[k] for s in stats]) for k in ("cues", "cues_per_minute", "longest_silence_s")
    ]
    kinds = sorted({k for s in stats for k in s["cues_per_minute_by_kind"]})
    rows += [(f"{k} /min", [s["cues_per_minute_by_kind"].get(k, 0) for s in stats]) for k in kinds]
    for key, label in (
        ("lead_distance_m", "min warning lead (m)"),
        ("lead_time_s", "min warning lead (s)"),
    ):
        rows.append(
            (label, [min((w[key] for w in s["warnings"]), default=float("nan")) for s in stats])
        )
    return rows


def new_profile(name: str, preset: str, out: Path) -> Path:
    """A copy of a preset under a new name, ready to edit."""
    from config import CONFIG_DIR
    from feedback.profile import load_feedback_profile

    load_feedback_profile(preset)  # validates the preset name
    if out.exists():
        raise FileExistsError(f"{out}: already exists; choose another name or --out")
    src = CONFIG_DIR / "profiles" / f"{preset}.yaml"
    text = src.read_text().replace(f"name: {preset}\n", f"name: {name}\n", 1)
    out.write_text(f"# Made from the '{preset}' preset by `assist profile new`.\n" + text)
    load_feedback_profile(str(out))  # still valid
    return out


def play_wav(path: Path, sd: Any = None) -> str | None:
    """Play a rendered mix on the live output device; a one-line notice when there is none.

    The mix was already scaled by the profile's volume when it was written: it plays at unit gain.
    """
    import time

    from feedback.audio import read_wav
    from feedback.output import open_live_output

    data, rate = read_wav(str(path))
    if rate != RATE:
        return f"{path}: {rate} Hz, expected {RATE} Hz; not played"
    out, notice = open_live_output(volume_db=0.0, sd=sd)
    if out is None:
        return f"{notice} ({path} is written)"
    try:
        out.play(data if data.ndim == 2 else np.stack([data, data], axis=1))
        end = time.monotonic() + len(data) / RATE + out.latency_s + 0.1
        while time.monotonic() < end:
            if not out.healthy():
                return f"playback stopped: {out.error}"
            time.sleep(0.05)
    finally:
        out.close()
    return None
