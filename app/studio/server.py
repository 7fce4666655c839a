"""The studio's web application: one page and a small JSON API over the profile tools
(`studio.Studio` holds the rules; each handler here reads its request and answers).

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
from pathlib import Path
from typing import Any

from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles

from app.profile_try import diff_rows
from app.studio.studio import (
    BUNDLED,
    RequestError,
    Studio,
    StudioConfig,
    captions_vtt,
    profile_yaml,
    walk_info,
)
from config import CONFIG_DIR, SAMPLE_WALK
from devices.schema import ConfigError, describe, from_dict, parse_yaml, to_dict
from feedback.profile import PRESETS, FeedbackProfile

__all__ = ["MAX_BODY", "StudioConfig", "create_app"]

STATIC = Path(__file__).parent / "static"
MAX_BODY = 64 * 1024  # a profile is about 1 KiB; nothing the page sends is larger
FILES = {
    "overlay.webm": "video/webm",
    "audio.wav": "audio/wav",
    "cues.jsonl": "application/x-ndjson",
    "stats.json": "application/json",
}


def _studio(request: Request) -> Studio:
    studio = request.app.state.studio
    assert isinstance(studio, Studio)
    return studio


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


async def index(request: Request) -> Response:
    return FileResponse(STATIC / "index.html", media_type="text/html")


async def walks(request: Request) -> Response:
    out = []
    for name, path in _studio(request).walks().items():
        info = walk_info(path)
        out.append({"name": name, "bundled": name == BUNDLED and path == SAMPLE_WALK, **info})
    return JSONResponse({"folder": str(_studio(request).cfg.walks), "walks": out})


async def thumbnail(request: Request) -> Response:
    return Response(_studio(request).sheet(request.path_params["name"]), media_type="image/jpeg")


async def schema(request: Request) -> Response:
    return JSONResponse({"fields": describe(FeedbackProfile), "presets": list(PRESETS)})


async def profiles(request: Request) -> Response:
    from feedback.profile import load_feedback_profile

    out = []
    for (kind, name), path in _studio(request).profiles().items():
        try:
            prof = load_feedback_profile(str(path))
            out.append({"kind": kind, "name": name, "description": prof.description, "error": ""})
        except ConfigError as exc:
            out.append({"kind": kind, "name": name, "description": "", "error": str(exc)})
    return JSONResponse({"folder": str(_studio(request).cfg.profiles), "profiles": out})


async def profile(request: Request) -> Response:
    from feedback.profile import load_feedback_profile

    path = _studio(request).profile_path(request.path_params["kind"], request.path_params["name"])
    try:
        prof = load_feedback_profile(str(path))
    except ConfigError as exc:
        raise RequestError(str(exc), 422) from None
    return JSONResponse({"values": to_dict(prof), "kind": request.path_params["kind"]})


async def validate(request: Request) -> Response:
    prof = _studio(request).profile_from((await _body(request)).get("values"))
    return JSONResponse({"ok": True, "values": to_dict(prof)})


async def save(request: Request) -> Response:
    body = await _body(request)
    path = _studio(request).save(
        body.get("name", ""), body.get("values"), bool(body.get("overwrite"))
    )
    return JSONResponse(
        {"ok": True, "saved": path.name, "folder": str(_studio(request).cfg.profiles)}
    )


async def download(request: Request) -> Response:
    body = await _body(request)
    prof = _studio(request).profile_from(body.get("values"))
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
    job = _studio(request).submit(str(body.get("walk", "")), body.get("values"))
    return JSONResponse(job.public(_studio(request).queue.position(job)), status_code=202)


async def synth(request: Request) -> Response:
    body = await _body(request)
    job = _studio(request).synth(body.get("camera"), body.get("seed"), body.get("seconds"))
    return JSONResponse(job.public(_studio(request).queue.position(job)), status_code=202)


async def cameras(request: Request) -> Response:
    names = sorted(p.stem for p in (CONFIG_DIR / "cameras").glob("*.yaml"))
    return JSONResponse({"cameras": names})


async def job(request: Request) -> Response:
    j = _studio(request).job(request.path_params["job"])
    return JSONResponse(j.public(_studio(request).queue.position(j)))


async def job_file(request: Request) -> Response:
    j = _studio(request).job(request.path_params["job"])
    name = request.path_params["file"]
    if j.profile is None:
        raise RequestError(f"{j.id} made a walk; it has no files of its own", 404)
    if name == "captions.vtt" and j.state == "done":
        return Response(captions_vtt(j.cues, j.stats.get("duration_s", 0.0)), media_type="text/vtt")
    if name not in FILES:
        raise RequestError(f"no file '{name}'; a render has {', '.join(FILES)}", 404)
    if j.state != "done" or not (j.out / name).is_file():
        raise RequestError(f"render {j.id} has no {name} (it is {j.state})", 404)
    return FileResponse(j.out / name, media_type=FILES[name])


async def compare(request: Request) -> Response:
    a, b = (_studio(request).job(request.query_params.get(k, "")) for k in ("a", "b"))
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


async def _on_bad(request: Request, exc: Exception) -> Response:
    assert isinstance(exc, RequestError)
    return JSONResponse({"error": str(exc), **exc.extra}, status_code=exc.status)


ROUTES = [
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


def create_app(cfg: StudioConfig, allowed_hosts: list[str] | None = None) -> Starlette:
    """The studio's Starlette application over the folders in `cfg`. With `allowed_hosts`,
    a request naming any other Host is refused (a web page elsewhere that rebinds its own name
    to 127.0.0.1 cannot reach the studio)."""
    middleware = []
    if allowed_hosts is not None:
        from starlette.middleware import Middleware
        from starlette.middleware.trustedhost import TrustedHostMiddleware

        middleware.append(Middleware(TrustedHostMiddleware, allowed_hosts=allowed_hosts))
    app = Starlette(
        routes=ROUTES, exception_handlers={RequestError: _on_bad}, middleware=middleware
    )
    app.state.studio = Studio(cfg)
    return app


def _num(v: float | int) -> float | int | None:
    return None if isinstance(v, float) and v != v else v
