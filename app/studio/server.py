"""The studio's web application: one page and a small JSON API over the profile tools.

Only what lies under the given walks and profiles folders (and the bundled sample walk and the
shipped presets) is ever read, and only through names the listings hand out: a walk or
profile is looked up by name in a fresh listing, never joined onto a path from the request, so
`../`, absolute paths and encoded slashes find nothing. Renders and their files live in the
studio's own work folder. Profiles are saved only into the profiles folder, never over a preset,
and over the trainer's own file only when asked. Bodies are JSON of at most `MAX_BODY` bytes;
an opened profile file is YAML text checked by the same schema as every profile. Every error is
the one line the CLI gives for the same file, and the page stays usable.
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
from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles

from app.profile_try import diff_rows, try_profile
from app.studio.jobs import Job, RenderQueue
from config import CONFIG_DIR, SAMPLE_WALK
from devices.replay import open_recording
from devices.schema import ConfigError, describe, from_dict, parse_yaml, to_dict
from feedback.profile import PRESETS, FeedbackProfile

STATIC = Path(__file__).parent / "static"
MAX_BODY = 64 * 1024  # a profile is about 1 KiB; nothing the page sends is larger
NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
BUNDLED = "sample"
SYNTH_FPS = 15.0  # synthetic walks made in the page: 320x240 at 15 fps, as the sample
FILES = {
    "overlay.webm": "video/webm",
    "audio.wav": "audio/wav",
    "cues.jsonl": "application/x-ndjson",
    "stats.json": "application/json",
}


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


async def _body(request: Request) -> dict[str, Any]:
    length = request.headers.get("content-length")
    if length is not None and length.isdigit() and int(length) > MAX_BODY:
        raise RequestError(f"request larger than {MAX_BODY // 1024} KiB", 413)
    raw = b""
    async for chunk in request.stream():
        raw += chunk
        if len(raw) > MAX_BODY:
            raise RequestError(f"request larger than {MAX_BODY // 1024} KiB", 413)
    if request.headers.get("content-type", "").split(";")[0].strip() != "application/json":
        raise RequestError("expected a JSON body (Content-Type: application/json)", 415)
    try:
        data = json.loads(raw)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RequestError(f"not valid JSON: {exc}") from None
    if not isinstance(data, dict):
        raise RequestError("expected a JSON object")
    return data


def create_app(cfg: StudioConfig, allowed_hosts: list[str] | None = None) -> Starlette:
    """The studio's Starlette application over the folders in `cfg`. With `allowed_hosts`,
    a request naming any other Host is refused (a web page elsewhere that rebinds its own name
    to 127.0.0.1 cannot reach the studio)."""
    studio = Studio(cfg)

    async def index(request: Request) -> Response:
        return FileResponse(STATIC / "index.html", media_type="text/html")

    async def walks(request: Request) -> Response:
        out = []
        for name, path in studio.walks().items():
            info = walk_info(path)
            out.append({"name": name, "bundled": name == BUNDLED and path == SAMPLE_WALK, **info})
        return JSONResponse({"folder": str(cfg.walks), "walks": out})

    async def thumbnail(request: Request) -> Response:
        return Response(studio.sheet(request.path_params["name"]), media_type="image/jpeg")

    async def schema(request: Request) -> Response:
        return JSONResponse({"fields": describe(FeedbackProfile), "presets": list(PRESETS)})

    async def profiles(request: Request) -> Response:
        from feedback.profile import load_feedback_profile

        out = []
        for (kind, name), path in studio.profiles().items():
            try:
                prof = load_feedback_profile(str(path))
                out.append(
                    {"kind": kind, "name": name, "description": prof.description, "error": ""}
                )
            except ConfigError as exc:
                out.append({"kind": kind, "name": name, "description": "", "error": str(exc)})
        return JSONResponse({"folder": str(cfg.profiles), "profiles": out})

    async def profile(request: Request) -> Response:
        from feedback.profile import load_feedback_profile

        path = studio.profile_path(request.path_params["kind"], request.path_params["name"])
        try:
            prof = load_feedback_profile(str(path))
        except ConfigError as exc:
            raise RequestError(str(exc), 422) from None
        return JSONResponse({"values": to_dict(prof), "kind": request.path_params["kind"]})

    async def validate(request: Request) -> Response:
        prof = studio.profile_from((await _body(request)).get("values"))
        return JSONResponse({"ok": True, "values": to_dict(prof)})

    async def save(request: Request) -> Response:
        body = await _body(request)
        path = studio.save(body.get("name", ""), body.get("values"), bool(body.get("overwrite")))
        return JSONResponse({"ok": True, "saved": path.name, "folder": str(cfg.profiles)})

    async def download(request: Request) -> Response:
        body = await _body(request)
        prof = studio.profile_from(body.get("values"))
        return Response(
            profile_yaml(prof),
            media_type="application/x-yaml",
            headers={"content-disposition": f'attachment; filename="{prof.name}.yaml"'},
        )

    async def open_file(request: Request) -> Response:
        """A profile file the trainer picks in the page: YAML text, checked, not yet saved."""
        body = await _body(request)
        filename, text = body.get("filename", ""), body.get("text")
        if not isinstance(filename, str) or not filename.lower().endswith((".yaml", ".yml")):
            raise RequestError(f"{filename}: not a profile file (expected .yaml or .yml)", 415)
        if not isinstance(text, str):
            raise RequestError(f"{filename}: expected the file's text")
        if len(text.encode()) > MAX_BODY:
            raise RequestError(f"{filename}: larger than {MAX_BODY // 1024} KiB", 413)
        try:
            data = parse_yaml(text, filename)
            prof = from_dict(FeedbackProfile, data if data is not None else {}, filename)
        except ConfigError as exc:
            raise RequestError(str(exc), 422) from None
        return JSONResponse({"values": to_dict(prof)})

    async def render(request: Request) -> Response:
        body = await _body(request)
        job = studio.submit(str(body.get("walk", "")), body.get("values"))
        return JSONResponse(job.public(studio.queue.position(job)), status_code=202)

    async def synth(request: Request) -> Response:
        body = await _body(request)
        job = studio.synth(body.get("camera"), body.get("seed"), body.get("seconds"))
        return JSONResponse(job.public(studio.queue.position(job)), status_code=202)

    async def cameras(request: Request) -> Response:
        names = sorted(p.stem for p in (CONFIG_DIR / "cameras").glob("*.yaml"))
        return JSONResponse({"cameras": names})

    async def job(request: Request) -> Response:
        j = studio.job(request.path_params["job"])
        return JSONResponse(j.public(studio.queue.position(j)))

    async def job_file(request: Request) -> Response:
        j = studio.job(request.path_params["job"])
        name = request.path_params["file"]
        if j.profile is None:
            raise RequestError(f"{j.id} made a walk; it has no files of its own", 404)
        if name == "captions.vtt" and j.state == "done":
            return Response(
                captions_vtt(j.cues, j.stats.get("duration_s", 0.0)), media_type="text/vtt"
            )
        if name not in FILES:
            raise RequestError(f"no file '{name}'; a render has {', '.join(FILES)}", 404)
        if j.state != "done" or not (j.out / name).is_file():
            raise RequestError(f"render {j.id} has no {name} (it is {j.state})", 404)
        return FileResponse(j.out / name, media_type=FILES[name])

    async def compare(request: Request) -> Response:
        a, b = (studio.job(request.query_params.get(k, "")) for k in ("a", "b"))
        if a.profile is None or b.profile is None:
            raise RequestError("only renders of profiles can be compared", 409)
        if a.state != "done" or b.state != "done":
            raise RequestError("both renders must be done to compare them", 409)
        rows = diff_rows([a.stats, b.stats])
        return JSONResponse(
            {
                "a": a.profile.name,
                "b": b.profile.name,
                "rows": [{"figure": k, "a": _num(v[0]), "b": _num(v[1])} for k, v in rows],
            }
        )

    async def on_bad(request: Request, exc: Exception) -> Response:
        assert isinstance(exc, RequestError)
        return JSONResponse({"error": str(exc), **exc.extra}, status_code=exc.status)

    routes = [
        Route("/", index),
        Route("/api/walks", walks),
        Route("/api/walks/{name}/thumbnail.jpg", thumbnail),
        Route("/api/schema", schema),
        Route("/api/profiles", profiles),
        Route("/api/profiles/{kind:str}/{name:str}", profile),
        Route("/api/validate", validate, methods=["POST"]),
        Route("/api/save", save, methods=["POST"]),
        Route("/api/download", download, methods=["POST"]),
        Route("/api/open", open_file, methods=["POST"]),
        Route("/api/render", render, methods=["POST"]),
        Route("/api/synth", synth, methods=["POST"]),
        Route("/api/cameras", cameras),
        Route("/api/jobs/{job}", job),
        Route("/api/jobs/{job}/files/{file}", job_file),
        Route("/api/compare", compare),
        Mount("/static", StaticFiles(directory=STATIC), name="static"),
    ]
    middleware = []
    if allowed_hosts is not None:
        from starlette.middleware import Middleware
        from starlette.middleware.trustedhost import TrustedHostMiddleware

        middleware.append(Middleware(TrustedHostMiddleware, allowed_hosts=allowed_hosts))
    app = Starlette(routes=routes, exception_handlers={RequestError: on_bad}, middleware=middleware)
    app.state.studio = studio
    return app


def _num(v: float | int) -> float | int | None:
    return None if isinstance(v, float) and v != v else v
