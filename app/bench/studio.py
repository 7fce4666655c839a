"""`assist bench --suite studio`: how long a trainer waits for the page's first render.

A real studio server (uvicorn on a free 127.0.0.1 port, a fresh work folder) is started in this
process; then, `reps` times, what the page does when a trainer opens it and presses Render on
the bundled sample walk with the default preset: load the page, the schema, the walks and the
preset (the page's start), then ask for a render and poll it (as the page does, every 250 ms)
until it is done, then fetch its video, sound and captions. The first round is the cold one
(contact sheet, first frames read, encoders started). Target: the first render in under 10 s.
"""

from __future__ import annotations

import json
import statistics
import tempfile
import time
import urllib.request
from pathlib import Path
from typing import Any

from config import SAMPLE_WALK

POLL_S = 0.25


def _get(url: str) -> bytes:
    with urllib.request.urlopen(url, timeout=60) as res:
        return bytes(res.read())


def _post(url: str, body: dict[str, Any]) -> dict[str, Any]:
    req = urllib.request.Request(
        url, data=json.dumps(body).encode(), headers={"Content-Type": "application/json"}
    )
    with urllib.request.urlopen(req, timeout=60) as res:
        return dict(json.loads(res.read()))


def run(reps: int = 3, walk: Path = SAMPLE_WALK) -> dict[str, Any]:
    from app.studio.serve import background
    from app.studio.server import StudioConfig, create_app

    rounds = []
    with tempfile.TemporaryDirectory() as tmp:
        walks = Path(tmp) / "walks"
        walks.mkdir()
        name = "sample"
        if walk != SAMPLE_WALK:
            (walks / walk.name).symlink_to(walk.resolve())
            name = walk.name
        app = create_app(
            StudioConfig(walks=walks, profiles=Path(tmp) / "profiles", work=Path(tmp) / "work")
        )
        with background(app) as base:
            for _ in range(reps):
                t0 = time.perf_counter()
                for path in (
                    "/",
                    "/static/studio.js",
                    "/api/schema",
                    "/api/walks",
                    "/api/profiles",
                ):
                    _get(base + path)
                values = json.loads(_get(base + "/api/profiles/preset/default"))["values"]
                _get(f"{base}/api/walks/{name}/thumbnail.jpg")
                t_page = time.perf_counter() - t0
                t1 = time.perf_counter()
                job = _post(base + "/api/render", {"walk": name, "values": values})
                while job["state"] in ("queued", "running"):
                    time.sleep(POLL_S)
                    job = json.loads(_get(f"{base}/api/jobs/{job['id']}"))
                if job["state"] != "done":
                    raise RuntimeError(f"the render failed: {job['error']}")
                t_render = time.perf_counter() - t1
                for f in ("overlay.webm", "audio.wav", "captions.vtt"):
                    _get(f"{base}/api/jobs/{job['id']}/files/{f}")
                rounds.append(
                    {
                        "page_s": round(t_page, 3),
                        "render_s": round(t_render, 3),
                        "total_s": round(time.perf_counter() - t0, 3),
                        "frames": job["total_frames"],
                        "cues": job["stats"]["cues"],
                    }
                )
    renders = [r["render_s"] for r in rounds]
    return {
        "walk": str(walk),
        "reps": reps,
        "rounds": rounds,
        "first_render_s": renders[0],
        "render_median_s": round(statistics.median(renders), 3),
        "target_first_render_s": 10.0,
    }


def report(res: dict[str, Any]) -> str:
    lines = [f"{'round':<6}{'page (s)':>10}{'render (s)':>12}{'to the sound (s)':>18}{'frames':>8}"]
    for i, r in enumerate(res["rounds"], 1):
        lines.append(
            f"{i:<6}{r['page_s']:>10.2f}{r['render_s']:>12.2f}{r['total_s']:>18.2f}{r['frames']:>8}"
        )
    ok = "met" if res["first_render_s"] < res["target_first_render_s"] else "MISSED"
    lines.append(
        f"first render {res['first_render_s']:.2f} s (target under {res['target_first_render_s']:g} s: {ok}); "
        f"median {res['render_median_s']:.2f} s"
    )
    return "\n".join(lines)
