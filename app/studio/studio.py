"""What the studio serves, and the rules for reaching it: the folders, the listings that are
the only way from a name to a file, the profile checks, saving, and the render queue's work.

A walk or profile is looked up by name in a fresh listing, never joined onto a path from the
request, so `../`, absolute paths and encoded slashes find nothing. Renders and their files live
in the studio's own work folder. Profiles are saved only into the profiles folder, never over a
preset, and over the trainer's own file only when asked. Every error is the one line the CLI
gives for the same file.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml

from app.profile_try import try_profile
from app.studio.jobs import Job, RenderQueue
from config import CONFIG_DIR, SAMPLE_WALK
from devices.replay import open_recording
from devices.schema import ConfigError, from_dict, to_dict
from feedback.profile import PRESETS, FeedbackProfile

NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
BUNDLED = "sample"
SYNTH_FPS = 15.0  # synthetic walks made in the page: 320x240 at 15 fps, as the sample


class RequestError(Exception):
    """A request the studio refuses; `status` and a one-line message for the page."""

    def __init__(self, message: str, status: int = 400, **extra: Any) -> None:
        super().__init__(message)
        self.status = status
        self.extra = extra


@dataclass
class StudioConfig:
    walks: Path
    profiles: Path
    work: Path
    model: Path | None = None


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def walk_info(path: Path) -> dict[str, Any]:
    """Length and camera of a walk, or the one-line error the CLI gives for it."""
    try:
        rec = open_recording(path)
        n = len(rec)
        if n == 0:
            return {"error": f"{path}: the walk has no frames"}
        duration = (rec.t_ns[-1] - rec.t_ns[0]) * 1e-9 if n > 1 else 0.0
        meta = rec.meta
        return {
            "frames": n,
            "duration_s": round(duration, 2),
            "fps": meta.fps,
            "camera": meta.camera.profile,
            "labels": meta.labels is not None,
            "synthetic": (path / "synthetic.json").exists(),
            "error": "",
        }
    except Exception as exc:  # a broken walk is listed with its error, never breaks the list
        return {"error": _first_line(exc)}


def contact_sheet(path: Path, tiles: int = 4, tile: tuple[int, int] = (160, 120)) -> bytes:
    """A JPEG strip of `tiles` frames spread over the walk."""
    rec = open_recording(path)
    n = len(rec)
    images = []
    for k in np.linspace(0, max(n - 1, 0), tiles).round().astype(int):
        try:
            rgb = rec.frame(int(k)).color
            images.append(cv2.resize(rgb, tile, interpolation=cv2.INTER_AREA))
        except Exception:  # an unreadable frame leaves a grey tile
            images.append(np.full((tile[1], tile[0], 3), 96, np.uint8))
    strip = np.concatenate(images, axis=1)
    ok, buf = cv2.imencode(
        ".jpg", cv2.cvtColor(strip, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 80]
    )
    if not ok:
        raise RuntimeError(f"{path}: the contact sheet could not be encoded")
    return bytes(buf)


class Studio:
    """State behind the page: the folders, the render queue, cached contact sheets."""

    def __init__(self, cfg: StudioConfig) -> None:
        self.cfg = cfg
        cfg.work.mkdir(parents=True, exist_ok=True)
        self.queue = RenderQueue(self._render)
        self._sheets: dict[tuple[str, float], bytes] = {}

    # ---- listings: the only way from a name to a file
    def walks(self) -> dict[str, Path]:
        found = {BUNDLED: SAMPLE_WALK}
        if self.cfg.walks.is_dir():
            for p in sorted(self.cfg.walks.iterdir()):
                walk = (p / "walk.yaml").exists() or (p / "metadata.yaml").exists()
                if walk and NAME.match(p.name) and p.name != BUNDLED:
                    found[p.name] = p
        return found

    def profiles(self) -> dict[tuple[str, str], Path]:
        found = {("preset", n): CONFIG_DIR / "profiles" / f"{n}.yaml" for n in PRESETS}
        if self.cfg.profiles.is_dir():
            for p in sorted(self.cfg.profiles.glob("*.yaml")):
                if NAME.match(p.stem):
                    found[("own", p.stem)] = p
        return found

    def walk_path(self, name: str) -> Path:
        path = self.walks().get(name)
        if path is None:
            raise RequestError(f"no walk named '{name}' in {self.cfg.walks}", 404)
        return path

    def profile_path(self, kind: str, name: str) -> Path:
        path = self.profiles().get((kind, name))
        if path is None:
            raise RequestError(f"no {kind} profile named '{name}'", 404)
        return path

    def sheet(self, name: str) -> bytes:
        path = self.walk_path(name)
        key = (
            str(path),
            (path / "timestamps.csv").stat().st_mtime
            if (path / "timestamps.csv").exists()
            else 0.0,
        )
        if key not in self._sheets:
            try:
                self._sheets[key] = contact_sheet(path)
            except Exception as exc:
                raise RequestError(_first_line(exc), 422) from None
        return self._sheets[key]

    # ---- profiles
    @staticmethod
    def profile_from(values: Any) -> FeedbackProfile:
        """A profile from the form's values, checked by the schema; its message on error."""
        if not isinstance(values, dict):
            raise RequestError("profile: expected a mapping of field values", 422)
        try:
            return from_dict(FeedbackProfile, values, "profile")
        except ConfigError as exc:
            raise RequestError(str(exc), 422, field=_field_of(str(exc))) from None

    def save(self, name: str, values: Any, overwrite: bool) -> Path:
        if not isinstance(name, str) or not NAME.match(name) or name.endswith((".yaml", ".yml")):
            raise RequestError(
                f"'{name}': a profile name is letters, digits, '-', '_' or '.' (at most 64)", 422
            )
        if name in PRESETS:
            raise RequestError(f"'{name}' is a shipped preset; save under another name", 409)
        prof = self.profile_from({**(values if isinstance(values, dict) else {}), "name": name})
        self.cfg.profiles.mkdir(parents=True, exist_ok=True)
        out = self.cfg.profiles / f"{name}.yaml"
        if out.exists() and not overwrite:
            raise RequestError(f"{out}: already exists; overwrite it?", 409, exists=True)
        text = profile_yaml(prof)
        fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=".tmp", dir=self.cfg.profiles)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(text)
            os.replace(tmp, out)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
        return out

    # ---- renders
    def submit(self, walk_name: str, values: Any) -> Job:
        walk = self.walk_path(walk_name)
        prof = self.profile_from(values)
        info = walk_info(walk)
        if info["error"]:
            raise RequestError(info["error"], 422)

        def make(job_id: str) -> Job:
            return Job(
                id=job_id, walk=walk, walk_name=walk_name, profile=prof, out=self.cfg.work / job_id
            )

        return self.queue.submit(make)

    def synth(self, camera: Any, seed: Any, seconds: Any) -> Job:
        """Queue a synthetic walk (`assist synth`) into the walks folder, never over a walk."""
        cameras = sorted(p.stem for p in (CONFIG_DIR / "cameras").glob("*.yaml"))
        if camera not in cameras:
            raise RequestError(f"camera '{camera}': expected one of {', '.join(cameras)}", 422)
        for what, v, lo, hi in (("seed", seed, 0, 10**6), ("seconds", seconds, 2, 120)):
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                raise RequestError(
                    f"{what} = {v!r}: expected a whole number from {lo} to {hi}", 422
                )
        name = f"synth-{camera}-{seed}"
        out = self.cfg.walks / name
        if out.exists():
            raise RequestError(f"{out}: already exists; pick it, or choose another seed", 409)

        def make(job_id: str) -> Job:
            return Job(
                id=job_id,
                walk=out,
                walk_name=name,
                profile=None,
                out=self.cfg.work / job_id,
                synth=(camera, seed, int(seconds * SYNTH_FPS)),
            )

        return self.queue.submit(make)

    def _synth(self, job: Job, on_frame: Callable[[int, int], None]) -> None:
        import shutil

        from devices.synthetic.record import render_walk

        assert job.synth is not None
        camera, seed, n = job.synth
        self.cfg.walks.mkdir(parents=True, exist_ok=True)
        tmp = self.cfg.walks / f".{job.walk_name}.partial"
        shutil.rmtree(tmp, ignore_errors=True)
        on_frame(0, n)
        try:
            render_walk(tmp, camera, seed, n, size=(320, 240), fps=SYNTH_FPS, progress=False)
            if job.walk.exists():
                raise RequestError(f"{job.walk}: appeared meanwhile; not overwritten", 409)
            os.replace(tmp, job.walk)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        on_frame(n, n)

    def _render(self, job: Job, on_frame: Callable[[int, int], None]) -> None:
        if job.profile is None:
            self._synth(job, on_frame)
            return
        res = try_profile(
            job.walk,
            job.profile,
            job.out,
            model=self.cfg.model,
            progress=False,
            video_name="overlay.webm",
            on_frame=on_frame,
        )
        job.stats = res.stats
        job.cues = [json.loads(c.to_json()) for c in res.cues]
        job.notices = res.notices

    def job(self, job_id: str) -> Job:
        job = self.queue.get(job_id) if NAME.match(job_id) else None
        if job is None:
            raise RequestError(f"no render '{job_id}'", 404)
        return job


def _field_of(message: str) -> str:
    m = re.search(r"'([a-z_.]+)'", message)
    return m.group(1) if m else ""


def captions_vtt(cues: list[dict[str, Any]], duration_s: float, show_s: float = 2.5) -> str:
    """The cues' words as WebVTT captions: each shown for `show_s` or until the next cue."""

    def stamp(t: float) -> str:
        ms = round(max(t, 0.0) * 1000)
        return f"{ms // 3600000:02d}:{ms // 60000 % 60:02d}:{ms // 1000 % 60:02d}.{ms % 1000:03d}"

    spoken = [c for c in cues if c.get("text")]
    out = ["WEBVTT", ""]
    for i, c in enumerate(spoken):
        end = min(
            c["t_s"] + show_s, spoken[i + 1]["t_s"] if i + 1 < len(spoken) else duration_s + show_s
        )
        out += [
            f"{stamp(c['t_s'])} --> {stamp(max(end, c['t_s'] + 0.1))}",
            f"[{c['kind']}] {c['text']}",
            "",
        ]
    return "\n".join(out)


def profile_yaml(prof: FeedbackProfile) -> str:
    """A profile as the YAML file `assist profile try --profile FILE` reads."""
    head = f"# Feedback profile '{prof.name}', saved by `assist studio`.\n"
    return head + yaml.safe_dump(to_dict(prof), sort_keys=False, allow_unicode=True)
