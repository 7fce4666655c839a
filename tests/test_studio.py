"""`assist studio`: its API through Starlette's test client (every endpoint, bad input, path
traversal, concurrent renders) and its command line. The page in a real browser is in
test_studio_browser.py."""

from __future__ import annotations

import json
import re
import shutil
import socket
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml

pytest.importorskip("starlette", reason="the studio extra (starlette) is not installed")
pytest.importorskip("httpx2", reason="Starlette's test client needs httpx2")
from starlette.testclient import TestClient

from app.cli import main
from app.studio.server import MAX_BODY, StudioConfig, create_app
from config import CONFIG_DIR
from devices.schema import ConfigError
from feedback.profile import PRESETS, load_feedback_profile
from tests.conftest import write_synthetic_walk

STATIC = Path(__file__).resolve().parents[1] / "app" / "studio" / "static"


@pytest.fixture(scope="module")
def folders(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("studio")
    walks, profiles = root / "walks", root / "profiles"
    write_synthetic_walk(walks / "street", frames=8)
    broken = walks / "broken"
    broken.mkdir(parents=True)
    (broken / "walk.yaml").write_text("format: [not, a, walk\n")
    profiles.mkdir()
    (profiles / "bad.yaml").write_text("name: bad\nwarn_m: 99\n")
    return {"root": root, "walks": walks, "profiles": profiles, "work": root / "work"}


@pytest.fixture()
def client(folders: dict[str, Path]) -> Iterator[TestClient]:
    app = create_app(
        StudioConfig(walks=folders["walks"], profiles=folders["profiles"], work=folders["work"])
    )
    with TestClient(app) as c:
        yield c
    app.state.studio.queue.close()


def _values(client: TestClient, name: str = "default") -> dict[str, Any]:
    res = client.get(f"/api/profiles/preset/{name}")
    assert res.status_code == 200
    return dict(res.json()["values"])


def _wait(client: TestClient, job_id: str, timeout_s: float = 120.0) -> dict[str, Any]:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        job = client.get(f"/api/jobs/{job_id}").json()
        if job["state"] in ("done", "failed"):
            return dict(job)
        time.sleep(0.1)
    raise AssertionError(f"render {job_id} did not finish in {timeout_s} s")


def test_the_page_and_its_files_ship_and_fetch_nothing_from_outside(client: TestClient) -> None:
    res = client.get("/")
    assert res.status_code == 200 and "text/html" in res.headers["content-type"]
    assert 'src="/static/studio.js"' in res.text
    for name in ("studio.js", "studio.css"):
        assert client.get(f"/static/{name}").status_code == 200
    for path in STATIC.iterdir():
        urls = re.findall(r"(?:https?:)?//[\w.-]+\.[a-z]{2,}[^\s\"')]*", path.read_text())
        assert urls in ([], ["http://www.w3.org/2000/svg"]), (path.name, urls)


def test_walks_list_the_sample_the_folder_and_a_broken_walk_with_its_error(
    client: TestClient, folders: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    walks = {w["name"]: w for w in client.get("/api/walks").json()["walks"]}
    assert walks["sample"]["bundled"] and walks["sample"]["frames"] == 105
    assert walks["sample"]["camera"] == "zedmini" and walks["sample"]["duration_s"] > 6
    assert walks["street"]["frames"] == 8 and walks["street"]["error"] == ""
    err = walks["broken"]["error"]
    assert "broken" in err and "walk.yaml" in err and "\n" not in err
    assert main(["walk", "info", str(folders["walks"] / "broken")]) != 0
    assert capsys.readouterr().err.strip() == f"assist: error: {err}"  # the CLI's own line
    sheet = client.get("/api/walks/sample/thumbnail.jpg")
    assert sheet.status_code == 200 and sheet.content[:3] == b"\xff\xd8\xff"
    assert client.get("/api/walks/broken/thumbnail.jpg").status_code == 422


def test_the_schema_describes_every_profile_field_grouped_as_in_the_yaml(
    client: TestClient,
) -> None:
    fields = client.get("/api/schema").json()["fields"]
    by = {f["path"]: f for f in fields}
    assert by["modalities"]["type"] == "group" and by["intervals"]["type"] == "group"
    inner = {g["path"]: g for f in fields if f["type"] == "group" for g in f["fields"]}
    assert set(inner) == {
        "modalities.sound",
        "modalities.speech",
        "modalities.haptics",
        "intervals.direction_s",
        "intervals.warning_s",
        "intervals.info_s",
    }
    warn = by["warn_m"]
    assert warn["label"] == "Warning distance" and warn["unit"] == "m"
    assert warn["range"] == [0.5, 15.0] and warn["default"] == 3.0
    assert "curbs" in warn["help"]
    assert by["direction_style"]["choices"] == ["clock", "degrees", "leftright"]
    for f in [*by.values(), *inner.values()]:
        assert f["label"], f["path"]


def test_profiles_list_presets_own_files_and_a_broken_one_with_the_cli_error(
    client: TestClient, folders: dict[str, Path]
) -> None:
    listed = {(p["kind"], p["name"]): p for p in client.get("/api/profiles").json()["profiles"]}
    assert all(("preset", n) in listed for n in PRESETS)
    with pytest.raises(ConfigError) as cli:
        load_feedback_profile(str(folders["profiles"] / "bad.yaml"))
    assert listed[("own", "bad")]["error"] == str(cli.value)
    res = client.get("/api/profiles/own/bad")
    assert res.status_code == 422 and res.json()["error"] == str(cli.value)
    assert client.get("/api/profiles/preset/nosuch").status_code == 404


def test_invalid_values_are_refused_with_the_schema_message(client: TestClient) -> None:
    values = _values(client)
    assert client.post("/api/validate", json={"values": values}).json()["ok"]
    values["warn_m"] = 50
    res = client.post("/api/validate", json={"values": values})
    assert res.status_code == 422
    assert res.json()["field"] == "warn_m"
    assert (
        "profile: 'warn_m' = 50.0 m is out of range; allowed 0.5 to 15.0 m" in res.json()["error"]
    )
    values = {**_values(client), "stop_m": 4.0}  # the cross-field rule: stop below warn
    assert "stop_m" in client.post("/api/validate", json={"values": values}).json()["error"]
    values = {**_values(client), "intervals": {"direction_s": "soon"}}
    res = client.post("/api/validate", json={"values": values})
    assert res.status_code == 422 and res.json()["field"] == "intervals.direction_s"
    render = client.post("/api/render", json={"walk": "sample", "values": {"warn_m": 50}})
    assert render.status_code == 422  # nothing runs


def test_a_render_writes_video_sound_captions_and_the_leads_follow_warn_m(
    client: TestClient,
) -> None:
    near, far = _values(client), _values(client)
    far["warn_m"] = 6.0
    jobs = [
        client.post("/api/render", json={"walk": "sample", "values": v}).json() for v in (near, far)
    ]
    done = [_wait(client, j["id"]) for j in jobs]
    assert [d["state"] for d in done] == ["done", "done"], done
    assert done[0]["done_frames"] == done[0]["total_frames"] == 105
    # the first curb warning comes earlier with the larger warning distance (later ones are
    # the same curb again, once it re-arms)
    lead = [
        next(w["lead_distance_m"] for w in d["stats"]["warnings"] if w["kind"] == "curb")
        for d in done
    ]
    assert lead[1] > lead[0] + 1.0, lead
    assert any(c["kind"] == "curb" for c in done[0]["cues"])
    base = f"/api/jobs/{done[0]['id']}/files"
    video = client.get(f"{base}/overlay.webm")
    assert video.status_code == 200 and video.headers["content-type"] == "video/webm"
    assert video.content[:4] == b"\x1a\x45\xdf\xa3"  # EBML: a WebM file
    part = client.get(f"{base}/overlay.webm", headers={"Range": "bytes=0-99"})
    assert part.status_code == 206 and len(part.content) == 100  # seeking
    wav = client.get(f"{base}/audio.wav")
    assert wav.status_code == 200 and wav.content[:4] == b"RIFF"
    vtt = client.get(f"{base}/captions.vtt").text
    assert vtt.startswith("WEBVTT") and "[curb] curb" in vtt
    stats = client.get(f"{base}/stats.json").json()
    assert stats == done[0]["stats"]
    cues = [json.loads(x) for x in client.get(f"{base}/cues.jsonl").text.splitlines()]
    assert cues == done[0]["cues"]
    assert client.get(f"{base}/walk.yaml").status_code == 404
    table = client.get(f"/api/compare?a={done[0]['id']}&b={done[1]['id']}").json()
    rows = {r["figure"]: r for r in table["rows"]}
    # the larger warning distance says more (the curb from farther away, and again once it
    # re-arms), and the table has both renders' figures side by side
    assert rows["cues"]["b"] > rows["cues"]["a"]
    assert rows["min warning lead (m)"]["a"] == min(
        w["lead_distance_m"] for w in done[0]["stats"]["warnings"]
    )
    assert {"cues", "cues_per_minute", "longest_silence_s", "min warning lead (s)"} <= set(rows)


def test_concurrent_renders_are_queued_in_order_and_none_is_lost(client: TestClient) -> None:
    values = _values(client, "quiet")
    jobs = [
        client.post("/api/render", json={"walk": "street", "values": values}).json()
        for _ in range(4)
    ]
    assert [j["state"] for j in jobs].count("queued") >= 3
    positions = [client.get(f"/api/jobs/{j['id']}").json()["position"] for j in jobs]
    assert positions[-1] >= 1 and positions == sorted(positions)
    done = [_wait(client, j["id"]) for j in jobs]
    assert all(d["state"] == "done" for d in done)
    assert len({d["id"] for d in done}) == 4
    assert all(d["total_frames"] == 8 for d in done)


def test_a_render_that_fails_says_why_and_the_queue_goes_on(
    client: TestClient, folders: dict[str, Path]
) -> None:
    walk = folders["walks"] / "vanishing"
    write_synthetic_walk(walk, frames=4)
    shutil.rmtree(walk / "color")  # listed, but every frame unreadable
    shutil.rmtree(walk / "depth")
    values = _values(client)
    first = client.post("/api/render", json={"walk": "vanishing", "values": values}).json()
    failed = _wait(client, first["id"])
    assert failed["state"] == "failed" and "vanishing" in failed["error"]
    assert "\n" not in failed["error"]
    ok = client.post("/api/render", json={"walk": "street", "values": values}).json()
    assert _wait(client, ok["id"])["state"] == "done"
    shutil.rmtree(walk)


@pytest.mark.parametrize(
    "path",
    [
        "/api/walks/..%2F..%2Fetc/thumbnail.jpg",
        "/api/walks/%2e%2e/thumbnail.jpg",
        "/api/walks/..%2Fwalks%2Fstreet/thumbnail.jpg",
        "/api/walks/%2Fetc%2Fpasswd/thumbnail.jpg",
        "/api/profiles/preset/..%2F..%2F..%2Fpyproject",
        "/api/profiles/own/..%2Fbad",
        "/api/profiles/..%2F..%2Fconfig/default",
        "/api/profiles/own/%2Fetc%2Fpasswd",
        "/api/jobs/..%2F..%2Fetc/files/stats.json",
        "/api/jobs/r1/files/..%2F..%2Fpyproject.toml",
        "/api/jobs/r1/files/%2Fetc%2Fpasswd",
        "/static/../server.py",
        "/static/%2e%2e/server.py",
        "/static/..%2Fserver.py",
        "/static/%2Fetc%2Fpasswd",
    ],
)
def test_path_traversal_is_refused(client: TestClient, path: str) -> None:
    res = client.get(path)
    assert res.status_code in (400, 404), (path, res.status_code)
    assert "root:" not in res.text and "[project]" not in res.text and "import" not in res.text


def test_a_render_of_a_walk_outside_the_folders_is_refused(client: TestClient) -> None:
    values = _values(client)
    for walk in ("../walks/street", "/etc", "..", str(Path.cwd())):
        res = client.post("/api/render", json={"walk": walk, "values": values})
        assert res.status_code == 404, walk


def test_save_never_overwrites_a_preset_and_asks_before_the_trainers_file(
    client: TestClient, folders: dict[str, Path]
) -> None:
    values = {**_values(client, "beginner"), "warn_m": 4.5}
    preset_before = (CONFIG_DIR / "profiles" / "beginner.yaml").read_text()
    res = client.post("/api/save", json={"name": "beginner", "values": values})
    assert res.status_code == 409 and "preset" in res.json()["error"]
    assert (CONFIG_DIR / "profiles" / "beginner.yaml").read_text() == preset_before
    assert not (folders["profiles"] / "beginner.yaml").exists()
    res = client.post("/api/save", json={"name": "anna", "values": values})
    assert res.status_code == 200 and res.json()["saved"] == "anna.yaml"
    saved = folders["profiles"] / "anna.yaml"
    prof = load_feedback_profile(str(saved))  # what `assist profile try --profile` reads
    assert prof.name == "anna" and prof.warn_m == 4.5
    again = client.post("/api/save", json={"name": "anna", "values": {**values, "warn_m": 5.0}})
    assert again.status_code == 409 and again.json()["exists"]
    assert load_feedback_profile(str(saved)).warn_m == 4.5  # untouched until asked
    ok = client.post(
        "/api/save", json={"name": "anna", "values": {**values, "warn_m": 5.0}, "overwrite": True}
    )
    assert ok.status_code == 200 and load_feedback_profile(str(saved)).warn_m == 5.0
    listed = {(p["kind"], p["name"]) for p in client.get("/api/profiles").json()["profiles"]}
    assert ("own", "anna") in listed
    for bad in ("../anna", "a/b", "/tmp/x", "", ".hidden", "x" * 80, "anna.yaml"):
        res = client.post("/api/save", json={"name": bad, "values": values})
        assert res.status_code == 422, bad
    assert sorted(p.name for p in folders["profiles"].iterdir()) == ["anna.yaml", "bad.yaml"]
    bad_values = client.post("/api/save", json={"name": "bob", "values": {"warn_m": 0}})
    assert bad_values.status_code == 422 and not (folders["profiles"] / "bob.yaml").exists()


def test_download_gives_the_profile_as_yaml(client: TestClient) -> None:
    values = {**_values(client), "name": "anna", "verbosity": 3}
    res = client.post("/api/download", json={"values": values})
    assert res.status_code == 200
    assert 'filename="anna.yaml"' in res.headers["content-disposition"]
    data = yaml.safe_load(res.text)
    assert data["name"] == "anna" and data["verbosity"] == 3


def test_an_opened_profile_file_is_checked_by_the_schema_and_limited(
    client: TestClient,
) -> None:
    text = (CONFIG_DIR / "profiles" / "expert.yaml").read_text()
    res = client.post("/api/open", json={"filename": "mine.yaml", "text": text})
    assert res.status_code == 200 and res.json()["values"]["name"] == "expert"
    cases = [
        ({"filename": "mine.txt", "text": text}, 415, "expected .yaml"),
        ({"filename": "mine.yaml", "text": "warn_m: [1,\n"}, 422, "not valid YAML"),
        ({"filename": "mine.yaml", "text": "name: x\nwarn_m: 99\n"}, 422, "mine.yaml: 'warn_m'"),
        ({"filename": "mine.yaml", "text": "a: &a [1]\n" + "b: [*a, *a]\n" * 200}, 422, "alias"),
        ({"filename": "mine.yaml", "text": "!!python/object:os.system {}"}, 422, "mine.yaml"),
    ]
    for body, status, words in cases:
        res = client.post("/api/open", json=body)
        assert res.status_code == status and words in res.json()["error"], (body, res.text)
    big = client.post("/api/open", json={"filename": "big.yaml", "text": "#" * (MAX_BODY + 10)})
    assert big.status_code == 413


def test_bodies_must_be_small_json_objects(client: TestClient) -> None:
    assert client.post("/api/validate", content=b"x" * (MAX_BODY + 1)).status_code == 413
    res = client.post("/api/validate", content=b"values=1", headers={"content-type": "text/plain"})
    assert res.status_code == 415
    res = client.post("/api/validate", content=b"{", headers={"content-type": "application/json"})
    assert res.status_code == 400 and "JSON" in res.json()["error"]
    assert client.post("/api/validate", json=[1, 2]).status_code == 400
    assert client.get("/api/jobs/nosuch").status_code == 404
    assert client.get("/api/compare?a=nosuch&b=r1").status_code == 404


def test_the_cli_serves_on_localhost_and_warns_for_another_address(
    capsys: pytest.CaptureFixture[str],
) -> None:
    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen()
    port = busy.getsockname()[1]
    try:
        assert main(["studio", "--port", str(port)]) == 2
        err = capsys.readouterr().err
        assert f"cannot listen on 127.0.0.1:{port}" in err and "Traceback" not in err
        assert main(["studio", "--host", "0.0.0.0", "--port", str(port)]) == 2
        err = capsys.readouterr().err
        assert "warning: serving on 0.0.0.0" in err
    finally:
        busy.close()
    with pytest.raises(SystemExit):
        main(["studio", "--help"])
    assert "127.0.0.1" in capsys.readouterr().out


def test_a_synthetic_walk_is_made_into_the_walks_folder_never_over_one(
    client: TestClient, folders: dict[str, Path]
) -> None:
    assert "zedmini" in client.get("/api/cameras").json()["cameras"]
    job = client.post("/api/synth", json={"camera": "d435", "seed": 7, "seconds": 2}).json()
    done = _wait(client, job["id"])
    assert done["state"] == "done" and done["kind"] == "synth", done
    walks = {w["name"]: w for w in client.get("/api/walks").json()["walks"]}
    made = walks["synth-d435-7"]
    assert made["frames"] == 30 and made["camera"] == "d435" and made["synthetic"]
    before = sorted(p.name for p in (folders["walks"] / "synth-d435-7").rglob("*"))
    again = client.post("/api/synth", json={"camera": "d435", "seed": 7, "seconds": 2})
    assert again.status_code == 409 and "already exists" in again.json()["error"]
    assert sorted(p.name for p in (folders["walks"] / "synth-d435-7").rglob("*")) == before
    for bad in (
        {"camera": "../d435", "seed": 1, "seconds": 2},
        {"camera": "d435", "seed": -1, "seconds": 2},
        {"camera": "d435", "seed": 1, "seconds": 1000},
        {"camera": "d435", "seed": "1; rm -rf /", "seconds": 2},
    ):
        assert client.post("/api/synth", json=bad).status_code == 422, bad
    assert client.get(f"/api/jobs/{done['id']}/files/stats.json").status_code == 404
    render = client.post("/api/render", json={"walk": "synth-d435-7", "values": _values(client)})
    assert _wait(client, render.json()["id"])["state"] == "done"
    shutil.rmtree(folders["walks"] / "synth-d435-7")


def test_the_studio_bench_times_a_real_server_round() -> None:
    pytest.importorskip("uvicorn", reason="the studio extra (uvicorn) is not installed")
    from app.bench.studio import report, run

    res = run(reps=1)
    assert len(res["rounds"]) == 1 and res["rounds"][0]["frames"] == 105
    assert res["first_render_s"] == res["rounds"][0]["render_s"] > 0
    assert res["rounds"][0]["total_s"] >= res["rounds"][0]["render_s"]
    assert "first render" in report(res)


def test_without_the_studio_extra_the_cli_says_what_to_install(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "uvicorn", None)  # as if it were not installed
    assert main(["studio", "--port", "0"]) == 2
    err = capsys.readouterr().err
    assert "pip install -e '.[studio]'" in err and "uvicorn" in err and "Traceback" not in err


def test_a_request_for_another_host_name_is_refused(folders: dict[str, Path]) -> None:
    cfg = StudioConfig(walks=folders["walks"], profiles=folders["profiles"], work=folders["work"])
    app = create_app(cfg, allowed_hosts=["127.0.0.1", "localhost"])
    with TestClient(app, base_url="http://127.0.0.1:8765") as local:
        assert local.get("/api/walks").status_code == 200
    with TestClient(app, base_url="http://evil.example:8765") as rebound:
        assert rebound.get("/api/walks").status_code == 400  # DNS rebinding finds nothing
        assert rebound.post("/api/save", json={"name": "x", "values": {}}).status_code == 400
    app.state.studio.queue.close()
